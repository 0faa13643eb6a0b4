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

"""The gain designer's pure part: the sets it builds against the gain checker."""

import math

from pvtol_control.core import design, gains
import pytest

PAPER = {'a1': 0.4, 'a2': 0.04, 'a': 0.25, 'b': 0.12, 'c': 0.6, 'd': 0.03,
         'k11': 4.0, 'k12': 2.0, 'k21': 4.0, 'k22': 2.0}
OBS = {'k11': 4.0, 'k12': 2.0, 'k21': 4.0, 'k22': 2.0}


def test_a_double_root_has_the_smallest_c_theta_bar_of_15():
    a1, a2 = design.altitude_gains(1.3)
    assert (a1, a2) == pytest.approx((2.6, 1.69))
    c1, c2 = gains.altitude_roots(a1, a2)
    assert c1 == pytest.approx(1.3) and c2 == pytest.approx(1.3)
    # the same slow pole with distinct roots: larger c_theta_bar, so (64) allows less
    assert gains.c_theta(a1, c1, 0.2) == pytest.approx(5 * 0.2)
    assert gains.c_theta(1.3 + 2.6, 1.3, 0.2) > gains.c_theta(a1, c1, 0.2)


@pytest.mark.parametrize('eps', [0.0, 0.01, 0.02])
@pytest.mark.parametrize('c', [0.12, 0.18, 0.24])
def test_lateral_sets_hold_every_constraint_with_margin_delta(eps, c):
    spec = design.Spec(epsilon=eps)
    a1, _ = design.altitude_gains(1.0)
    lat = design.lateral_gains(c, spec, a1, 1.0)
    assert lat is not None
    g = dict(lat, a1=a1, a2=1.0, **OBS)
    m = design.margins(g, eps, spec.delta)
    assert min(m.values()) >= spec.delta
    # (56)'s chain is as tight as the margin allows: a and b no larger than needed
    assert m['a >= 2b + delta'] < 2 * spec.delta
    assert m['b >= 2c + delta'] < 2 * spec.delta
    assert m['c >= 2d + M + delta'] < 2 * spec.delta      # d at the top of its interval


def test_a_coupling_too_large_for_the_proof_leaves_no_set():
    spec = design.Spec(epsilon=0.05)
    a1, _ = design.altitude_gains(1.0)
    assert design.largest_c(spec, a1, 1.0) is None
    assert all(design.lateral_gains(c / 100, spec, a1, 1.0) is None
               or not design.covered(dict(design.lateral_gains(c / 100, spec, a1, 1.0),
                                          a1=a1, a2=1.0, **OBS), 0.05, spec.delta)
               for c in range(2, 31))


def test_the_largest_c_shrinks_as_the_coupling_grows():
    a1, _ = design.altitude_gains(1.0)
    # the largest pitch binds first (theta_bar <= 15 deg with margin delta) ...
    assert design.largest_c(design.Spec(epsilon=0.0), a1, 1.0) == pytest.approx(
        math.radians(15.0) - 3e-3, abs=1e-4)
    # ... and without it (31), theta_bar <= pi/10, then (56) with M of (43) and (64)
    levels = (0.0, 0.02, 0.022, 0.025)
    specs = [design.Spec(epsilon=e, max_pitch=math.radians(30.0)) for e in levels]
    tops = [design.largest_c(s, a1, 1.0) for s in specs]
    assert tops[0] == pytest.approx(math.pi / 10 - 3e-3, abs=1e-4)
    assert tops[0] > tops[1] > tops[2] > tops[3] > 0.0
    assert design.largest_c(design.Spec(epsilon=0.03), a1, 1.0) is None   # too much coupling
    for spec, c in zip(specs[1:], tops[1:]):
        g = dict(design.lateral_gains(c, spec, a1, 1.0), a1=a1, a2=1.0, **OBS)
        assert design.covered(g, spec.epsilon, 1e-3)
        above = design.lateral_gains(c + 2e-3, spec, a1, 1.0)      # just above: none holds
        assert above is None or not design.covered(
            dict(above, a1=a1, a2=1.0, **OBS), spec.epsilon, 1e-3)


def test_tolerated_epsilon_is_where_the_first_constraint_breaks():
    a1, _ = design.altitude_gains(1.0)
    g = dict(design.lateral_gains(0.2, design.Spec(epsilon=0.02), a1, 1.0), a1=a1, a2=1.0,
             **OBS)
    tol = design.tolerated_epsilon(g, 1e-3)
    assert tol > 0.02
    assert design.covered(g, tol, 1e-3, margin=0.0)
    assert not design.covered(g, tol + 1e-4, 1e-3, margin=0.0)
    # the paper's gains break three constraints at eps = 0: the proof covers no coupling
    assert design.tolerated_epsilon(PAPER, 1e-3) == 0.0
    # and (64) alone, as the checker prints it: |eps| <= 0.065
    assert design.epsilon_64(PAPER, 1e-3) == pytest.approx(0.0646, abs=1e-4)


def test_the_yaml_floats_keep_their_decimal_point():
    assert design._num(1.0) == '1.0'
    assert design._num(1e-5) == '0.00001'
    assert float(design._num(0.9967)) == 0.9967
