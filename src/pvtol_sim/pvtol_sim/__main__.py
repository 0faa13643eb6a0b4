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
Command line of the embedded runner: ``python -m pvtol_sim``.

Runs the closed loop of a params file (default: the paper's experiment), writes the
CSV and the figure, and prints one JSON line with the final state and settling times.
"""

import argparse
import csv
import dataclasses
import json
import math
import os
import sys

from pvtol_control.nodes.configfiles import find_config
from pvtol_control.nodes.paramspec import check_value, ParamError
from pvtol_sim.params import SIM_PARAMS
from pvtol_sim.runner import COLUMNS, Scenario, simulate, summarize


def build_parser():
    """Build the argument parser (also documents every flag in --help)."""
    parser = argparse.ArgumentParser(
        prog='python -m pvtol_sim',
        description="Fly the paper's PVTOL controller against the model in one process "
                    '(no ROS): controller at its rate with zero-order hold, plant by RK4 at '
                    'the physics rate, sensors at their rates.')
    parser.add_argument('--config', default='paper.yaml',
                        help='ROS 2 params file, or a name in config/ (default: paper.yaml, '
                             "the paper's experiment)")
    parser.add_argument('--duration', type=float, default=60.0,
                        help='simulated seconds (default: 60)')
    parser.add_argument('--epsilon', type=float, default=None,
                        help='coupling eps of model (2) (default: from the config)')
    parser.add_argument('--pitch0-deg', type=float, default=None,
                        help='initial pitch in degrees (default: from the config)')
    parser.add_argument('--csv', default=os.path.join('out', 'pvtol.csv'),
                        help='CSV path (default: out/pvtol.csv); empty to skip; a MAVLink '
                        'flight the bridge stopped is written up to where it stopped')
    parser.add_argument('--plot', default=os.path.join('out', 'pvtol.png'),
                        help='figure path (default: out/pvtol.png)')
    parser.add_argument('--no-plot', action='store_true', help='do not draw the figure')
    parser.add_argument('--backend', choices=('embedded', 'mavlink'), default='embedded',
                        help='embedded: the plant in this process (default); mavlink: '
                             'controller -> bridge core -> UDP -> MAVLink vehicle simulator, '
                             'in real time')
    parser.add_argument('--mavlink-url', default=None,
                        help='with --backend mavlink: talk to this external vehicle '
                             '(pymavlink URL) instead of starting the simulator')
    parser.add_argument('--arm', action='store_true',
                        help='with --mavlink-url: arm and enable (otherwise only listen)')
    parser.add_argument('--engage', action='store_true',
                        help='with --mavlink-url: a safety pilot flies: neither arm nor ask '
                             'for a mode; enable once the vehicle is armed, in the air and in '
                             '--flight-mode (STABILIZE unless given); the pilot mode '
                             'switch takes it back')
    parser.add_argument('--mavlink-params', default=None,
                        help='with --backend mavlink: the params file of the bridge (its '
                             'pvtol_bridge section; default: the --config file), e.g. '
                             'mavlink_ardupilot_sitl.yaml')
    parser.add_argument('--flight-mode', choices=('stabilize', 'acro'), default=None,
                        help='with --backend mavlink: ask the autopilot for this mode before '
                             'arming (SITL, a bench; on a vehicle the pilot switch decides); '
                             'with --engage, the mode to wait for')
    parser.add_argument('--from-rest', action='store_true',
                        help='with --backend mavlink: setpoints (and x and z of the csv) '
                             'relative to where the vehicle stood at connect (PX4: its local '
                             'origin is not where it takes off)')
    parser.add_argument('--pose-source', choices=('autopilot', 'tracker'), default=None,
                        help="with --backend mavlink: the bridge's pose_source (default: its "
                             "params file's); tracker: a motion-capture tracker samples the "
                             "vehicle's truth (the simulator's, or SIM_STATE / "
                             'HIL_STATE_QUATERNION on --mavlink-url or --truth-url) and the '
                             'bridge flies on it; the csv then shows that truth')
    parser.add_argument('--tracker-rate', type=float, default=100.0, metavar='HZ',
                        help='with --pose-source tracker: samples per second (default: 100)')
    parser.add_argument('--tracker-latency', type=float, default=0.015, metavar='S',
                        help='with --pose-source tracker: from taken to delivered (default: '
                             '0.015)')
    parser.add_argument('--tracker-noise', type=float, default=0.002, metavar='M',
                        help='with --pose-source tracker: position noise std (default: 0.002)')
    parser.add_argument('--tracker-dropout', nargs=2, type=float, action='append', default=[],
                        metavar=('T', 'S'),
                        help='with --pose-source tracker: the tracker silent for S seconds '
                             'from T (repeatable; S large: for good)')
    parser.add_argument('--watch-after-stop', type=float, default=0.0, metavar='S',
                        help='with --backend mavlink: when the bridge stops driving (its '
                             'failsafe), go on recording for S seconds, then exit 0 with '
                             '"stopped" and "landed" in the JSON (default: 0, exit 2)')
    parser.add_argument('--truth-url', default=None,
                        help="with --pose-source tracker and --mavlink-url: the simulator's "
                             'truth on this second link (PX4 SIH: udpin:127.0.0.1:14540)')
    parser.add_argument('--setpoint', nargs=2, type=float, metavar=('X', 'Z'), default=None,
                        help='hover target [m] (default: setpoint_x, setpoint_z of --config)')
    parser.add_argument('--setpoint-step', nargs=3, type=float, action='append', default=[],
                        metavar=('T', 'X', 'Z'),
                        help='move the setpoint to (X, Z) at T s (repeatable)')
    return parser


def override(scenario, epsilon=None, pitch0_deg=None):
    """Return the scenario with the command line's overrides, validated like parameters."""
    specs = {s.name: s for s in SIM_PARAMS}
    changes = {}
    if epsilon is not None:
        changes['epsilon'] = check_value(specs['epsilon'], float(epsilon))
    if pitch0_deg is not None:
        changes['pitch0'] = check_value(specs['pitch0'], math.radians(pitch0_deg))
    if not changes:
        return scenario
    return dataclasses.replace(scenario, sim=dataclasses.replace(scenario.sim, **changes))


def write_csv(path, rows, columns=COLUMNS):
    """Write the run's columns (header first) to ``path``."""
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, 'w', newline='', encoding='utf-8') as stream:
        writer = csv.writer(stream)
        writer.writerow(columns)
        writer.writerows(zip(*(rows[c] for c in columns)))


