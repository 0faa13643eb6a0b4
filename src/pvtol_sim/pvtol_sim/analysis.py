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
Robustness map: settle time or failure over eps x initial pitch, against the bound (64).

``python -m pvtol_sim.analysis robustness`` flies the closed loop of a params
file (default: the paper's, config/paper.yaml) on a grid of the coupling eps of (2) and the
initial pitch, with ``batch.simulate``, for the nested saturations (65) and for the LQR
baseline of ``lqr`` (same observer (66), same altitude law (4)-(5), same |u2| <= a of
(7)).  It writes the CSV of every cell, a PNG with both maps side by side and the bound
(64) drawn as the lines eps = +-bound / a, and prints a summary: the eps interval around
0 that settles, next to the interval (64) guarantees.

Outcome of a cell (see ``batch``): settled (settle time: |x - x_d| <= 1 cm,
|z - z_d| <= 5 mm, |pitch| <= 0.5 deg from then to the end), not settled by the end, or
diverged (|pitch| beyond the limit, default the controller's max_tilt, or not finite).
"""

import argparse
import csv
import math
import os
import sys
import time

import numpy as np

from pvtol_control.core.gains import check_gains
from pvtol_control.nodes.configfiles import find_config
from pvtol_control.nodes.paramspec import ParamError
from pvtol_control.studies import lqr
from pvtol_sim import batch

CONTROLLERS = ('nested', 'lqr')
LABELS = {'nested': 'nested saturations (65)', 'lqr': 'LQR baseline, |u2| <= a'}
#: The map's grid and run length (the robustness subcommand's defaults): eps from -1 to 1
#: in 81 steps, the initial pitch from -60 to 60 deg in 49, 60 s runs (the paper's).
MAP_GRID = {'eps': (-1.0, 1.0, 81), 'pitch0_deg': (-60.0, 60.0, 49), 'duration': 60.0}
CSV_COLUMNS = ('controller', 'epsilon', 'pitch0_deg', 'outcome', 'settle_time_s',
               'fail_time_s', 'max_abs_pitch_deg', 'final_x_m', 'final_z_m', 'final_pitch_deg')


class ProgressBar:
    """A plain text progress bar on stderr (no dependency); silent when ``quiet``."""

    def __init__(self, total, quiet=False, stream=None, width=30):
        self.total, self.quiet, self.width = total, quiet, width
        self.stream = sys.stderr if stream is None else stream
        self.start = time.monotonic()
        self._shown = -1

    def show(self, done, label=''):
        """Draw the bar for ``done`` units out of the total (redraws at most 100 times)."""
        if self.quiet:
            return
        frac = min(1.0, max(0.0, done / self.total))
        pct = int(frac * 100)
        if pct == self._shown:
            return
        self._shown = pct
        filled = int(frac * self.width)
        elapsed = time.monotonic() - self.start
        self.stream.write(f'\r[{"#" * filled}{"." * (self.width - filled)}] {pct:3d}% '
                          f'{elapsed:5.1f} s {label:<28}')
        self.stream.flush()

    def close(self):
        """End the bar's line."""
        if not self.quiet:
            self.stream.write('\n')
            self.stream.flush()


def eps_bound(gains):
    """Return the largest |eps| for which (64) holds with these gains: bound / a."""
    report = check_gains(gains, delta=gains['gain_check_delta'])
    row = next(c for c in report.checks if c.equation == '(64)')
    return row.rhs / gains['a']


def run_grid(settings, eps_values, pitch0_deg, duration, controllers=CONTROLLERS,
             lqr_q=lqr.DEFAULT_Q, lqr_r=lqr.DEFAULT_R, pitch_limit=None, method='rotation',
             progress=None):
    """
    Fly every (eps, pitch0) cell for each controller; return {controller: BatchResult}.

    The grid is pitch0 along rows and eps along columns, flattened row by row.
    ``progress(fraction, label)`` is called as the runs advance.
    """
    e, p = np.meshgrid(np.asarray(eps_values, dtype=float),
                       np.asarray(pitch0_deg, dtype=float))
    k = lqr.lateral_gain(settings.gains['rate_hz'], lqr_q, lqr_r)
    results = {}
    for n, name in enumerate(controllers):
        def step(frac, n=n, name=name):
            if progress is not None:
                progress((n + frac) / len(controllers), LABELS[name])
        results[name] = batch.simulate(settings, e.ravel(), np.radians(p.ravel()), duration,
                                       controller=name, lqr_gain=k, pitch_limit=pitch_limit,
                                       method=method, progress=step)
    return results


def outcome(result):
    """Return the outcome of each cell: 'settled', 'not settled' or 'diverged'."""
    out = np.where(result.failed, 'not settled', 'settled').astype(object)
    out[result.diverged] = 'diverged'
    return out


def write_csv(path, results):
    """
    Write one row per controller and cell; empty fields where a time does not apply.

    The final state is the one at the end of the run, or where a diverged run froze.
    """
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)

    def num(v):
        return '' if not math.isfinite(v) else repr(float(v))

    with open(path, 'w', newline='', encoding='utf-8') as stream:
        writer = csv.writer(stream)
        writer.writerow(CSV_COLUMNS)
        for name, r in results.items():
            for j, what in enumerate(outcome(r)):
                writer.writerow((name, repr(float(r.epsilon[j])),
                                 f'{np.degrees(r.pitch0[j]):.12g}', what,
                                 num(r.settle_time[j]), num(r.fail_time[j]),
                                 repr(float(np.degrees(r.max_abs_pitch[j]))),
                                 num(r.final[0, j]), num(r.final[2, j]),
                                 num(np.degrees(r.final[4, j]))))


def settled_eps_interval(result, eps_values, pitch0_deg, max_abs_pitch0):
    """
    Return (lo, hi): the grid eps around 0 where every |pitch0| <= max_abs_pitch0 settles.

    Contiguous from the eps column nearest 0; None if that column itself fails.
    """
    eps_values = np.asarray(eps_values, dtype=float)
    rows = np.abs(np.asarray(pitch0_deg, dtype=float)) <= max_abs_pitch0 + 1e-9
    ok = ~result.failed.reshape(len(pitch0_deg), len(eps_values))[rows].any(axis=0)
    j0 = int(np.argmin(np.abs(eps_values)))
    if not rows.any() or not ok[j0]:
        return None
    lo = hi = j0
    while lo > 0 and ok[lo - 1]:
        lo -= 1
    while hi < len(eps_values) - 1 and ok[hi + 1]:
        hi += 1
    return float(eps_values[lo]), float(eps_values[hi])


def summary_lines(results, eps_values, pitch0_deg, bound, paper_pitch0_deg):
    """Return the printed summary: counts and the settled eps intervals per controller."""
    span = float(np.max(np.abs(pitch0_deg)))
    lines = [f'bound (64) for these gains: |eps| <= {bound:.4g}']
    for name, r in results.items():
        what = outcome(r)
        lines.append(f'{LABELS[name]}: {np.sum(what == "settled")} settled, '
                     f'{np.sum(what == "not settled")} not settled, '
                     f'{np.sum(what == "diverged")} diverged of {len(what)}')
        edges = (float(np.min(eps_values)), float(np.max(eps_values)))
        for limit in sorted({abs(paper_pitch0_deg), 10.0, 20.0, 30.0, span}):
            if limit > span:
                continue
            iv = settled_eps_interval(r, eps_values, pitch0_deg, limit)
            text = 'none (eps = 0 does not settle)' if iv is None else (
                f'[{iv[0]:+.3g}, {iv[1]:+.3g}]'
                + (' (grid edge)' if edges[0] in iv or edges[1] in iv else '')
                + f', {min(-iv[0], iv[1]) / bound:.1f}x the bound')
            lines.append(f'  every |pitch0| <= {limit:g} deg settles for eps in {text}')
        stuck = (what == 'not settled')
        if stuck.any():
            far = np.abs(r.final[0][stuck] - 0.0)
            lines.append(f'  not settled: |x| at the end {np.min(far):.3g} to {np.max(far):.3g} m '
                         f'(median {np.median(far):.3g} m), |pitch| at the end <= '
                         f'{np.degrees(np.max(np.abs(r.final[4][stuck]))):.2g} deg')
    return lines


def plot(path, results, eps_values, pitch0_deg, bound, duration, title,
         paper_point=None):
    """Draw the heat maps side by side: settle time, or failure, with the bound (64)."""
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch
    import matplotlib.pyplot as plt

    eps_values = np.asarray(eps_values, dtype=float)
    pitch0_deg = np.asarray(pitch0_deg, dtype=float)
    shape = (len(pitch0_deg), len(eps_values))
    fig, axes = plt.subplots(1, len(results), figsize=(6.2 * len(results), 5.0),
                             sharey=True, squeeze=False, constrained_layout=True)
    fail_cmap = ListedColormap(['#c8c8c8', '#8b1a1a'])
    mesh = None
    for ax, (name, r) in zip(axes[0], results.items()):
        settle = np.ma.masked_invalid(r.settle_time.reshape(shape))
        fail = np.ma.masked_array(r.diverged.reshape(shape).astype(float),
                                  mask=~r.failed.reshape(shape))
        mesh = ax.pcolormesh(eps_values, pitch0_deg, settle, cmap='viridis', vmin=0.0,
                             vmax=duration, shading='nearest')
        ax.pcolormesh(eps_values, pitch0_deg, fail, cmap=fail_cmap, vmin=0.0, vmax=1.0,
                      shading='nearest')
        for sign in (-1.0, 1.0):
            ax.axvline(sign * bound, color='white', ls='--', lw=1.5)
        ax.axvspan(-bound, bound, color='white', alpha=0.12, lw=0)
        if paper_point is not None:
            ax.plot(*paper_point, marker='*', color='white', mec='black', ms=12, ls='')
        ax.set_title(LABELS[name])
        ax.set_xlabel('coupling eps of (2)')
        what = outcome(r)
        ax.text(0.02, 0.02, f'settled {np.mean(what == "settled"):.0%}', color='white',
                transform=ax.transAxes, fontsize=9,
                bbox={'facecolor': 'black', 'alpha': 0.5, 'lw': 0})
    axes[0][0].set_ylabel('initial pitch [deg]')
    fig.colorbar(mesh, ax=axes[0].tolist(), label='settle time [s]', shrink=0.9)
    handles = [Patch(color='#c8c8c8', label=f'not settled in {duration:g} s'),
               Patch(color='#8b1a1a', label='diverged (tipped over)'),
               plt.Line2D([], [], color='white', ls='--', lw=1.5,
                          label=f'bound (64): |eps| <= {bound:.3g}')]
    if paper_point is not None:
        handles.append(plt.Line2D([], [], marker='*', color='white', mec='black', ms=10,
                                  ls='', label="paper's experiment"))
    leg = fig.legend(handles=handles, loc='outside lower center', ncol=len(handles),
                     frameon=False)
    for text in leg.get_texts():
        text.set_color('black')
    for handle in leg.legend_handles:
        if isinstance(handle, plt.Line2D):
            handle.set_color('black')
            handle.set_markerfacecolor('white')
    fig.suptitle(title)
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)


