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

"""The gain checker against the paper's numbers and hand-derived ones."""

import math
from pathlib import Path

from pvtol_control.core import gains
import pytest

CONFIG = Path(__file__).resolve().parents[3] / 'config' / 'paper.yaml'
PAPER = {'a1': 0.4, 'a2': 0.04, 'a': 0.25, 'b': 0.12, 'c': 0.6, 'd': 0.03,
         'k11': 4.0, 'k12': 2.0, 'k21': 4.0, 'k22': 2.0}
# A set built to satisfy (56) and (31) at eps = 0: theta_bar = 0.302, M = (2/15) theta_bar^2.
GOOD = dict(PAPER, a=1.4, b=0.65, c=0.3, d=0.04)


def by_name(report):
    return {c.name: c for c in report.checks}


def test_paper_gains_fail_where_the_paper_breaks_its_constraints():
    report = gains.check_gains(PAPER, delta=1e-3, epsilon=0.0)
    failed = {c.name for c in report.failed}
    assert failed == {'b >= 2c + delta', 'd >= 3M + delta', 'theta_bar = c + 2 delta <= pi/10'}
    rows = by_name(report)
    assert rows['b >= 2c + delta'].margin == pytest.approx(0.12 - 1.2 - 1e-3)
    assert rows['theta_bar = c + 2 delta <= pi/10'].margin == pytest.approx(math.pi / 10 - 0.602)
    # M at eps = 0 is (2/15) theta_bar^2 (42)-(43): d >= 3M fails by 0.03 - 0.4 * 0.602^2 - d.
    assert rows['d >= 3M + delta'].margin == pytest.approx(0.03 - 0.4 * 0.602 ** 2 - 1e-3)
    assert rows['a >= 2b + delta'].ok


def test_bound_64_with_the_paper_gains():
    # delta = 0: theta_bar = 0.6, c1 = 0.2, c_theta = 2 * 0.4 * 0.6 / 0.2 + 0.6 = 3.0, and
    # (64) = (28 + 45 - 2 sqrt(2) sqrt(443)) / (7 (8 - 24 + 135)) = 13.4687 / 833.
    report = gains.check_gains(PAPER, delta=0.0, epsilon=0.0)
    bound = by_name(report)['|eps| a <= bound'].rhs
    assert bound == pytest.approx((73 - 2 * math.sqrt(2) * math.sqrt(443)) / 833, rel=1e-12)
    assert bound == pytest.approx(0.016169, abs=1e-6)
    assert bound / 0.25 == pytest.approx(0.0647, abs=1e-4)
    assert not by_name(gains.check_gains(PAPER, 0.0, epsilon=0.07)).get('|eps| a <= bound').ok


def test_a_gain_set_that_meets_every_constraint():
    report = gains.check_gains(GOOD, delta=1e-3, epsilon=0.0)
    assert report.ok, gains.format_report(report)
    # a larger coupling makes M grow until d >= 3M + delta fails
    assert 'd >= 3M + delta' in {c.name for c in gains.check_gains(GOOD, 1e-3, 0.05).failed}


def test_m_is_the_expanded_square_of_43():
    ct = gains.c_theta(0.4, 0.2, 0.3)
    eps_a = 0.01
    cc = 2 / 15 * (1 + ct * eps_a - eps_a)
    theta = 0.2
    square = (math.sqrt(cc) * theta + ct * eps_a / (2 * math.sqrt(cc))) ** 2
    m43 = square + eps_a - 0.25 * eps_a ** 2 * ct ** 2 / cc
    assert gains.big_m(theta, 0.3, eps_a, 0.4, 0.2) == pytest.approx(m43, rel=1e-12)


def test_lyapunov_p_of_69():
    for k1, k2 in ((4.0, 2.0), (1.5, 7.0)):
        solved = gains.solve_lyapunov_block(k1, k2)
        assert gains.lyapunov_residual(solved, k1, k2) < 1e-12
        assert solved == pytest.approx(gains.printed_p_block(k1, k2, -1.0), abs=1e-12)
        assert gains.lyapunov_residual(gains.printed_p_block(k1, k2, +1.0), k1, k2) >= 1.0
    assert gains.solve_lyapunov_block(4.0, 2.0) == pytest.approx((0.375, -0.5, -0.5, 1.1875))


def test_cli_strict_exit_status(capsys, tmp_path):
    assert gains.main([str(CONFIG)]) == 0
    assert gains.main([str(CONFIG), '--strict']) == 1
    out = capsys.readouterr().out
    assert 'b >= 2c + delta' in out and 'FAILS' in out and 'must be -1/2' in out
    good = tmp_path / 'good.yaml'
    body = ''.join(f'    {k}: {v!r}\n' for k, v in GOOD.items())
    good.write_text('/**/pvtol_controller:\n  ros__parameters:\n' + body)
    assert gains.main([str(good), '--strict']) == 0
    assert 'all constraints hold' in capsys.readouterr().out


def test_cli_refuses_a_bad_file(capsys, tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/**/pvtol_controller:\n  ros__parameters:\n    a: 1\n')
    assert gains.main([str(bad)]) == 2
    assert 'a: 1 is an integer' in capsys.readouterr().err
    assert gains.main([str(tmp_path / 'missing.yaml')]) == 2