def plot(path, rows, setpoint, title):
    """Draw the paper's three views (Figs. 3-5): pitch and u2; x and z; u1."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    t = rows['t']
    fig, axes = plt.subplots(3, 1, figsize=(8, 9), sharex=True)
    ax = axes[0]
    ax.plot(t, [math.degrees(p) for p in rows['pitch']], label='pitch [deg]')
    ax2 = ax.twinx()
    ax2.plot(t, rows['u2'], color='tab:red', label='u2 [rad/s^2]')
    ax.set_ylabel('pitch [deg]')
    ax2.set_ylabel('u2 [rad/s$^2$]', color='tab:red')
    ax.set_title('pitch and pitch control input (Fig. 3)')
    ax.grid(True)
    ax = axes[1]
    ax.plot(t, rows['x'], label='x [m]')
    ax.plot(t, rows['z'], label='z [m]')
    ax.axhline(setpoint[0], color='tab:blue', ls=':', lw=0.8)
    ax.axhline(setpoint[1], color='tab:orange', ls=':', lw=0.8)
    ax.set_ylabel('position [m]')
    ax.set_title('x and z (Fig. 4)')
    ax.legend()
    ax.grid(True)
    ax = axes[2]
    ax.plot(t, rows['u1'])
    ax.set_ylabel('u1 = thrust / weight')
    ax.set_xlabel('t [s]')
    ax.set_title('throttle control input (Fig. 5)')
    ax.grid(True)
    fig.suptitle(title)
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _log(line):
    print(f'[pvtol_sim] {line}', file=sys.stderr, flush=True)


def _progress(t, bridge, now):
    if int(t) % 5 == 0:
        s = bridge.status(now)
        p = bridge.position
        z = -p.down if p else math.nan
        _log(f't {t:5.1f} s  z {z:6.2f} m  {s["state"]}  hover {s["hover_phase"]} '
             f'{s["hover_estimate"]:.4f}')


def main(argv=None):
    """Entry point; returns the exit status."""
    args = build_parser().parse_args(argv)
    report = {}
    try:
        if not (math.isfinite(args.duration) and args.duration > 0.0):
            raise ParamError(f'--duration must be positive, got {args.duration!r}')
        path = find_config(args.config)
        scenario = override(Scenario.from_file(path), args.epsilon, args.pitch0_deg)
        if args.setpoint is not None:
            if not all(math.isfinite(v) for v in args.setpoint):
                raise ParamError(f'--setpoint must be finite, got {args.setpoint}')
            scenario = dataclasses.replace(scenario, setpoint=tuple(args.setpoint))
        steps = [tuple(s) for s in args.setpoint_step]
        if not all(math.isfinite(v) for s in steps for v in s):
            raise ParamError('--setpoint-step values must be finite')
        columns = COLUMNS
        if args.backend == 'mavlink':
            from pvtol_sim.figures import flight_figures
            from pvtol_sim.mavlink_runner import MAVLINK_COLUMNS, run_from_args
            bridge_path = find_config(args.mavlink_params) if args.mavlink_params else None
            if args.engage and (not args.mavlink_url or args.arm):
                raise ParamError('--engage needs --mavlink-url and no --arm: the pilot arms')
            tracker = None
            if args.pose_source == 'tracker':
                tracker = {'rate_hz': args.tracker_rate, 'latency': args.tracker_latency,
                           'noise': args.tracker_noise,
                           'dropouts': [tuple(d) for d in args.tracker_dropout]}
            elif args.truth_url or args.tracker_dropout:
                raise ParamError('--truth-url and --tracker-dropout need --pose-source tracker')
            report = {}
            rows = run_from_args(scenario, args.duration, path, args.mavlink_url, args.arm,
                                 bridge_path, steps, progress=_progress,
                                 flight_mode=args.flight_mode, log=_log, engage=args.engage,
                                 from_rest=args.from_rest, pose_source=args.pose_source,
                                 tracker=tracker, truth_url=args.truth_url,
                                 watch=args.watch_after_stop, report=report)
            columns = MAVLINK_COLUMNS
        elif (steps or args.mavlink_params or args.flight_mode or args.engage or args.from_rest
              or args.pose_source or args.truth_url or args.tracker_dropout):
            raise ParamError('--setpoint-step, --mavlink-params, --flight-mode, --engage, '
                             '--from-rest, --pose-source, --truth-url and --tracker-dropout '
                             'need --backend mavlink')
        else:
            rows = simulate(scenario, args.duration)
    except (ParamError, FileNotFoundError) as error:
        print(f'error: {error}', file=sys.stderr)
        flown = getattr(error, 'rows', None)
        if flown and args.csv:
            from pvtol_sim.mavlink_runner import MAVLINK_COLUMNS
            write_csv(args.csv, flown, MAVLINK_COLUMNS)
            print(f'the flight until then: {args.csv}', file=sys.stderr)
        return 2
    if args.csv:
        write_csv(args.csv, rows, columns)
    if not args.no_plot and args.plot:
        title = (f'{path.name}: eps = {scenario.sim.epsilon:g}, '
                 f'pitch0 = {math.degrees(scenario.sim.pitch0):.1f} deg')
        if args.mavlink_url:
            title = f'{path.name} through the bridge on {args.mavlink_url}'
        plot(args.plot, rows, scenario.setpoint, title)
    summary = summarize(rows, scenario.setpoint)
    if args.backend == 'mavlink':
        summary['flight'] = flight_figures(rows, scenario.setpoint, steps)
        summary.update(report)
    print(json.dumps(summary))
    return 0


if __name__ == '__main__':
    sys.exit(main())
