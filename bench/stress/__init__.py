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
``make stress``: hostile input and faults, measured (no ROS), then one JSON line.

Fuzzing (at least 10^5 hostile inputs per target, seeded, time an argument):

- ``supervisor``: the controller's ``ControllerSupervisor`` (on_pose, on_imu, tick,
  set_setpoint, propose) with NaN, +-inf, huge, subnormal and numeric values of other
  types, stale / equal / backwards / far-future stamps and floods;
- ``bridge``: the bridge core (``pvtol_bridge.core.Bridge``) over a recording link:
  set_command (numpy scalars among the values), handle() of real (packed and parsed)
  MAVLink messages with hostile fields from the vehicle's system id, from a new address
  and from foreign ids, tick, the requests; two profiles (ArduPilot with ``land``, PX4
  with ``release``) and one that reads the autopilot's parameters;
- ``stepper``: the sim's ``SimStepper`` (command, tick, reconfigure);
- ``params``: ``validate`` of the three parameter tables, ``load_params_file`` on
  hostile YAML files, and the run-time paths (``ControllerSupervisor.propose``,
  ``SimStepper.reconfigure``, ``Bridge.reconfigure``) with values of every type;
- ``link``: random, truncated, bit-flipped and glued datagrams through
  ``pvtol_bridge.link.MavlinkLink`` over UDP, each followed by a valid probe datagram
  (a datagram is self-contained: garbage must never cost the next one).

Counted per target: commands out, non-finite commands out, commands outside the
configured limits (PWM outside the RC min/max, u1 outside [u1_min, u1_max], |u2| > a,
MANUAL_CONTROL out of range, sim samples stamped out of order), safety violations
(a driving frame without a fresh command, telemetry and link; ARM sent with the throttle
up), exceptions escaping (each a bug) and refusals by reason.

Trials over real UDP on loopback (``MavlinkLink`` on 127.0.0.1, the bridge core and a
thin fake vehicle built from pymavlink; several pairs at once, each running its trials
in turn), with latency p50 / p99 / max:

- command loss -> LAND asked or channels released, at the vehicle end, from the last
  command (bound 250 ms);
- vehicle heartbeat loss -> failsafe, at the vehicle end, from the last heartbeat it
  sent (bound link_timeout + 0.1 s), then link back -> no silent resume (nothing
  drives until ``request_enable``);
- arming refused with the throttle up (the bridge refuses while it drives; the arm it
  does send comes with the throttle at minimum);
- spoofing: a frame with the vehicle's system id from a new address must not re-pin the
  bridge's stream while the known address is alive;
- signing: with a key on both ends, wrong-key, unsigned and replayed frames change
  nothing, and a wrong-key frame with a far-future timestamp does not lock the
  vehicle's genuine frames out.

Exit status 1 when a bound is broken (each is printed).

One module per part, beside this one: ``supervisor``, ``bridge``, ``stepper``,
``params`` and ``link`` (the fuzz targets), ``udp`` (the trials) and ``signing`` on the
harness in ``loopback``; ``common`` holds the counting and the hostile values, ``report``
the table of the trials and the bounds.  Run it as ``make stress`` or
``python bench/stress_run.py [--quick] [--seed N]``.
"""

import argparse
import json
import os
import time
import warnings

os.environ.setdefault('MAVLINK20', '1')     # before pymavlink, in any module of the package

from pvtol_control.nodes.supervisor import ControllerSupervisor  # noqa: E402, I100
from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402

from .bridge import BridgeUnderTest, check_sent, fuzz_bridge  # noqa: E402
from .common import LINK_TIMEOUT, short, Tally  # noqa: E402
from .link import fuzz_link  # noqa: E402
from .params import fuzz_params  # noqa: E402
from .report import check_bounds, print_trials  # noqa: E402
from .signing import signing_checks  # noqa: E402
from .stepper import fuzz_stepper  # noqa: E402
from .supervisor import fuzz_supervisor  # noqa: E402
from .udp import udp_trials  # noqa: E402

#: What this package offers its callers (``main`` and ``run``) and test/test_stress.py.
__all__ = ['BridgeUnderTest', 'check_bounds', 'check_sent', 'ControllerSupervisor',
           'FULL_INPUTS', 'FULL_TRIALS', 'fuzz_bridge', 'fuzz_link', 'fuzz_params',
           'fuzz_stepper', 'fuzz_supervisor', 'LINK_TIMEOUT', 'main', 'mavlink',
           'QUICK_INPUTS', 'QUICK_TRIALS', 'run', 'short', 'signing_checks', 'Tally',
           'udp_trials']

FULL_INPUTS = 100_000
QUICK_INPUTS = 2_000
FULL_TRIALS = 100
QUICK_TRIALS = 4


def run(quick=False, seed=0, out=print):
    """Run every part; return the figures (a dict of plain numbers and dicts)."""
    # numpy scalars among the hostile values overflow on the way (they are counted by
    # what comes out, not by numpy's warnings)
    warnings.simplefilter('ignore', RuntimeWarning)
    n = QUICK_INPUTS if quick else FULL_INPUTS
    trials = QUICK_TRIALS if quick else FULL_TRIALS
    concurrency = 2 if quick else 10
    figures = {'mode': 'quick' if quick else 'full', 'seed': seed, 'required_inputs': n,
               'required_trials': trials}
    t0 = time.monotonic()
    out(f'== fuzzing: {n} hostile inputs per target (seed {seed})')
    out(f'{"target":<10} {"inputs":>8} {"cmds out":>9} {"nonfinite":>9} {"off-limit":>9} '
        f'{"violation":>9} {"escapes":>8} {"refusals":>9}')
    tallies = [fuzz_supervisor(n, seed), fuzz_bridge(n, seed + 1), fuzz_stepper(n, seed + 2),
               fuzz_params(n, seed + 3), fuzz_link(n, seed + 4)]
    for tally in tallies:
        tally.report(out)
        figures[tally.name] = tally.figures()
        figures[tally.name].update(getattr(tally, 'extra', {}))
    out(f'   ({time.monotonic() - t0:.1f} s)')
    out(f'== UDP trials on loopback: {trials} each, link_timeout {LINK_TIMEOUT:g} s')
    figures.update(udp_trials(trials, concurrency, out))
    figures['signing'] = signing_checks(40 if quick else 1000, out)
    figures['wall_s'] = time.monotonic() - t0
    print_trials(figures, out)
    return figures


def main(argv=None, runner=run):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--quick', action='store_true',
                        help=f'{QUICK_INPUTS} inputs per target and {QUICK_TRIALS} trials '
                        f'(the test), instead of {FULL_INPUTS} and {FULL_TRIALS}')
    parser.add_argument('--seed', type=int, default=0, help='seed of the hostile inputs')
    args = parser.parse_args(argv)
    figures = runner(quick=args.quick, seed=args.seed)
    broken = check_bounds(figures)
    for sentence in broken:
        print(f'BOUND BROKEN: {sentence}')
    figures['broken'] = broken
    print(json.dumps(figures, sort_keys=True, default=str))
    return 1 if broken else 0
