# Copyright 2026 The PVTOL node suite authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""The reduced-order velocity observer (66), discretized exactly for held inputs.

Each axis of (66) is the same 2-state linear system

    xh1' = xh2 + k1 (x1 - xh1)
    xh2' = w   + k2 (x1 - xh1)

driven by the measured position x1 and the modelled acceleration w
(w = -sin(theta) u1 for x, w = cos(theta) u1 - 1 for y).

Discretization: zero-order-hold (exact) discretization.  Between two controller ticks
the controller holds u1, and the measurements it has are held too, so over one
interval dt both inputs are constant and the exact solution is

    xh(t + dt) = Phi xh(t) + Gamma [x1, w]^T,   Phi = e^{A dt},
    Gamma = int_0^dt e^{A s} ds B,

computed once for each dt from the matrix exponential of [[A, B], [0, 0]] dt.  Unlike
forward Euler it is stable for any dt and any k_ij > 0, and it is exact for the
staircase signals the sampled loop actually produces.  The acceleration uses the u1
that was applied over the interval (the controller's own output after its guards).
"""

import math


def _matmul(p, q):
    n = len(p)
    return [[sum(p[i][k] * q[k][j] for k in range(n)) for j in range(n)] for i in range(n)]


def expm(m):
    """Matrix exponential of a small square matrix (lists) by scaling and squaring."""
    n = len(m)
    norm = max(sum(abs(v) for v in row) for row in m)
    squarings = max(0, int(math.ceil(math.log2(norm))) + 1) if norm > 0.5 else 0
    scale = 2.0 ** -squarings
    a = [[v * scale for v in row] for row in m]
    result = [[1.0 if i == j else 0.0 for j in range(n)] for i in range(n)]
    term = [row[:] for row in result]
    for k in range(1, 20):
        term = _matmul(term, a)
        term = [[v / k for v in row] for row in term]
        result = [[result[i][j] + term[i][j] for j in range(n)] for i in range(n)]
    for _ in range(squarings):
        result = _matmul(result, result)
    return result


def axis_transition(k1, k2, dt):
    """(Phi, Gamma) of one observer axis of (66) for a hold of length dt.

    Returns flat tuples: Phi = (p11, p12, p21, p22) and Gamma = (g11, g12, g21, g22),
    Gamma's columns acting on the measured position and on the acceleration.
    """
    aug = [[-k1 * dt, dt, k1 * dt, 0.0],
           [-k2 * dt, 0.0, k2 * dt, dt],
           [0.0, 0.0, 0.0, 0.0],
           [0.0, 0.0, 0.0, 0.0]]
    e = expm(aug)
    return ((e[0][0], e[0][1], e[1][0], e[1][1]), (e[0][2], e[0][3], e[1][2], e[1][3]))


class Observer:
    """The observer (66) for both axes, in the paper's normalized variables.

    State: (xh1, xh2, xh3, xh4) = estimates of (x, x', y, y').  Time is always given by
    the caller; ``propagate`` advances the estimate over a hold of length dt.
    """

    __slots__ = ('k11', 'k12', 'k21', 'k22', 'state', '_dt', '_tx', '_ty')

    def __init__(self, k11, k12, k21, k22):
        for name, k in (('k11', k11), ('k12', k12), ('k21', k21), ('k22', k22)):
            if not (math.isfinite(k) and k > 0.0):
                raise ValueError(f'observer gain {name} must be finite and > 0, got {k!r}')
        self.k11, self.k12, self.k21, self.k22 = k11, k12, k21, k22
        self.state = (0.0, 0.0, 0.0, 0.0)
        self._dt = None
        self._tx = self._ty = None

    def reset(self, x, y, vx=0.0, vy=0.0):
        """Start the estimate at a measured position (paper variables), velocities given."""
        self.state = (x, vx, y, vy)

    def _transitions(self, dt):
        # A clock's ticks differ in the last bits; a hold within 1 ns of the cached one
        # reuses its matrices (the difference is far below any sensor's resolution).
        if self._dt is None or abs(dt - self._dt) > 1e-9:
            self._tx = axis_transition(self.k11, self.k12, dt)
            self._ty = axis_transition(self.k21, self.k22, dt)
            self._dt = dt
        return self._tx, self._ty

    def propagate(self, dt, x_meas, y_meas, theta, u1):
        """Advance (66) over dt with the measurements and the applied u1 held constant."""
        (px, gx), (py, gy) = self._transitions(dt)
        x1, x2, x3, x4 = self.state
        wx = -math.sin(theta) * u1
        wy = math.cos(theta) * u1 - 1.0
        self.state = (
            px[0] * x1 + px[1] * x2 + gx[0] * x_meas + gx[1] * wx,
            px[2] * x1 + px[3] * x2 + gx[2] * x_meas + gx[3] * wx,
            py[0] * x3 + py[1] * x4 + gy[0] * y_meas + gy[1] * wy,
            py[2] * x3 + py[3] * x4 + gy[2] * y_meas + gy[3] * wy,
        )
        return self.state