def build_parser():
    """Build the argument parser (its --help documents every flag)."""
    parser = argparse.ArgumentParser(prog='python -m pvtol_sim.analysis',
                                     description='Analyses of the closed loop, run in batch.')
    sub = parser.add_subparsers(dest='command', required=True)
    p = sub.add_parser(
        'robustness', help='settle time / failure over eps x initial pitch',
        description='Map where the controller holds: settle time or failure over the '
                    'coupling eps of (2) and the initial pitch, for the nested saturations '
                    '(65) and an LQR baseline, with the bound (64) drawn on it.')
    p.add_argument('--config', default='paper.yaml',
                   help='ROS 2 params file with the gains (pvtol_controller) and the sim '
                        'settings (pvtol_sim), or a name in config/ (default: paper.yaml)')
    eps_lo, eps_hi, eps_n = MAP_GRID['eps']
    p0_lo, p0_hi, p0_n = MAP_GRID['pitch0_deg']
    p.add_argument('--eps-min', type=float, default=eps_lo,
                   help=f'smallest eps (default {eps_lo:g})')
    p.add_argument('--eps-max', type=float, default=eps_hi,
                   help=f'largest eps (default {eps_hi:g})')
    p.add_argument('--eps-steps', type=int, default=eps_n,
                   help=f'eps grid points (default {eps_n})')
    p.add_argument('--pitch0-min-deg', type=float, default=p0_lo,
                   help=f'smallest initial pitch [deg] (default {p0_lo:g})')
    p.add_argument('--pitch0-max-deg', type=float, default=p0_hi,
                   help=f'largest initial pitch [deg] (default {p0_hi:g})')
    p.add_argument('--pitch0-steps', type=int, default=p0_n,
                   help=f'initial pitch grid points (default {p0_n})')
    p.add_argument('--duration', type=float, default=MAP_GRID['duration'],
                   help=f'simulated seconds per run (default {MAP_GRID["duration"]:g}, the '
                        'paper scenario)')
    p.add_argument('--pitch-limit-deg', type=float, default=None,
                   help='|pitch| beyond which a run counts as diverged (default: the '
                        "controller's max_tilt)")
    p.add_argument('--controllers', default='nested,lqr',
                   help='comma-separated: nested, lqr (default both)')
    p.add_argument('--lqr-q', default=','.join(f'{v:g}' for v in lqr.DEFAULT_Q),
                   help="LQR state weights on (x, x', theta, theta') in paper variables "
                        '(default 1,1,1,1)')
    p.add_argument('--lqr-r', type=float, default=lqr.DEFAULT_R,
                   help='LQR input weight on u2 (default 1)')
    p.add_argument('--method', choices=sorted(batch._KERNELS), default='rotation',
                   help='batch integrator (default rotation; direct: the plain RK4 loop)')
    p.add_argument('--csv', default=os.path.join('out', 'robustness.csv'),
                   help='CSV path (default out/robustness.csv); empty to skip')
    p.add_argument('--png', default=os.path.join('out', 'robustness.png'),
                   help='figure path (default out/robustness.png); empty to skip')
    p.add_argument('--quiet', action='store_true', help='no progress bar')
    return parser


