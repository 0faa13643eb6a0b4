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

"""
The reduced-order velocity observer (66), discretized exactly between ticks.

Each axis of (66) is the same 2-state linear system

    xh1' = xh2 + k1 (x1 - xh1)
    xh2' = w   + k2 (x1 - xh1)

driven by the measured position x1 and the modelled acceleration w
(w = -sin(theta) u1 for x, w = cos(theta) u1 - 1 for y).

Discretization: exact for inputs that are linear between two ticks (a first-order
hold).  At tick k the controller knows the measurements at ticks k-1 and k and the u1
it applied in between (held: zero-order hold), so over the interval dt the inputs are
taken as the straight line between their values at both ends, and

    xh(t + dt) = Phi xh(t) + G0 v(t) + G1 (v(t + dt) - v(t)),   v = [x1, w]^T,

with Phi = e^{A dt} and G0, G1 the blocks of the exponential of an augmented matrix.
Unlike forward Euler it is stable for any dt and k_ij > 0; unlike holding the older
measurement (a zero-order hold on x1) it has no half-sample lag, so a vehicle moving at
constant velocity is estimated without bias.  The acceleration uses the u1 that was
applied over the interval (the controller's own output after its guards).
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
    """
    (Phi, G0, G1) of one observer axis of (66) over an interval dt.

    Flat tuples of 2x2 matrices (row-major); the columns of G0 and G1 act on the
    measured position and on the acceleration.  G1 is already divided by dt, so it
    multiplies the change of the inputs over the interval.
    """
    aug = [[0.0] * 6 for _ in range(6)]
    aug[0][0], aug[0][1], aug[0][2] = -k1 * dt, dt, k1 * dt
    aug[1][0], aug[1][2], aug[1][3] = -k2 * dt, k2 * dt, dt
    aug[2][4] = aug[3][5] = dt
    e = expm(aug)
    phi = (e[0][0], e[0][1], e[1][0], e[1][1])
    g0 = (e[0][2], e[0][3], e[1][2], e[1][3])
    g1 = (e[0][4] / dt, e[0][5] / dt, e[1][4] / dt, e[1][5] / dt)
    return phi, g0, g1


class Observer:
    """
    The observer (66) for both axes, in the paper's normalized variables.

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

    def propagate(self, dt, x0, y0, theta0, x1, y1, theta1, u1):
        """
        Advance (66) over dt: positions and pitch from (x0, y0, theta0) to (x1, y1, theta1).

        Both ends are measurements (paper variables); ``u1`` is the thrust applied over
        the interval.
        """
        (px, ax, bx), (py, ay, by) = self._transitions(dt)
        x1h, x2h, x3h, x4h = self.state
        wx0 = -math.sin(theta0) * u1
        wx1 = -math.sin(theta1) * u1
        wy0 = math.cos(theta0) * u1 - 1.0
        wy1 = math.cos(theta1) * u1 - 1.0
        dx, dwx, dy, dwy = x1 - x0, wx1 - wx0, y1 - y0, wy1 - wy0
        self.state = (
            px[0] * x1h + px[1] * x2h + ax[0] * x0 + ax[1] * wx0 + bx[0] * dx + bx[1] * dwx,
            px[2] * x1h + px[3] * x2h + ax[2] * x0 + ax[3] * wx0 + bx[2] * dx + bx[3] * dwx,
            py[0] * x3h + py[1] * x4h + ay[0] * y0 + ay[1] * wy0 + by[0] * dy + by[1] * dwy,
            py[2] * x3h + py[3] * x4h + ay[2] * y0 + ay[3] * wy0 + by[2] * dy + by[3] * dwy,
        )
        return self.state
