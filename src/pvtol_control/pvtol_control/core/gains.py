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
Gain checker: the paper's constraints (56), (31), the bound (64) and the observer's P.

Run as ``python -m pvtol_control.core.gains PARAMS_FILE [--strict]``: prints one row per
constraint with its margin (how far it holds: negative means it fails); with
``--strict`` the exit status is 1 when any constraint fails.

What is computed, with the paper's equation numbers:

- c1, c2 of (10): the roots of s^2 - a1 s + a2 (real and positive for the bounds
  (11)-(13) to hold); c1 is taken as the smaller, the conservative choice in (13), (15).
- theta_bar = c + 2 delta (30); c_theta_bar = 2 a1 theta_bar / c1 + theta_bar (15);
  C = (2/15)(1 + c_theta_bar |eps| a - |eps| a) (42); and
  M = C theta^2 + c_theta_bar |eps| a |theta| + |eps| a, the expanded square of (43),
  taken at its worst case theta = theta_bar.
- (56): a >= 2b + delta, b >= 2c + delta, c >= 2d + M + delta, d >= 3M + delta, and
  (31): theta_bar <= pi/10.
- (64): |eps| a below the bound that gives a real solution of (63).
- (69): P solved from P A + A^T P = -I for each observer block of (66), compared with
  the printed formula; the printed (4,3) entry +1/2 breaks symmetry and must be -1/2.