def map_grid():
    """Return the map's default grid: (eps values, initial pitch values [deg], duration [s])."""
    return (_grid(*MAP_GRID['eps'], '--eps-*'), _grid(*MAP_GRID['pitch0_deg'], '--pitch0-*'),
            MAP_GRID['duration'])


def _grid(lo, hi, n, what):
    if n < 1 or not (math.isfinite(lo) and math.isfinite(hi)) or (n > 1 and not hi > lo):
        raise ParamError(f'{what}: need finite min < max and at least 1 step')
    return np.linspace(lo, hi, n) if n > 1 else np.array([lo])


def robustness(args):
    """Run the robustness subcommand; return the exit status."""
    try:
        path = find_config(args.config)
        settings = batch.BatchSettings.from_file(path)
        eps_values = _grid(args.eps_min, args.eps_max, args.eps_steps, '--eps-*')
        pitch0 = _grid(args.pitch0_min_deg, args.pitch0_max_deg, args.pitch0_steps,
                       '--pitch0-*')
        if np.max(np.abs(pitch0)) >= 90.0:
            raise ParamError('--pitch0-*: |initial pitch| must stay below 90 deg')
        if not (math.isfinite(args.duration) and args.duration > 0.0):
            raise ParamError(f'--duration must be positive, got {args.duration!r}')
        controllers = tuple(c.strip() for c in args.controllers.split(',') if c.strip())
        if not controllers or any(c not in CONTROLLERS for c in controllers):
            raise ParamError(f'--controllers: choose from {", ".join(CONTROLLERS)}')
        q = tuple(float(v) for v in args.lqr_q.split(','))
        limit = None if args.pitch_limit_deg is None else math.radians(args.pitch_limit_deg)
        bar = ProgressBar(1.0, quiet=args.quiet)
        results = run_grid(settings, eps_values, pitch0, args.duration, controllers, q,
                           args.lqr_r, limit, args.method, progress=bar.show)
        bar.close()
    except (ParamError, FileNotFoundError, ValueError) as error:
        print(f'error: {error}', file=sys.stderr)
        return 2
    bound = eps_bound(settings.gains)
    paper_p0 = math.degrees(settings.sim['pitch0'])
    for line in summary_lines(results, eps_values, pitch0, bound, paper_p0):
        print(line)
    if args.csv:
        write_csv(args.csv, results)
        print(f'wrote {args.csv}')
    if args.png:
        point = (settings.sim['epsilon'], paper_p0)
        plot(args.png, results, eps_values, pitch0, bound, args.duration,
             f'{path.name}: where the closed loop settles ({args.duration:g} s runs, '
             f'{len(eps_values)} x {len(pitch0)} grid)', point)
        print(f'wrote {args.png}')
    return 0


def main(argv=None):
    """Command line entry point; returns the exit status."""
    args = build_parser().parse_args(argv)
    if args.command == 'robustness':
        return robustness(args)
    return 2


if __name__ == '__main__':
    sys.exit(main())
