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
Each tick has its own dt (a ROS timer's, or the samples' stamps'), so ``transition``
computes them in closed form: A dt = a I + N with a = -k1 dt / 2 and N^2 = r^2 I
(r = sqrt(k1^2 / 4 - k2) dt, imaginary for complex eigenvalues), so any function of
A dt is even I + odd N from its values at a -+ r; Phi = phi_0(A dt),
G0 = dt phi_1(A dt) B and G1 = dt phi_2(A dt) B with phi_k(z) = sum z^n / (n + k)!,
evaluated stably near zero and Taylor-expanded where the eigenvalues nearly coincide.
A few microseconds against half a millisecond for the exponential of the 6 x 6
augmented matrix, which ``axis_transition`` keeps as the reference (the tests hold the
two together to 1e-12).
"""

import cmath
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


def _phi(k, z):
    """phi_k(z) = sum z^n / (n + k)! (phi_0 is e^z): the series near 0, complex z too."""
    if abs(z) > 0.5:                          # the closed forms lose no digit out here
        if k == 0:
            return cmath.exp(z)
        if k == 1:
            return (cmath.exp(z) - 1.0) / z
        return (cmath.exp(z) - 1.0 - z) / (z * z)
    term = 1.0 / math.factorial(k)
    total, n = term, 0
    while abs(term) > 1e-18 * max(1.0, abs(total)):
        n += 1
        term = term * z / (n + k)
        total += term
    return total


def _phi_derivative(k, m, z):
    """Return the m-th derivative of phi_k at z (|z| <= 2), by its series."""
    total = 0.0
    for n in range(m, 60):
        total += math.factorial(n) / math.factorial(n - m) * z ** (n - m) / math.factorial(n + k)
    return total


def _split(k, a, r):
    """(even, odd) parts of phi_k at a -+ r: f(aI + N) = even I + odd N with N^2 = r^2 I."""
    if abs(r) > 1e-3:
        plus, minus = _phi(k, a + r), _phi(k, a - r)
        return 0.5 * (plus + minus), 0.5 * (plus - minus) / r
    r2 = r * r
    return (_phi(k, a) + _phi_derivative(k, 2, a) * r2 / 2.0,
            _phi_derivative(k, 1, a) + _phi_derivative(k, 3, a) * r2 / 6.0)


def transition(k1, k2, dt):
    """
    (Phi, G0, G1) of ``axis_transition`` in closed form (see the module docstring).

    With A dt = a I + N (a = -k1 dt / 2, N^2 = r^2 I, r = sqrt(k1^2 / 4 - k2) dt, complex
    for complex eigenvalues): Phi = phi_0(A dt), G0 = dt phi_1(A dt) B and
    G1 = dt phi_2(A dt) B, each phi_k(A dt) = even I + odd N from phi_k at a -+ r.
    """
    a = -0.5 * k1 * dt
    r = cmath.sqrt(0.25 * k1 * k1 - k2) * dt
    if abs(r) <= 1e-3 and abs(a) > 2.0:
        return axis_transition(k1, k2, dt)    # nearly repeated and stiff: the reference
    n00, n01, n10, n11 = (-k1 * dt - a, dt, -k2 * dt, -a)   # N = A dt - a I

    def matrix(k):
        even, odd = _split(k, a, r)
        return ((even + odd * n00).real, (odd * n01).real, (odd * n10).real,
                (even + odd * n11).real)

    def times_b(m):                           # dt M B, B = [[k1, 0], [k2, 1]]
        return (dt * (m[0] * k1 + m[1] * k2), dt * m[1], dt * (m[2] * k1 + m[3] * k2),
                dt * m[3])
    return matrix(0), times_b(matrix(1)), times_b(matrix(2))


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
            self._tx = transition(self.k11, self.k12, dt)
            self._ty = transition(self.k21, self.k22, dt)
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
