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
The controller node's behaviour without ROS: inputs, staleness, gains, diagnostics.

``ControllerSupervisor`` owns a ``Controller`` and decides, on each tick, whether a
command may be sent: only from fresh, finite pose and imu samples.  Samples carry the
time they were taken (the header stamp: the sim's sample time, the bridge's mapping of
the autopilot's clock); the observer (66) is stepped at those times and staleness is
their age, so a sample that waited in a queue is seen as old as it is.  A stamp in the
future (beyond ``stamp_tolerance``) or already older than ``input_timeout`` when it
arrives is refused with the reason, never trusted silently.  Between two ticks without
a new pose the command is held (zero-order hold), as a ROS graph holds it anyway.  It validates
parameter changes (range, consistency and, with ``strict_gains``, the paper's
constraints) and keeps the numbers /diagnostics reports.  Time is always an argument
(the node passes its clock, which follows sim time).
"""

import math
import numbers

from pvtol_control.core.controller import Controller, ControllerConfig
from pvtol_control.core.gains import check_gains
from pvtol_control.nodes.params import CONTROLLER_PARAMS
from pvtol_control.nodes.paramspec import check_value, ParamError, validate
from pvtol_control.nodes.tickinputs import in_stamp_order, POSE

SATURATION_NAMES = ('sigma_a', 'sigma_b', 'sigma_c', 'sigma_d')
_SETPOINT_SPECS = {s.name: s for s in CONTROLLER_PARAMS if s.name.startswith('setpoint_')}


def gain_verdict(values):
    """Return (ok, text) of the gain checker for a full parameter dict."""
    report = check_gains(values, values['gain_check_delta'], values['gain_check_epsilon'])
    if report.ok:
        return True, "the paper's constraints hold"
    return False, 'breaks ' + '; '.join(f'{c.name} {c.equation} (margin {c.margin:.3g})'
                                        for c in report.failed)


class ControllerSupervisor:
    """Gatekeeper around the controller: no command from stale or non-finite inputs."""

    def __init__(self, values=None):
        self.values = validate(CONTROLLER_PARAMS, values or {})
        self.config = ControllerConfig.from_params(self.values)
        self.gains_ok, self.gains_text = gain_verdict(self.values)
        if self.values['strict_gains'] and not self.gains_ok:
            raise ParamError(f'strict_gains: the gain set {self.gains_text}')
        self.controller = Controller(self.config, (self.values['setpoint_x'],
                                                   self.values['setpoint_z']))
        self.pose = None            # (t_sampled, x, z, pitch)
        self.imu = None             # (t_sampled, pitch_rate)
        self._stepped = None        # the pose time the observer was last stepped at
        self._held = []             # samples stamped after the tick, for a later one
        self._last_take = None      # when take() last ran: queued samples came after
        self.state = 'waiting'      # waiting | active | stale | refused
        self.reason = 'no pose and imu yet'
        self.last_output = None
        self.ticks = 0
        self.commands = 0
        self.saturation_counts = [0, 0, 0, 0]
        self.guard_count = 0

    # -- parameters ---------------------------------------------------------------
    def propose(self, changes):
        """Check a set of parameter changes; return (ok, reason). Applies them if ok."""
        try:
            by_name = {s.name: s for s in CONTROLLER_PARAMS}
            for name in changes:
                if name in by_name and by_name[name].read_only:
                    raise ParamError(f'{name} is read-only (set it at start-up)')
            merged = validate(CONTROLLER_PARAMS, {**self.values, **changes})
            config = ControllerConfig.from_params(merged)
        except ParamError as error:
            return False, str(error)
        ok, text = gain_verdict(merged)
        if merged['strict_gains'] and not ok:
            return False, f'strict_gains is on and the new gain set {text}'
        setpoint = (merged['setpoint_x'], merged['setpoint_z'])
        if config != self.config:
            state = self.controller.observer.state
            self.controller = Controller(config, setpoint)
            self.controller.observer.state = state
            self.last_output = None    # no held command from the old limits: recompute
        else:
            self.controller.set_setpoint(*setpoint)
        self.values, self.config = merged, config
        self.gains_ok, self.gains_text = ok, text
        return True, '' if ok else f'accepted, but the gain set {text}'

    def set_setpoint(self, x, z):
        """
        Take a new hover target; returns (ok, reason).

        Refused, with the reason: non-numbers, non-finite values and values outside the
        range of ``setpoint_x`` / ``setpoint_z``, which would otherwise sit in the
        parameter values and make every later ``propose`` fail their validation.
        """
        if not all(isinstance(v, numbers.Real) and not isinstance(v, bool) for v in (x, z)):
            return False, f'setpoint ({x!r}, {z!r}) is not a pair of numbers: ignored'
        if not (math.isfinite(x) and math.isfinite(z)):
            return False, f'setpoint ({x!r}, {z!r}) is not finite: ignored'
        x, z = float(x), float(z)
        try:
            for name, value in (('setpoint_x', x), ('setpoint_z', z)):
                check_value(_SETPOINT_SPECS[name], value)
        except ParamError as error:
            return False, f'setpoint refused: {error}'
        self.controller.set_setpoint(x, z)
        self.values['setpoint_x'], self.values['setpoint_z'] = x, z
        return True, ''

    # -- inputs -------------------------------------------------------------------
    def on_pose(self, now, x, z, pitch, stamp=None, earliest=None):
        """
        Record a pose received at ``now``, taken at ``stamp`` (default: ``now``).

        A non-finite one, or one whose stamp cannot be trusted, is dropped and said why.
        ``earliest``: where only bounds of the arrival are known (a sample taken from a
        queue arrived after ``earliest`` and by ``now``), the two checks of the stamp
        each use the bound that makes a refusal certain: in the future against ``now``,
        too old against ``earliest``.
        """
        stamp = self._checked('pose', now, stamp, (x, z, pitch),
                              f'x={x!r}, z={z!r}, pitch={pitch!r}', earliest)
        self.pose = None if stamp is None else (stamp, x, z, pitch)
        return stamp is not None

    def on_imu(self, now, pitch_rate, stamp=None, earliest=None):
        """Record an imu pitch rate received at ``now``, taken at ``stamp``; checked too."""
        stamp = self._checked('imu pitch rate', now, stamp, (pitch_rate,), repr(pitch_rate),
                              earliest)
        self.imu = None if stamp is None else (stamp, pitch_rate)
        return stamp is not None

    def take(self, now, samples, hold_ahead=False):
        """
        Apply the pose and imu samples queued since the last tick; return the refusals.

        The node calls it at its tick, before ``tick(now)``, with everything its queues
        held (``tickinputs.Sample``).  They are applied in stamp order (each input in
        the order it came, ``tickinputs.in_stamp_order``), each as ``on_pose`` /
        ``on_imu`` would have at its arrival: judged at the time it was ``received``
        where the node knows it (a callback's).  A sample taken from the queue arrived
        after the previous take and by ``now``: it is refused as in the future when it
        is ahead of ``now`` by more than ``stamp_tolerance``, and as too old when it
        was already older than ``input_timeout`` at the previous take (so a sample
        that only waited for a late tick is not refused for it).  A stamp in the
        future is thus caught later than at arrival by at most the time the newest
        sample of its input waited in the queue, up to one of its sample periods.
        The observer is then stepped by ``tick`` at the newest pose, as it is when
        callbacks feed the samples one by one.  Returns the reason of each refusal, in
        order.

        ``hold_ahead`` (the node runs on sim time): the node's clock is then a copy that
        /clock callbacks move on, behind the samples the middleware has already
        queued, so a sample stamped after ``now`` (by up to ``input_timeout``) is held
        for the first tick whose time reaches its stamp, where a callback per sample
        would have met it after the clock got there.  Without it, such a sample is
        judged now (and refused when it is beyond ``stamp_tolerance``).
        """
        due = self._held + list(samples)
        self._held = []
        if hold_ahead:
            limit = now + self.values['input_timeout']
            self._held = [s for s in due if now < s.stamp <= limit]
            if self._held:
                due = [s for s in due if not now < s.stamp <= limit]
        earliest, self._last_take = self._last_take, now
        refusals = []
        for sample in in_stamp_order(due):
            if sample.received is None:
                at, first = now, earliest
            else:
                at, first = sample.received, None
            if sample.kind == POSE:
                ok = self.on_pose(at, *sample.values, sample.stamp, first)
            else:
                ok = self.on_imu(at, *sample.values, sample.stamp, first)
            if not ok:
                refusals.append(self.reason)
        return refusals

    def _checked(self, name, now, stamp, values, shown, earliest=None):
        """Return the sample's stamp (``now`` if none), or None: refused and said why."""
        if not all(math.isfinite(v) for v in values):
            self._refuse(f'non-finite {name} refused ({shown})')
            return None
        stamp = now if stamp is None else stamp
        why = self._stamp_refusal(name.split()[0], now, stamp,
                                  now if earliest is None else min(now, earliest))
        if why:
            self._refuse(why)
            return None
        return stamp

    def _stamp_refusal(self, name, now, stamp, earliest):
        if not math.isfinite(stamp):
            return f'{name} with a non-finite stamp refused ({stamp!r})'
        ahead = stamp - now
        if ahead > self.values['stamp_tolerance']:
            return (f'{name} stamped {ahead:.3f} s in the future refused (beyond '
                    f'stamp_tolerance {self.values["stamp_tolerance"]:g} s: are the clocks '
                    'of the computers synchronized?)')
        age = earliest - stamp
        if age > self.values['input_timeout']:
            return (f'{name} stamped {now - stamp:.3f} s ago refused: older than '
                    f'input_timeout {self.values["input_timeout"]:g} s when it arrived')
        return ''

    def _refuse(self, reason):
        self.state, self.reason = 'refused', reason
        self._reset()

    def _reset(self):
        self.controller.reset()
        self._stepped = None

    def ages(self, now):
        """Ages [s] of the last pose and imu (None where there is none)."""
        return (None if self.pose is None else now - self.pose[0],
                None if self.imu is None else now - self.imu[0])

    # -- the tick -----------------------------------------------------------------
    def tick(self, now):
        """Return the ControlOutput to publish at ``now``, or None (and say why)."""
        self.ticks += 1
        timeout = self.values['input_timeout']
        pose_age, imu_age = self.ages(now)
        missing = [name for name, age in (('pose', pose_age), ('imu', imu_age)) if age is None]
        if missing:
            if self.state != 'refused':
                self.state, self.reason = 'waiting', 'no ' + ' and '.join(missing) + ' yet'
            self._reset()
            return None
        ages = (('pose', pose_age), ('imu', imu_age))
        stale = [f'{name} {age:.3f} s old' for name, age in ages
                 if age > timeout or age < -timeout]
        if stale:
            self.state = 'stale'
            self.reason = ', '.join(stale) + f' (input_timeout {timeout:g} s): no command'
            self._reset()
            return None
        taken, x, z, pitch = self.pose
        if self._stepped is not None and self.last_output is not None \
                and taken == self._stepped:
            self.commands += 1                   # no new pose since the last tick: hold
            return self.last_output
        try:
            out = self.controller.step(taken, x, z, pitch, self.imu[1])
        except ValueError as error:              # the clock went backwards (sim reset)
            self._reset()
            self.state, self.reason = 'waiting', f'{error}: restarting the observer'
            return None
        self._stepped = taken
        if not (math.isfinite(out.accel_z) and math.isfinite(out.pitch_accel)):
            self._refuse('the law produced a non-finite command: not sent')
            return None
        self.state, self.reason = 'active', 'commanding'
        self.commands += 1
        for i, active in enumerate(out.saturated):
            self.saturation_counts[i] += bool(active)
        self.guard_count += bool(out.thrust_guarded)
        self.last_output = out
        return out

    def diagnostics(self, now):
        """Key/value pairs (strings) for /diagnostics, and a level: 0 ok, 1 warn, 2 error."""
        pose_age, imu_age = self.ages(now)
        level = 0 if self.state == 'active' else (1 if self.state == 'waiting' else 2)
        if level == 0 and not self.gains_ok:
            level = 1
        n = max(1, self.commands)
        values = {
            'state': self.state,
            'reason': self.reason,
            'pose_age_s': 'none' if pose_age is None else f'{pose_age:.3f}',
            'imu_age_s': 'none' if imu_age is None else f'{imu_age:.3f}',
            'input_timeout_s': f'{self.values["input_timeout"]:g}',
            'commands_sent': str(self.commands),
            'gains': self.gains_text,
            'thrust_guard_fraction': f'{self.guard_count / n:.3f}',
            'setpoint': f'({self.values["setpoint_x"]:g}, {self.values["setpoint_z"]:g})',
        }
        for name, count in zip(SATURATION_NAMES, self.saturation_counts):
            values[f'{name}_active_fraction'] = f'{count / n:.3f}'
        if self.last_output is not None:
            values['u1'] = f'{self.last_output.u1:.5f}'
            values['u2'] = f'{self.last_output.u2:.5f}'
        return level, values
