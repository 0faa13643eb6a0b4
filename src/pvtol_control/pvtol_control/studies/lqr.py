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
A linear baseline for the nested saturations (65): discrete LQR on the linearized model.

Model (2) with the altitude law (4)-(5) in place (u1 cos(theta) = r + 1, r -> 0 near
hover) and eps = 0, linearized about hover, leaves the lateral chain

    x'' = -theta,    theta'' = u2,        e = (x - x_d, x', theta, theta'),

in the paper's normalized variables.  The nested saturations (65) are, in their linear
region, u2 = -(-x - 4 x' + 6 theta + 4 theta'), all four poles at s = -1.  The baseline
here is u2 = -sat_a(K e): a state feedback on the same signals (the observer's (66) x'
estimate, measured x, theta, theta'), clipped to the same bound |u2| <= a of (7).

Why discrete: the controller runs at 1/T = 20 Hz and holds u2 between ticks (zero-order
hold), so K is the optimal gain for the loop that is actually flown: the exact ZOH
discretization (Ad, Bd) of the chain at T, and the discrete algebraic Riccati equation

    P = Ad' P Ad - Ad' P Bd (R + Bd' P Bd)^-1 Bd' P Ad + Q,
    K = (R + Bd' P Bd)^-1 Bd' P Ad.

It is solved with numpy alone by the structure-preserving doubling algorithm (Chu, Fan
and Lin 2005), which converges quadratically; scipy is not a runtime dependency (the
tests compare with scipy.linalg.solve_discrete_are).  Default weights Q = I, R = 1 give
poles with real parts -0.59 and -0.95 1/s, the speed of the nested saturations' linear
part, so the comparison is about robustness, not about a faster tuning.
"""

import numpy as np

from pvtol_control.core.observer import expm

#: Default LQR weights: state (x, x', theta, theta') in paper variables, and input u2.
DEFAULT_Q = (1.0, 1.0, 1.0, 1.0)
DEFAULT_R = 1.0


def lateral_model(epsilon=0.0):
    """
    Return (A, B) of the lateral chain of (2) linearized about hover (u1 = 1).

    State (x, x', theta, theta'); with eps != 0 the coupling eps u2 of (2) enters x''.
    """
    a = np.array([[0.0, 1.0, 0.0, 0.0],
                  [0.0, 0.0, -1.0, 0.0],
                  [0.0, 0.0, 0.0, 1.0],
                  [0.0, 0.0, 0.0, 0.0]])
    b = np.array([[0.0], [epsilon], [0.0], [1.0]])
    return a, b


def discretize(a, b, dt):
    """Exact zero-order-hold discretization (Ad, Bd) of (A, B) over dt."""
    n, m = b.shape
    aug = np.zeros((n + m, n + m))
    aug[:n, :n] = a * dt
    aug[:n, n:] = b * dt
    e = np.array(expm(aug.tolist()))
    return e[:n, :n], e[:n, n:]


def solve_dare(a, b, q, r, tol=1e-14, max_iter=100):
    """
    Solve the discrete algebraic Riccati equation by structured doubling; return P.

    Iterates A_k+1 = A_k W^-1 A_k, G_k+1 = G_k + A_k W^-1 G_k A_k',
    H_k+1 = H_k + A_k' H_k W^-1 A_k with W = I + G_k H_k, from A_0 = A,
    G_0 = B R^-1 B', H_0 = Q; H_k converges to the stabilizing solution P.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    q = np.asarray(q, dtype=float)
    r = np.atleast_2d(np.asarray(r, dtype=float))
    n = a.shape[0]
    eye = np.eye(n)
    ak = a.copy()
    gk = b @ np.linalg.solve(r, b.T)
    hk = q.copy()
    for _ in range(max_iter):
        with np.errstate(all='ignore'):
            w = eye + gk @ hk
            w_a = np.linalg.solve(w, ak)
            w_g = np.linalg.solve(w, gk)
            h_next = hk + ak.T @ hk @ w_a
            gk = gk + ak @ w_g @ ak.T
            ak = ak @ w_a
        if not np.all(np.isfinite(h_next)):
            break
        done = np.max(np.abs(h_next - hk)) <= tol * max(1.0, np.max(np.abs(h_next)))
        hk = 0.5 * (h_next + h_next.T)
        if done:
            return hk
    raise ArithmeticError('the Riccati doubling iteration did not converge '
                          '(is (A, B) stabilizable and Q > 0?)')


def dare_residual(a, b, q, r, p):
    """Largest |entry| of Ad' P Ad - P - Ad' P Bd (R + Bd' P Bd)^-1 Bd' P Ad + Q."""
    r = np.atleast_2d(r)
    bpa = b.T @ p @ a
    res = a.T @ p @ a - p - bpa.T @ np.linalg.solve(r + b.T @ p @ b, bpa) + q
    return float(np.max(np.abs(res)))


def dlqr(a, b, q, r):
    """Return (K, P): the discrete LQR gain u = -K x and the Riccati solution P."""
    p = solve_dare(a, b, q, r)
    r = np.atleast_2d(r)
    k = np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a)
    return k, p


def lateral_gain(rate_hz, q=DEFAULT_Q, r=DEFAULT_R):
    """
    Return K (4,) for u2 = -sat_a(K (x - x_d, x', theta, theta')) at the controller rate.

    ``q`` is the diagonal of Q, ``r`` the scalar R; the model is the eps = 0 chain,
    discretized with the controller's hold T = 1 / rate_hz.
    """
    q = np.asarray(q, dtype=float)
    if q.shape != (4,) or not np.all(q > 0.0) or not (r > 0.0):
        raise ValueError(f'LQR weights must be 4 positive state weights and R > 0, '
                         f'got Q = {q.tolist()}, R = {r!r}')
    a, b = lateral_model(0.0)
    ad, bd = discretize(a, b, 1.0 / rate_hz)
    k, _ = dlqr(ad, bd, np.diag(q), r)
    return k[0].copy()
