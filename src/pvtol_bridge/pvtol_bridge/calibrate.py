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
``python -m pvtol_bridge.calibrate``: fly short, bounded step tests; write a bridge file.

The vehicle adapter's models are calibrated on the vehicle, not assumed: this command
connects through the bridge core, takes off with the bridge's take-off search and the
paper's controller holding a hover at ``--height``, then flies, one after the other,

1. a hover: the attitude the autopilot reports while its thrust points straight up
   (``hover_pitch``, ``hover_roll``: fitted to the horizontal accelerations and drag
   of the settle and the hover, before any test), and the throttle that holds it;
2. a thrust doublet (6 % up, 6 % down): the vertical dynamics, hover throttle, the
   rotors' drag on the climb (``vertical_drag``) and the thrust delay;
3. pitch doublets in the autopilot's mode: STABILIZE lean-angle steps (``--step-deg``)
   give the attitude loop's lead (``angle_lead1``, ``angle_lead2``); ACRO rate pulses
   (``--rate-dps``) give ``rate_lead`` and check the trainer's levelling; the motion
   they cause gives the drag along the plane (``horizontal_drag``);

fits the models (``pvtol_bridge.fit``), lands (LAND) and writes a bridge parameter
file: the autopilot's own parameters as read, plus the calibrated ones, with the fit
figures in its header.  Run it once per mode (``--mode stabilize``, ``--mode acro``)
with the same ``--out``: a second run keeps what the first wrote.