- (70): the observer's perturbation bound |eps| a < sqrt(lmax / lmin) / (2 lmax).
"""

import argparse
from dataclasses import dataclass
import math
import sys

from pvtol_control.nodes.params import CONTROLLER_PARAMS, NODE_NAME
from pvtol_control.nodes.paramspec import load_params_file, ParamError


@dataclass(frozen=True)
class Check:
    """One constraint: ``lhs`` relation ``rhs``, and its margin (>= 0 when it holds)."""

    name: str
    equation: str
    lhs: float
    rhs: float
    margin: float

    @property
    def ok(self):
        """Whether the constraint holds."""
        return self.margin >= 0.0


def altitude_roots(a1, a2):
    """(c1, c2) of (10): c1 + c2 = a1, c1 c2 = a2, c1 <= c2; None if not real."""
    disc = a1 * a1 - 4.0 * a2
    if abs(disc) <= 1e-12 * a1 * a1:
        # A double root, as with the paper's a1 = 0.4, a2 = 0.04: rounding must not
        # split it (the square root would turn 1e-17 into 3e-9) or make it complex.
        disc = 0.0
    if disc < 0.0:
        return None
    root = math.sqrt(disc)
    return 0.5 * (a1 - root), 0.5 * (a1 + root)


def c_theta(a1, c1, theta_bar):
    """c_theta_bar of (15)."""
    return 2.0 * a1 * theta_bar / c1 + theta_bar


def big_m(theta, theta_bar, eps_a, a1, c1):
    """M(theta, theta_bar, |eps|, a) of (42)-(43), with ``eps_a`` = |eps| a."""
    ct = c_theta(a1, c1, theta_bar)
    cc = 2.0 / 15.0 * (1.0 + ct * eps_a - eps_a)
    return cc * theta * theta + ct * eps_a * abs(theta) + eps_a


def eps_a_bound(ct):
    """Return the right-hand side of (64): the largest |eps| a for a real solution of (63)."""
    num = 28.0 + 15.0 * ct - 2.0 * math.sqrt(2.0) * math.sqrt(83.0 + 120.0 * ct)
    return num / (7.0 * (8.0 - 8.0 * ct + 15.0 * ct * ct))


def printed_p_block(k1, k2, lower_sign=-1.0):
    """Return a 2x2 block of P as (69) prints it; the printed (4,3) entry has lower_sign +1."""
    return ((1.0 + k2) / (2.0 * k1), -0.5,
            lower_sign * 0.5, (1.0 + k1 * k1 + k2) / (2.0 * k1 * k2))


def solve_lyapunov_block(k1, k2):
    """
    Solve P A + A^T P = -I for A = [[-k1, 1], [-k2, 0]] of (66), P = [[p, q], [r, s]].

    The four scalar equations are solved as a linear system (Cramer's rule on the
    Kronecker form), not from the paper's formula, so that the formula can be checked.
    """
    # Unknowns (p, q, r, s); equations are the entries (1,1), (1,2), (2,1), (2,2) of
    # P A + A^T P + I = 0 with A = [[-k1, 1], [-k2, 0]].
    rows = [
        [-2.0 * k1, -k2, -k2, 0.0],
        [1.0, -k1, 0.0, -k2],
        [1.0, 0.0, -k1, -k2],
        [0.0, 1.0, 1.0, 0.0],
    ]
    rhs = [-1.0, 0.0, 0.0, -1.0]
    return tuple(_solve(rows, rhs))


def _solve(a, b):
    n = len(b)
    m = [row[:] + [b[i]] for i, row in enumerate(a)]
    for col in range(n):
        pivot = max(range(col, n), key=lambda r: abs(m[r][col]))
        m[col], m[pivot] = m[pivot], m[col]
        if abs(m[col][col]) < 1e-15:
            raise ValueError('singular Lyapunov system')
        for r in range(n):
            if r != col:
                f = m[r][col] / m[col][col]
                m[r] = [v - f * w for v, w in zip(m[r], m[col])]
    return [m[i][n] / m[i][i] for i in range(n)]


def lyapunov_residual(block, k1, k2):
    """Largest |entry| of P A + A^T P + I for a 2x2 block (p, q, r, s)."""
    p, q, r, s = block
    pa = ((-k1 * p - k2 * q, p), (-k1 * r - k2 * s, r))
    atp = ((-k1 * p - k2 * r, -k1 * q - k2 * s), (p, q))
    res = [pa[i][j] + atp[i][j] + (1.0 if i == j else 0.0) for i in range(2) for j in range(2)]
    return max(abs(v) for v in res)


def block_eigenvalues(block):
    """Eigenvalues (min, max) of a symmetric 2x2 block (p, q, q, s)."""
    p, q, _, s = block
    mean = 0.5 * (p + s)
    rad = math.hypot(0.5 * (p - s), q)
    return mean - rad, mean + rad


@dataclass(frozen=True)
class Report:
    """The checker's verdict: constraint rows plus the observer's P check."""

    checks: tuple
    notes: tuple

    @property
    def ok(self):
        """Whether every constraint holds."""
        return all(c.ok for c in self.checks)

    @property
    def failed(self):
        """Return the constraints that fail."""
        return tuple(c for c in self.checks if not c.ok)


def check_gains(p, delta=1e-3, epsilon=0.0):
    """
    Check gain dict ``p`` (a1 a2 a b c d k11 k12 k21 k22) against the paper.

    ``delta`` is the small delta of (56); ``epsilon`` the |eps| assumed for M and (64).
    """
    a1, a2, a, b, c, d = (p[k] for k in ('a1', 'a2', 'a', 'b', 'c', 'd'))
    eps_a = abs(epsilon) * a
    checks = []
    notes = []
    roots = altitude_roots(a1, a2)
    if roots is None or roots[0] <= 0.0:
        checks.append(Check('c1, c2 real and > 0', '(10)', a1 * a1, 4.0 * a2,
                            a1 * a1 - 4.0 * a2 if roots is None else roots[0]))
        c1 = math.sqrt(a2)
    else:
        c1 = roots[0]
        checks.append(Check('c1, c2 real and > 0', '(10)', c1, 0.0, c1))
    theta_bar = c + 2.0 * delta
    ct = c_theta(a1, c1, theta_bar)
    m = big_m(theta_bar, theta_bar, eps_a, a1, c1)
    checks += [
        Check('a >= 2b + delta', '(21),(56)', a, 2.0 * b + delta, a - 2.0 * b - delta),
        Check('b >= 2c + delta', '(32),(56)', b, 2.0 * c + delta, b - 2.0 * c - delta),
        Check('c >= 2d + M + delta', '(47),(56)', c, 2.0 * d + m + delta,
              c - 2.0 * d - m - delta),
        Check('d >= 3M + delta', '(53),(56)', d, 3.0 * m + delta, d - 3.0 * m - delta),
        Check('theta_bar = c + 2 delta <= pi/10', '(30),(31)', theta_bar, math.pi / 10.0,
              math.pi / 10.0 - theta_bar),
    ]
    bound = eps_a_bound(ct)
    checks.append(Check('|eps| a <= bound', '(64)', eps_a, bound, bound - eps_a))
    notes.append(f'c1 = {c1:.6g}, theta_bar = {theta_bar:.6g}, c_theta_bar = {ct:.6g}, '
                 f'M = {m:.6g} (at theta = theta_bar, |eps| = {abs(epsilon):.6g})')
    notes.append(f'(64) allows |eps| a <= {bound:.6g}, i.e. |eps| <= {bound / a:.6g} '
                 f'with a = {a:g}')
    for axis, k1, k2 in (('x', p['k11'], p['k12']), ('y', p['k21'], p['k22'])):
        solved = solve_lyapunov_block(k1, k2)
        formula = printed_p_block(k1, k2, lower_sign=-1.0)
        as_printed = printed_p_block(k1, k2, lower_sign=+1.0)
        lmin, lmax = block_eigenvalues(solved)
        obs_bound = math.sqrt(lmax / lmin) / (2.0 * lmax)
        diff = max(abs(u - v) for u, v in zip(solved, formula))
        checks.append(Check(f'observer {axis}: |eps| a < sqrt(lmax/lmin)/(2 lmax)', '(70)',
                            eps_a, obs_bound, obs_bound - eps_a))
        notes.append(
            f'(69) {axis} block: solved P = [[{solved[0]:.6g}, {solved[1]:.6g}], '
            f'[{solved[2]:.6g}, {solved[3]:.6g}]], '
            f'residual {lyapunov_residual(solved, k1, k2):.1e}; '
            f'formula with -1/2 differs by {diff:.1e}')
        if axis == 'y':
            notes.append(
                f'(69) as printed, entry (4,3) = +1/2: P A + A^T P + I has residual '
                f'{lyapunov_residual(as_printed, k1, k2):.3g} and P is not symmetric; '
                'the entry must be -1/2')
    return Report(tuple(checks), tuple(notes))


def format_report(report):
    """Format the report as a text table, one row per constraint, then the notes."""
    lines = [f'{"constraint":<48} {"eq.":<10} {"lhs":>10} {"rhs":>10} {"margin":>10}  verdict']
    for c in report.checks:
        lines.append(f'{c.name:<48} {c.equation:<10} {c.lhs:>10.4g} {c.rhs:>10.4g} '
                     f'{c.margin:>10.4g}  {"ok" if c.ok else "FAILS"}')
    lines.extend(report.notes)
    failed = report.failed
    lines.append('all constraints hold' if not failed else
                 f'{len(failed)} constraint(s) fail: ' + '; '.join(c.name for c in failed))
    return '\n'.join(lines)


def main(argv=None):
    """Command line entry point; returns the exit status."""
    parser = argparse.ArgumentParser(
        prog='python -m pvtol_control.core.gains',
        description="Check controller gains against the paper's constraints (56), (31), "
                    "(64), (70) and the observer's Lyapunov matrix (69).")
    parser.add_argument('params_file', help='ROS 2 params file with a pvtol_controller section')
    parser.add_argument('--strict', action='store_true',
                        help='exit with status 1 when any constraint fails')
    parser.add_argument('--delta', type=float, default=None,
                        help='the delta of (56) (default: gain_check_delta of the file)')
    parser.add_argument('--epsilon', type=float, default=None,
                        help='the |eps| assumed (default: gain_check_epsilon of the file)')
    args = parser.parse_args(argv)
    try:
        params = load_params_file(args.params_file, NODE_NAME, CONTROLLER_PARAMS)
    except ParamError as error:
        print(f'error: {error}', file=sys.stderr)
        return 2
    delta = params['gain_check_delta'] if args.delta is None else args.delta
    epsilon = params['gain_check_epsilon'] if args.epsilon is None else args.epsilon
    for name, value in (('--delta', delta), ('--epsilon', epsilon)):
        if not math.isfinite(value) or value < 0.0:
            print(f'error: {name} must be finite and >= 0, got {value!r}', file=sys.stderr)
            return 2
    report = check_gains(params, delta=delta, epsilon=epsilon)
    print(format_report(report))
    return 1 if args.strict and not report.ok else 0


if __name__ == '__main__':
    sys.exit(main())
