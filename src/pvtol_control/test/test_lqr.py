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

"""The LQR baseline: its Riccati solution, its gain and the sampled loop it closes."""

import numpy as np
from pvtol_control.core.observer import axis_transition
from pvtol_control.studies import lqr
import pytest

T = 1.0 / 20.0
#: The nested saturations (65) in their linear region: u2 = -K e, e = (x, x', theta, theta').
NESTED_LINEAR = np.array([-1.0, -4.0, 6.0, 4.0])


@pytest.fixture(scope='module')
def plant():
    a, b = lqr.lateral_model(0.0)
    return lqr.discretize(a, b, T)


def test_discretization_is_the_exact_zoh_of_the_chain(plant):
    ad, bd = plant
    # The chain is nilpotent: e^{AT} and its integral are the polynomials in T.
    assert ad == pytest.approx(np.array([[1, T, -T**2 / 2, -T**3 / 6], [0, 1, -T, -T**2 / 2],
                                         [0, 0, 1, T], [0, 0, 0, 1]]), abs=1e-15)
    assert bd[:, 0] == pytest.approx([-T**4 / 24, -T**3 / 6, T**2 / 2, T], abs=1e-15)


def test_riccati_solution_solves_the_dare_and_matches_scipy(plant):
    ad, bd = plant
    q = np.eye(4)
    p = lqr.solve_dare(ad, bd, q, 1.0)
    assert lqr.dare_residual(ad, bd, q, 1.0, p) <= 1e-9 * np.max(np.abs(p))
    assert np.all(np.linalg.eigvalsh(p) > 0.0) and np.array_equal(p, p.T)
    linalg = pytest.importorskip('scipy.linalg')
    reference = linalg.solve_discrete_are(ad, bd, q, np.array([[1.0]]))
    assert np.max(np.abs(p - reference)) <= 1e-9 * np.max(np.abs(reference))
    # A wrong P is not accepted by the residual: it can fail.
    assert lqr.dare_residual(ad, bd, q, 1.0, 1.01 * p) > 0.1


def test_gain_places_the_closed_loop_poles_near_the_nested_saturations(plant):
    ad, bd = plant
    k = lqr.lateral_gain(20.0)
    assert k == pytest.approx([-0.92595, -2.87349, 3.99567, 2.95110], abs=1e-5)
    poles = np.log(np.linalg.eigvals(ad - np.outer(bd[:, 0], k))) / T
    assert np.sort(poles.real) == pytest.approx([-0.9510, -0.9510, -0.5877, -0.5877], abs=1e-3)
    a, b = lqr.lateral_model(0.0)
    nested = np.linalg.eigvals(a - np.outer(b[:, 0], NESTED_LINEAR))
    assert nested == pytest.approx(np.full(4, -1.0), abs=1e-3)   # (s + 1)^4


def sampled_loop(k, eps=0.0, k1=4.0, k2=2.0):
    """
    Return the linearized 20 Hz loop: plant (ZOH), observer (66) as the controller runs it.

    State (x, x', theta, theta', xh1, xh2) at a tick, after the observer's update; the
    observer is driven by x and w = -theta (u1 = 1) with the first-order hold of
    Observer.propagate; u2 = -K (x, xh2, theta, theta').
    """
    a, b = lqr.lateral_model(eps)
    ad, bd = lqr.discretize(a, b, T)
    phi, g0, g1 = (np.array(m).reshape(2, 2) for m in axis_transition(k1, k2, T))
    c = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.0]])       # (x, w)
    pick_s = np.diag([1.0, 0.0, 1.0, 1.0])
    pick_h = np.zeros((4, 2))
    pick_h[1, 1] = 1.0
    u_s = -k @ pick_s                       # u = u_s s + u_h xh
    u_h = -k @ pick_h
    s_next_s = ad + bd @ u_s[None, :]
    s_next_h = bd @ u_h[None, :]
    h_next_s = g0 @ c + g1 @ c @ (s_next_s - np.eye(4))
    h_next_h = phi + g1 @ c @ s_next_h
    return np.block([[s_next_s, s_next_h], [h_next_s, h_next_h]])


def test_lqr_with_the_observer_stabilizes_the_sampled_loop():
    k = lqr.lateral_gain(20.0)
    radius = np.max(np.abs(np.linalg.eigvals(sampled_loop(k))))
    assert radius == pytest.approx(0.9710, abs=1e-3)     # e^{-0.588 T}: the plant's poles
    assert radius < 1.0
    assert np.max(np.abs(np.linalg.eigvals(sampled_loop(NESTED_LINEAR)))) < 1.0
    # The check can fail: the opposite gain destabilizes the loop.
    assert np.max(np.abs(np.linalg.eigvals(sampled_loop(-k)))) > 1.0


def test_refuses_bad_weights_and_unstabilizable_plants():
    with pytest.raises(ValueError, match='LQR weights'):
        lqr.lateral_gain(20.0, q=(1.0, 0.0, 1.0, 1.0))
    with pytest.raises(ValueError, match='LQR weights'):
        lqr.lateral_gain(20.0, r=-1.0)
    with pytest.raises(ArithmeticError, match='did not converge'):
        lqr.solve_dare(np.diag([2.0, 0.5]), np.zeros((2, 1)), np.eye(2), 1.0)