Safety: every watchdog and failsafe of the bridge stays in force; the command aborts
(LAND, nothing written) when the vehicle climbs above ``--max-height``, tilts beyond
``--max-tilt``, drifts beyond ``--max-drift`` from where it took off, when the bridge
fails safe, or on Ctrl-C.  Fly it where a 3 m box is free, with a safety pilot.
"""

import argparse
import datetime
import math
import os
import sys

from pvtol_bridge import fit
from pvtol_bridge.attitude import ANGLE, probe_stick, RATE
from pvtol_bridge.core import Bridge, configs_from_params, ProbeInput
from pvtol_bridge.flight import Clock, Flight, HandshakeError
from pvtol_bridge.link import LinkError, load_signing_key, MavlinkLink
from pvtol_bridge.modes import mode_name, stick_meaning
from pvtol_bridge.params import BRIDGE_PARAMS, NODE_NAME
from pvtol_control.core.controller import Controller, ControllerConfig
from pvtol_control.nodes.paramspec import load_params_file, ParamError, validate
import yaml

POLL_HZ = 100.0
#: Bridge parameters the calibration writes (with the autopilot's own, as read).
CALIBRATED = ('hover_seed', 'hover_pitch', 'hover_roll', 'vertical_drag', 'horizontal_drag',
              'thrust_delay',
              'angle_lead1', 'angle_lead2', 'rate_lead')
#: The autopilot's parameters, as the bridge read them, that the file records.
FROM_AUTOPILOT = ('throttle_min', 'throttle_max', 'throttle_dead_zone', 'throttle_reversed',
                  'pitch_min', 'pitch_trim', 'pitch_max', 'pitch_dead_zone', 'pitch_reversed',
                  'roll_min', 'roll_trim', 'roll_max', 'roll_dead_zone', 'roll_reversed',
                  'hover_throttle', 'angle_max', 'angle_boost', 'rate_max', 'rate_expo',
                  'level_gain')


class Abort(RuntimeError):
    """A limit was reached or the bridge failed safe: land, write nothing; says why."""


def build_parser():
    """Build the command line parser (every flag documented in --help)."""
    parser = argparse.ArgumentParser(
        prog='python -m pvtol_bridge.calibrate',
        description='Calibrate the bridge on a vehicle: take off, hover, fly short bounded '
                    'step tests (thrust, pitch), fit the models, land, and write a bridge '
                    'parameter file.  Every bridge failsafe stays in force; any limit '
                    'aborts with LAND and writes nothing.')
    parser.add_argument('--url', required=True,
                        help='pymavlink URL of the vehicle (tcp:127.0.0.1:5760 for SITL, '
                             'udpin:0.0.0.0:14550, /dev/ttyUSB0)')
    parser.add_argument('--params-file', default=None,
                        help='bridge params file to start from (its pvtol_bridge section); '
                             'default: the bridge defaults')
    parser.add_argument('--out', required=True,
                        help='params file to write; if it exists its pvtol_bridge section '
                             'is kept and updated (so a second run adds the other mode)')
    parser.add_argument('--mode', choices=('stabilize', 'acro'), default=None,
                        help='ask the autopilot for this mode before arming (default: test '
                             'the mode it is in)')
    parser.add_argument('--arm', action='store_true',
                        help='arm the vehicle (throttle held at minimum); without it the '
                             'command waits for the operator to arm')
    parser.add_argument('--height', type=float, default=1.5,
                        help='hover height above the take-off point [m] (default 1.5)')
    parser.add_argument('--max-height', type=float, default=3.0,
                        help='abort above this height [m] (default 3)')
    parser.add_argument('--max-tilt', type=float, default=12.0,
                        help='abort beyond this pitch or roll [deg] (default 12)')
    parser.add_argument('--max-drift', type=float, default=3.0,
                        help='abort beyond this horizontal distance from the take-off point '
                             '[m] (default 3)')
    parser.add_argument('--step-deg', type=float, default=3.0,
                        help='STABILIZE: lean-angle step of the pitch doublets [deg] '
                             '(default 3)')
    parser.add_argument('--rate-dps', type=float, default=20.0,
                        help='ACRO: rate of the pitch pulses [deg/s] (default 20)')
    parser.add_argument('--settle', type=float, default=12.0,
                        help='hover this long before the tests [s] (default 12)')
    parser.add_argument('--timeout', type=float, default=120.0,
                        help='give up waiting for heartbeat, telemetry, parameters or arming '
                             'after this long [s] (default 120; SITL streams its position '
                             'about 40 s after boot)')
    return parser


def _check_args(args):
    for name in ('height', 'max_height', 'max_tilt', 'max_drift', 'step_deg', 'rate_dps',
                 'settle', 'timeout'):
        value = getattr(args, name)
        if not (math.isfinite(value) and value > 0.0):
            raise ParamError(f'--{name.replace("_", "-")} must be positive, got {value!r}')
    if args.height + 0.5 > args.max_height:
        raise ParamError(f'--height {args.height} leaves less than 0.5 m below --max-height '
                         f'{args.max_height}')
    if args.step_deg > 0.5 * args.max_tilt:
        raise ParamError(f'--step-deg {args.step_deg} must be at most half of --max-tilt')


class Calibration:
    """One calibration flight: the Flight, the limits and what was recorded."""

    def __init__(self, args, bridge, out=print, clock=None, exchange=None):
        self.args = args
        self.bridge = bridge
        self.clock = clock or Clock(True)
        config = ControllerConfig()
        self.flight = Flight(bridge, Controller(config, (0.0, args.height)), self.clock,
                             exchange)
        self.n_ctrl = int(round(POLL_HZ / config.rate_hz))
        self.i = 0
        self.t0 = None
        self.origin = None           #: (north, east, up) at take-off
        self.out = out
        self.vertical = []           #: (t, k, vz) in the air after the arrest
        self.attitude = []           #: (t, pitch, roll, v forward, v right) before the tests
        self.motion = []             #: the same during the tests
        self.testing = False
        self.steps = []              #: (t, test value, measured pitch) of the pitch tests
        self._last_k = None

    # ------------------------------------------------------------ the loop

    def say(self, text):
        """Print one progress line, with the flight time."""
        t = self.clock.now() - self.t0 if self.t0 is not None else 0.0
        self.out(f'[calibrate {t:6.1f} s] {text}')

    def run_for(self, duration, done=None, record=None):
        """Fly for ``duration`` s (or until ``done()``), checking the limits each tick."""
        clock, flight, bridge = self.clock, self.flight, self.bridge
        end = clock.now() + duration
        while clock.now() < end:
            self.i += 1
            clock.wait_until(self.t0 + self.i / POLL_HZ)
            now = clock.now()
            flight.exchange(now)
            if self.i % self.n_ctrl:
                continue
            flight.control(now, now - self.t0)
            bridge.tick(now)
            self._check(now)
            self._record(now, record)
            if done is not None and done(now):
                return True
        return False

    def _check(self, now):
        bridge, args = self.bridge, self.args
        if not bridge.enabled:
            raise Abort(f'the bridge stopped driving: {bridge.failsafe}')
        att, pos = bridge.attitude, bridge.position
        height = -pos.down - self.origin[2]
        if height > args.max_height:
            raise Abort(f'height {height:.2f} m above --max-height {args.max_height:g} m')
        tilt = math.degrees(max(abs(att.pitch), abs(att.roll)))
        if tilt > args.max_tilt:
            raise Abort(f'tilt {tilt:.1f} deg beyond --max-tilt {args.max_tilt:g} deg')
        drift = math.hypot(pos.north - self.origin[0], pos.east - self.origin[1])
        if drift > args.max_drift:
            raise Abort(f'drift {drift:.2f} m beyond --max-drift {args.max_drift:g} m')

    def _record(self, now, record):
        bridge = self.bridge
        hover = bridge.hover
        k = hover.last_command
        if hover.phase == 'air' and not hover.arresting and k is not None:
            p, a = bridge.position, bridge.attitude
            self.vertical.append((now, k, -p.v_down))
            c, s = math.cos(bridge.plane_heading), math.sin(bridge.plane_heading)
            sample = (now, a.pitch, a.roll, p.v_north * c + p.v_east * s,
                      -p.v_north * s + p.v_east * c)
            (self.motion if self.testing else self.attitude).append(sample)
        if record is not None:
            record(now)

    # ------------------------------------------------------------ the flight

    def take_off(self):
        """Enable, take off with the bridge's search, settle in the hover."""
        bridge, flight = self.bridge, self.flight
        pose, pos = flight.pose, bridge.position
        self.origin = (pos.north, pos.east, -pos.down)
        flight.controller.set_setpoint(pose.x, pose.z + self.args.height)
        self.t0 = self.clock.now()
        flight.control(self.t0, 0.0)
        flight.enable(self.t0)
        self.say(f'enabled: {bridge.mapping_in_force} mapping in '
                 f'{mode_name(bridge.config.profile, bridge.custom_mode)}; taking off')
        target = pose.z + self.args.height

        def hovering(now):
            h = bridge.hover
            return (h.phase == 'air' and not h.arresting
                    and abs(flight.pose.z - target) < 0.15 and abs(flight.pose.vz) < 0.1)
        if not self.run_for(90.0, hovering):
            raise Abort('did not reach the hover within 90 s')
        self.say(f'hovering at {flight.pose.z - self.origin[2]:.2f} m; hover estimate '
                 f'{bridge.hover.hover(self.clock.now()):.4f}; settling {self.args.settle:g} s')
        self.run_for(self.args.settle)

    def still_hover(self, duration=8.0):
        """
        Hover, recording attitude and velocity; then fly with the trims they show.

        An uncalibrated trim of half a degree holds the paper's controller half a metre
        off and lets the step tests drift; so the hover attitude found here is put in
        force before them (the final fit redoes it with the drag the tests show).
        """
        bridge = self.bridge
        self.run_for(duration)
        t, pitch, roll, v_fwd, v_right = (list(c) for c in zip(*self.attitude))
        drag = bridge.values_in_force['horizontal_drag']
        trims = {'hover_pitch': fit.fit_tilt(t, pitch, v_fwd, sign=-1.0, drag=drag).trim,
                 'hover_roll': fit.fit_tilt(t, roll, v_right, sign=1.0, drag=drag).trim}
        bridge.reconfigure(dict(bridge.values, **trims))
        self.say(f'hover recorded ({len(self.attitude)} samples); flying with hover attitude '
                 f'{math.degrees(trims["hover_pitch"]):+.3f} deg pitch, '
                 f'{math.degrees(trims["hover_roll"]):+.3f} deg roll')

    def thrust_doublet(self, scale=0.06, hold=1.5):
        """Thrust 1 + scale, then 1 - scale, then the controller again."""
        bridge = self.bridge
        self.testing = True
        for factor in (1.0 + scale, 1.0 - scale):
            bridge.set_probe_input(ProbeInput(thrust_scale=factor))
            self.run_for(hold)
        bridge.set_probe_input(None)
        self.say('thrust doublet flown; recovering')
        self.run_for(8.0)

    def pitch_tests(self, meaning):
        """Pitch doublets (STABILIZE) or pulses (ACRO), each followed by a recovery."""
        bridge, args = self.bridge, self.args
        model = bridge.adapter.config.model(meaning)
        trim = bridge.attitude.pitch
        value = {'now': 0.0}

        def record(now):
            self.steps.append((now, value['now'], bridge.attitude.pitch - trim))
        self.run_for(1.0, record=record)
        if meaning == ANGLE:
            step = math.radians(args.step_deg)
            plan = ((step, 1.2), (-step, 1.2), (0.0, 1.5), (-step, 1.2), (step, 1.2), (0.0, 1.5))
        else:
            rate = math.radians(args.rate_dps)
            plan = ((rate, 0.25), (0.0, 1.5), (-rate, 0.25), (0.0, 1.5), (-rate, 0.25),
                    (0.0, 1.5), (rate, 0.25), (0.0, 1.5))
        for test_value, hold in plan:
            value['now'] = test_value
            offset = trim if meaning == ANGLE else 0.0
            bridge.set_probe_input(ProbeInput(pitch_stick=probe_stick(model, offset + test_value)))
            self.run_for(hold, record=record)
        value['now'] = 0.0
        bridge.set_probe_input(None)
        self.run_for(0.5, record=record)
        self.say(f'pitch {"steps" if meaning == ANGLE else "pulses"} flown; recovering')
        self.run_for(6.0)

    def land(self):
        """Disable (LAND) and follow the descent until disarmed or 40 s."""
        bridge, clock = self.bridge, self.clock
        bridge.set_probe_input(None)
        self.flight.land()
        end = clock.now() + 40.0
        while clock.now() < end and bridge.armed:
            t = clock.now() + 1.0 / bridge.config.rate_hz
            clock.wait_until(t)
            self.flight.exchange(clock.now())
            bridge.tick(clock.now())
        self.say('landed and disarmed' if not bridge.armed else
                 'still armed after 40 s of LAND: take over')


def fit_results(calibration, meaning):
    """Return ({bridge parameter: value}, [header lines]) fitted from the flight."""
    values, notes = {}, []
    t, pitch, _, v_fwd, _ = (list(c) for c in zip(*calibration.motion))
    moving = fit.fit_tilt(t, pitch, v_fwd, sign=-1.0)         # the tests move it: drag
    drag = max(0.0, moving.drag)
    values['horizontal_drag'] = drag
    t, pitch, roll, v_fwd, v_right = (list(c) for c in zip(*calibration.attitude))
    forward = fit.fit_tilt(t, pitch, v_fwd, sign=-1.0, drag=drag)
    right = fit.fit_tilt(t, roll, v_right, sign=1.0, drag=drag)
    values['hover_pitch'], values['hover_roll'] = forward.trim, right.trim
    notes.append(f'horizontal: drag {drag:.3f} /s (residual {moving.rms:.3f} m/s^2 over '
                 f'the tests); hover attitude pitch {math.degrees(forward.trim):+.3f} deg, '
                 f'roll {math.degrees(right.trim):+.3f} deg (residual {forward.rms:.3f} and '
                 f'{right.rms:.3f} m/s^2, {forward.samples} samples before the tests)')
    t, k, vz = zip(*calibration.vertical)
    vertical = fit.fit_vertical(list(t), list(k), list(vz))
    values['hover_seed'] = vertical.hover
    values['vertical_drag'] = max(0.0, vertical.drag)
    values['thrust_delay'] = vertical.delay
    notes.append(f'vertical: hover throttle output {vertical.hover:.4f}, drag '
                 f'{vertical.drag:.3f} /s, thrust delay {vertical.delay:.2f} s, residual '
                 f'{vertical.rms:.3f} m/s^2 ({vertical.samples} samples)')
    t, u, y = zip(*calibration.steps)
    if meaning == ANGLE:
        loop = fit.fit_angle_loop(list(t), list(u), list(y))
        values['angle_lead1'], values['angle_lead2'] = loop.leads
        notes.append(f'STABILIZE: gain {loop.gain:.3f} (1: ANGLE_MAX right), tau '
                     f'{loop.tau1:.3f} s and {loop.tau2:.3f} s, delay {loop.delay:.3f} s, '
                     f'residual {math.degrees(loop.rms):.3f} deg -> lead1 '
                     f'{loop.leads[0]:.3f} s, lead2 {loop.leads[1]:.4f} s^2')
    else:
        loop = fit.fit_rate_loop(list(t), list(u), list(y))
        values['rate_lead'] = loop.lead
        notes.append(f'ACRO: gain {loop.gain:.3f} (1: ACRO_RP_RATE and expo right), '
                     f'levelling {loop.k_level:.3f} /s (level_gain '
                     f'{calibration.bridge.values_in_force["level_gain"]:g} in force), lag '
                     f'{loop.tau:.3f} s, delay {loop.delay:.3f} s, residual '
                     f'{math.degrees(loop.rms):.3f} deg -> rate_lead {loop.lead:.3f} s')
    return values, notes


def write_file(path, section, notes):
    """Write a ROS 2 params file with one pvtol_bridge section and a header."""
    header = ['# The bridge calibrated by python -m pvtol_bridge.calibrate on '
              f'{datetime.date.today().isoformat()}.',
              '# Floats keep their decimal point (rclpy refuses 1 for a float parameter).']
    header += [f'# {line}' for line in notes]
    body = yaml.safe_dump({f'/**/{NODE_NAME}': {'ros__parameters': section}},
                          sort_keys=False, default_flow_style=False)
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write('\n'.join(header) + '\n' + body)


def _previous_notes(path):
    try:
        with open(path, encoding='utf-8') as stream:
            return [line[2:].rstrip('\n') for line in stream
                    if line.startswith('# ') and ('STABILIZE:' in line or 'ACRO:' in line)]
    except OSError:
        return []


def run(args, bridge, start, previous, out=print, clock=None, exchange=None):
    """
    Fly the calibration with ``bridge``; return (status, section written or None, notes).

    ``start``: the bridge parameters given (the params file's, and the URL);
    ``previous``: the section of an existing ``--out`` file, kept and updated.
    ``clock``/``exchange`` let a test fly it against the vehicle simulator in virtual
    time.  Status: 0 calibrated, 3 aborted (landed, nothing to write), 130 Ctrl-C.
    """
    config = bridge.config
    cal = Calibration(args, bridge, out, clock, exchange)
    flight = cal.flight
    try:
        cal.say(f'connecting to {args.url}')
        flight.connect(args.timeout, args.mode)
        changes = ', '.join(f'{n} {a!r}->{b!r}' for n, a, b in bridge.param_changes)
        cal.say(f'autopilot parameters in force ({changes or "as configured"})')
        meaning = stick_meaning(config.profile, bridge.custom_mode)
        if meaning not in (ANGLE, RATE):
            raise Abort(f'flight mode {mode_name(config.profile, bridge.custom_mode)}: '
                        'calibrate in STABILIZE or ACRO (--mode)')
        if args.arm:
            cal.say('arming (throttle at minimum)')
            flight.arm(args.timeout)
        else:
            cal.say('waiting for the operator to arm (throttle at minimum)')
            flight.handshake('armed by the operator', lambda t: bridge.armed, args.timeout)
        cal.take_off()
        cal.still_hover()
        cal.thrust_doublet()
        cal.pitch_tests(meaning)
        values, notes = fit_results(cal, meaning)
        cal.land()
        section = dict(previous) if previous else dict(start)
        in_force = bridge.values_in_force
        for name in FROM_AUTOPILOT + ('profile',):
            section[name] = in_force[name]
        section.update({k: float(f'{v:.5g}') for k, v in values.items()})
        validate(BRIDGE_PARAMS, section)
        for line in notes:
            cal.say(line)
        return 0, section, notes
    except KeyboardInterrupt:
        cal.say('interrupted: landing')
        _safe_land(cal)
        return 130, None, []
    except (Abort, HandshakeError, ValueError) as error:
        cal.say(f'aborted: {error}; landing, nothing written')
        _safe_land(cal)
        return 3, None, []
    finally:
        bridge.shutdown(cal.clock.now())


def main(argv=None, out=print):
    """Run the calibration; return the exit status (0 written, 2 bad input, 3 aborted)."""
    args = build_parser().parse_args(argv)
    try:
        _check_args(args)
        start = load_params_file(args.params_file, NODE_NAME) if args.params_file else {}
        start['url'] = args.url
        config, adapter, merged = configs_from_params(start)
        previous = {}
        if os.path.exists(args.out):
            previous = load_params_file(args.out, NODE_NAME)
            validate(BRIDGE_PARAMS, previous)
        key = load_signing_key(merged['signing_key_file'], merged['signing_key_env'])
        link = MavlinkLink(args.url, config.source_system, config.source_component,
                           merged['baud'], signing_key=key)
    except (ParamError, LinkError, OSError) as error:
        out(f'error: {error}')
        return 2
    try:
        status, section, notes = run(args, Bridge(config, adapter, link, merged), start,
                                     previous, out)
    finally:
        link.close()
    if status == 0:
        angle = any(n.startswith('STABILIZE:') for n in notes)
        keep = [n for n in _previous_notes(args.out) if n.startswith('STABILIZE:') != angle]
        write_file(args.out, section, keep + notes)
        out(f'[calibrate] wrote {args.out}')
    return status


def _safe_land(cal):
    """Land if the bridge is still driving (an abort); the failsafe has run otherwise."""
    try:
        if cal.bridge.enabled:
            cal.land()
    except (OSError, RuntimeError):
        pass


__all__ = ['main', 'run', 'build_parser', 'fit_results', 'Calibration', 'Abort']


if __name__ == '__main__':
    sys.exit(main())
