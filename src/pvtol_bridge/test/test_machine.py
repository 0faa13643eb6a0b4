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
One test per row of the bridge's transition table (``machine.TABLE``), through the core.

Each row is reached the way a flight reaches it (a fake vehicle answers arm, disarm and
LAND, or refuses), its event raised the way the vehicle or the operator raises it, and
the test checks the next state, the transition recorded, and the frames sent after it
with their timing: throttle-min sticks, ARM and disarm commands and their resend
period, LAND and its resend period, the release frames and their duration.
"""

import math
from pathlib import Path
import sys

from pvtol_bridge import machine
from pvtol_bridge.machine import Action, Event, FAILSAFE, State
from pvtol_bridge.rc_override import release_frame
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bridge_fakes import (  # noqa: E402, I100
    ARDUCOPTER_READ, G, heartbeat, make, mavlink, param_value, telemetry)

DT = 0.05                   #: the bridge's tick (20 Hz)
LAND = 9                    #: ArduCopter's LAND custom mode
ALT_HOLD = 2
RELEASE = release_frame((1, 2, 3))
THROTTLE_MIN = (1500, 1500, 1100)   #: roll, pitch, throttle of the sticks at rest
ARM_CMD = mavlink.MAV_CMD_COMPONENT_ARM_DISARM

# The rules as specified, written out here rather than read from the module under test,
# so that a change to the table or its timings fails here until the spec is changed too.
ARM_SETTLE, ARM_RESEND, LAND_WAIT, LAND_RESEND = 0.2, 0.5, 3.0, 0.25     # [s]
FAILSAFE_STATES = ('landing', 'releasing')
EXPECTED = {   # (state, event): (next state(s), action)
    ('idle', 'arm_requested'): (('arming',), 'arm'),
    ('idle', 'disarm_requested'): (('idle',), 'disarm'),
    ('idle', 'enable'): (('driving',), 'drive'),
    ('arming', 'armed'): (('holding',), 'nothing'),
    ('arming', 'disarm_requested'): (('releasing',), 'release'),
    ('arming', 'arm_timeout'): (('releasing',), 'release'),
    ('arming', 'params_refused'): (('idle',), 'nothing'),
    ('arming', 'link_lost'): (('releasing',), 'release'),
    ('arming', 'shutdown'): (('idle',), 'release now'),
    ('holding', 'enable'): (('driving',), 'drive'),
    ('holding', 'disarm_requested'): (('holding',), 'disarm'),
    ('holding', 'disarmed'): (('releasing',), 'release'),
    ('holding', 'link_lost'): (('releasing',), 'release'),
    ('holding', 'shutdown'): (('idle',), 'LAND, release now'),
    ('driving', 'disable'): (FAILSAFE_STATES, 'stop'),
    ('driving', 'disarm_requested'): (FAILSAFE_STATES, 'stop, disarm'),
    ('driving', 'command_stale'): (FAILSAFE_STATES, 'stop'),
    ('driving', 'telemetry_stale'): (FAILSAFE_STATES, 'stop'),
    ('driving', 'tracker_stale'): (FAILSAFE_STATES, 'stop'),
    ('driving', 'estimate_fault'): (FAILSAFE_STATES, 'stop'),
    ('driving', 'mode_timeout'): (FAILSAFE_STATES, 'stop'),
    ('driving', 'link_lost'): (('releasing',), 'stop'),
    ('driving', 'pilot_mode'): (('releasing',), 'stop'),
    ('driving', 'disarmed'): (('releasing',), 'stop'),
    ('driving', 'shutdown'): (('idle',), 'LAND, release now'),
    ('landing', 'land_shown'): (('releasing',), 'nothing'),
    ('landing', 'land_timeout'): (('releasing',), 'nothing'),
    ('landing', 'disarmed'): (('releasing',), 'nothing'),
    ('landing', 'link_lost'): (('releasing',), 'nothing'),
    ('landing', 'disarm_requested'): (('landing',), 'disarm'),
    ('landing', 'shutdown'): (('idle',), 'LAND, release now'),
    ('releasing', 'release_done'): (('idle',), 'nothing'),
    ('releasing', 'enable'): (('driving',), 'drive'),
    ('releasing', 'arm_requested'): (('arming',), 'arm'),
    ('releasing', 'disarm_requested'): (('releasing',), 'disarm'),
    ('releasing', 'shutdown'): (('idle',), 'release now'),
}


class Rig:
    """A bridge and a fake ArduCopter at 20 Hz: heartbeats, telemetry, commands."""

    def __init__(self, obey_arm=True, obey_land=True, obey_disarm=True, **kw):
        self.bridge, self.link = make(**kw)
        self.t = 0.0
        self.armed, self.mode = False, 0
        self.obey_arm, self.obey_land, self.obey_disarm = obey_arm, obey_land, obey_disarm
        self.heartbeats = self.telemetry = self.commanding = self.tracking = True
        self.down = 0.0
        self.log = []           #: (t, message) of everything the bridge sent
        self.link.inbox = [(heartbeat(), ('127.0.0.1', 5760))] + telemetry(0.0, stamped=True)
        self.bridge.poll(0.0)
        self.bridge.tick(0.0)
        self._take()

    def _take(self):
        for msg in self.link.sent:
            self.log.append((self.t, msg))
            if msg.get_type() != 'COMMAND_LONG':
                continue
            if msg.command == ARM_CMD and msg.param1 == 1.0 and self.obey_arm:
                self.armed = True
            elif msg.command == ARM_CMD and msg.param1 == 0.0 and self.obey_disarm:
                self.armed = False
            elif is_land(msg) and self.obey_land:
                self.mode = LAND
        self.link.sent.clear()

    def inputs(self):
        """Queue this tick's heartbeat and telemetry, and poll."""
        inbox = telemetry(self.t, down=self.down, stamped=True) if self.telemetry else []
        if self.heartbeats:
            inbox.insert(0, (heartbeat(armed=self.armed, mode=self.mode), None))
        self.link.inbox = inbox
        self.bridge.poll(self.t)
        if self.tracking and self.bridge.tracker is not None:     # 2 ms old, level, at rest
            self.bridge.set_tracker_pose(self.t, self.t - 0.002, (0.0, 0.0, -self.down),
                                         (1.0, 0.0, 0.0, 0.0))

    def step(self, n=1):
        """Run ``n`` ticks; return the last Sent."""
        for _ in range(n):
            self.t = round(self.t + DT, 6)
            self.inputs()
            if self.commanding:
                self.bridge.set_command(self.t, G, 0.0)
            sent = self.bridge.tick(self.t)
            self._take()
        return sent

    def until(self, done, most=200):
        """Step until ``done()``; fail after ``most`` ticks."""
        for _ in range(most):
            if done():
                return self.t
            self.step()
        raise AssertionError(f'not reached in {most} ticks: state {self.bridge.state}')

    def call(self, request, *args):
        """Run a request at the present time, recording what it sent."""
        result = request(*args, self.t)
        self._take()
        return result

    def since(self, t0, mark=0):
        """Return [(t, message)] sent at or after ``t0`` (and after log entry ``mark``)."""
        return [(t, m) for t, m in self.log[mark:] if t >= t0 - 1e-9]


def is_land(msg):
    return (msg.get_type() == 'COMMAND_LONG' and msg.command == mavlink.MAV_CMD_DO_SET_MODE
            and msg.param2 == LAND)


def sticks(msg):
    """Return (roll, pitch, throttle) of an RC_CHANNELS_OVERRIDE."""
    return (msg.chan1_raw, msg.chan2_raw, msg.chan3_raw)


def overrides(sent):
    return [(t, m) for t, m in sent if m.get_type() == 'RC_CHANNELS_OVERRIDE']


def releases(sent):
    return [t for t, m in overrides(sent) if sticks(m) == RELEASE[:3]]


def driven(sent):
    return [t for t, m in overrides(sent) if sticks(m) != RELEASE[:3]]


def lands(sent):
    return [t for t, m in sent if is_land(m)]


def arm_commands(sent, value):
    return [t for t, m in sent if m.get_type() == 'COMMAND_LONG'
            and m.command == ARM_CMD and m.param1 == value]


# ------------------------------------------------------------ reaching each state

def idle(**kw):
    rig = Rig(**kw)
    rig.step(2)
    assert rig.bridge.state == State.IDLE
    return rig


def idle_armed(**kw):
    """Idle, the vehicle armed by the pilot (in the air or on the ground)."""
    rig = idle(**kw)
    rig.armed = True
    rig.step()
    assert rig.bridge.state == State.IDLE and rig.bridge.armed
    return rig


def arming(**kw):
    rig = idle(obey_arm=False, **kw)
    assert rig.call(rig.bridge.request_arm, True)[0]
    rig.step(2)
    assert rig.bridge.state == State.ARMING
    return rig


def holding(**kw):
    rig = idle(**kw)
    assert rig.call(rig.bridge.request_arm, True)[0]
    rig.until(lambda: rig.bridge.state == State.HOLDING)
    rig.step(2)
    return rig


def driving(**kw):
    rig = holding(**kw)
    ok, why = rig.call(rig.bridge.request_enable, True)
    assert ok, why
    rig.step(4)
    assert rig.bridge.state == State.DRIVING
    return rig


def landing(**kw):
    rig = driving(obey_land=False, **kw)
    rig.commanding = False
    rig.until(lambda: rig.bridge.state == State.LANDING)
    rig.step(2)
    return rig


def releasing(**kw):
    kw.setdefault('failsafe_action', 'release')
    rig = driving(**kw)
    rig.call(rig.bridge.request_enable, False)
    assert rig.bridge.state == State.RELEASING
    rig.step()
    return rig


def releasing_disarmed(**kw):
    """Releasing with the vehicle disarmed (its auto-disarm on the ground)."""
    rig = holding(**kw)
    rig.armed = False
    rig.step()
    assert rig.bridge.state == State.RELEASING
    return rig


# ------------------------------------------------------------- raising each event

def raise_event(rig, event):
    """Make ``event`` happen to ``rig`` the way a flight does; return (when, log mark)."""
    b = rig.bridge
    t0, mark = rig.t, len(rig.log)
    if event == Event.ARM_REQUESTED:
        assert rig.call(b.request_arm, True)[0]
    elif event == Event.DISARM_REQUESTED:
        rig.obey_disarm = False          # the frames after the request, before it shows
        assert rig.call(b.request_arm, False)[0]
    elif event == Event.ENABLE:
        ok, why = rig.call(b.request_enable, True)
        assert ok, why
    elif event == Event.DISABLE:
        assert rig.call(b.request_enable, False)[0]
    elif event == Event.ARMED:
        rig.armed = True
        rig.step()
    elif event == Event.DISARMED:
        rig.armed = False
        rig.step()
    elif event == Event.PILOT_MODE:
        rig.mode = ALT_HOLD
        rig.step()
    elif event == Event.COMMAND_STALE:
        rig.commanding = False
        rig.until(lambda: b.state != State.DRIVING, 10)
    elif event == Event.TELEMETRY_STALE:
        rig.telemetry = False
        rig.until(lambda: b.state != State.DRIVING, 20)
    elif event == Event.TRACKER_STALE:
        rig.tracking = False
        rig.until(lambda: b.state != State.DRIVING, 20)
    elif event == Event.ESTIMATE_FAULT:
        def runaway():
            rig.down -= 0.25                 # 5 m/s up, its velocity 0
            return b.state != State.DRIVING
        rig.until(runaway, 20)
    elif event == Event.LINK_LOST:
        rig.heartbeats = False
        rig.until(lambda: not b.link_up(rig.t), 60)
    elif event == Event.LAND_SHOWN:
        rig.mode = LAND
        rig.step()
    elif event == Event.LAND_TIMEOUT:
        rig.until(lambda: b.state != State.LANDING, 80)
    elif event == Event.ARM_TIMEOUT:
        rig.until(lambda: b.state != State.ARMING, 120)
    elif event == Event.PARAMS_REFUSED:
        rig.until(lambda: b.state != State.ARMING, 40)
    elif event == Event.RELEASE_DONE:
        rig.until(lambda: b.state != State.RELEASING, 40)
    elif event == Event.SHUTDOWN:
        rig.call(b.shutdown)
    elif event == Event.MODE_TIMEOUT:
        rig.until(lambda: b.state != State.DRIVING, 80)
    else:
        raise AssertionError(f'no way to raise {event}')
    return t0, mark


def driving_targets(**kw):
    """Driving SET_ATTITUDE_TARGET, the vehicle never entering GUIDED_NOGPS."""
    rig = Rig(command_interface='attitude_target', autopilot_params='read', **kw)
    rig.armed = True
    rig.link.inbox = [(param_value(n, v), None) for n, v in ARDUCOPTER_READ.items()]
    rig.bridge.poll(rig.t)
    rig.step(20)
    assert rig.bridge.params_ready
    ok, why = rig.call(rig.bridge.request_enable, True)
    assert ok, why
    rig.step()
    return rig


def driving_tracked(**kw):
    """Driving on a tracker's pose (``pose_source: tracker``)."""
    return driving(pose_source='tracker', **kw)


def params_never_read(**kw):
    rig = idle(autopilot_params='read', param_timeout=1.0, **kw)
    assert rig.call(rig.bridge.request_arm, True)[0]
    rig.step()
    assert rig.bridge.state == State.ARMING
    return rig


#: (state, event) -> how to reach the state for that row (default: REACH[state])
REACH = {State.IDLE: idle, State.ARMING: arming, State.HOLDING: holding,
         State.DRIVING: driving, State.LANDING: landing, State.RELEASING: releasing}
SPECIAL = {(State.IDLE, Event.DISARM_REQUESTED): idle_armed,
           (State.IDLE, Event.ENABLE): idle_armed,
           (State.ARMING, Event.PARAMS_REFUSED): params_never_read,
           (State.DRIVING, Event.MODE_TIMEOUT): driving_targets,
           (State.DRIVING, Event.TRACKER_STALE): driving_tracked,
           (State.RELEASING, Event.ARM_REQUESTED): releasing_disarmed}


def setups(row):
    """Return [(failsafe_action, reach)] to test ``row`` with (both actions on a failsafe)."""
    reach = SPECIAL.get((row.state, row.event), REACH[row.state])
    if row.state == State.RELEASING and reach is releasing:
        return [('release', reach)]
    if row.state == State.LANDING:
        return [('land', reach)]
    return [('land', reach), ('release', reach)]


def test_the_table_is_the_specified_one_and_every_failsafe_choice_is_a_rows_next_state():
    assert set(machine.TABLE) == {(r.state, r.event) for r in machine.ROWS}
    assert len(machine.TABLE) == len(machine.ROWS)          # no row given twice
    table = {(str(r.state), str(r.event)): (tuple(map(str, r.after)), str(r.action))
             for r in machine.ROWS}
    assert table == EXPECTED
    assert (machine.ARM_SETTLE, machine.ARM_RESEND, machine.LAND_WAIT, machine.LAND_RESEND) \
        == (ARM_SETTLE, ARM_RESEND, LAND_WAIT, LAND_RESEND)
    for r in machine.ROWS:
        if r.action in (Action.STOP, Action.STOP_DISARM):
            for action in ('land', 'release'):
                for armed in (True, False):
                    chosen, _ = machine.failsafe_choice(action, armed, r.event)
                    assert chosen in r.after, (r, action, armed)
        else:
            assert len(r.after) == 1, r


def check_frames(rig, row, after, t0, t_event, mark):
    """Check the frames after the transition (at ``t_event``) and their timing, by action."""
    b = rig.bridge
    action = Action(EXPECTED[(str(row.state), str(row.event))][1])

    def since(t):
        return rig.since(t, mark)

    sent = since(t_event)
    if action == Action.ARM:
        rig.step(8)
        sent = since(t0)
        first = overrides(sent)[0]
        assert sticks(first[1]) == THROTTLE_MIN
        arm = arm_commands(sent, 1.0)
        assert arm, 'no ARM command'
        # the ARM command only after ARM_SETTLE of throttle-min sticks
        assert arm[0] - first[0] >= ARM_SETTLE - 1e-9
        assert arm[0] - first[0] <= ARM_SETTLE + 2 * DT
        assert all(sticks(m) == THROTTLE_MIN for _, m in overrides(sent))
    elif action == Action.DISARM:
        rig.step(12)
        cmds = arm_commands(since(t0), 0.0)
        assert cmds and cmds[0] - t0 <= DT + 1e-9, cmds
        gaps = [b - a for a, b in zip(cmds, cmds[1:])]
        assert gaps and all(abs(g - ARM_RESEND) <= DT + 1e-9 for g in gaps), gaps
        assert b.state == after                 # no state change until it shows
        if after == State.HOLDING:
            assert all(sticks(m) == THROTTLE_MIN for _, m in overrides(since(t0)))
    elif action == Action.DRIVE:
        rig.step(3)
        sent = since(t0)
        assert not releases(sent)
        if row.event == Event.ENABLE and b.path is b.sticks:
            assert len(driven(sent)) >= 3
            assert any(sticks(m)[2] > 1100 for _, m in overrides(sent))
    elif action in (Action.STOP, Action.STOP_DISARM) and after == State.LANDING:
        rig.step(int(2.0 / DT))
        sent = since(t_event)
        land = lands(sent)
        assert land and land[0] - t_event <= DT + 1e-9    # LAND on the failsafe's tick
        gaps = [b - a for a, b in zip(land, land[1:])]
        # every LAND_RESEND, rounded up to the next tick
        assert all(LAND_RESEND - 1e-9 <= g <= LAND_RESEND + DT + 1e-9
                   for g in gaps), gaps
        assert len(land) >= int(2.0 / (LAND_RESEND + DT))
        if b.path is b.sticks:
            held = [sticks(m) for _, m in overrides(sent)]
            assert held and all(p == 1500 and r == 1500 and th > 1100 for r, p, th in held)
        else:                   # level at the hover estimate, as an attitude target
            held = [m for _, m in sent if m.get_type() == 'SET_ATTITUDE_TARGET']
            assert len(held) >= int(2.0 / DT) - 1
            assert all(abs(m.q[2]) < 0.01 and 0.2 < m.thrust < 0.6 for m in held)
    elif action in (Action.STOP, Action.STOP_DISARM, Action.RELEASE, Action.NOTHING) \
            and after == State.RELEASING:
        rig.step(int((b.config.release_duration + 0.5) / DT))
        sent = since(t_event)
        if b.path is not b.sticks:          # attitude targets: the stream stops
            assert not [m for t, m in sent if m.get_type() == 'SET_ATTITUDE_TARGET'
                        and t > t_event + DT]
            asked = [m.param2 for _, m in sent if m.get_type() == 'COMMAND_LONG'
                     and m.command == mavlink.MAV_CMD_DO_SET_MODE]
            assert LAND not in asked        # (still in STABILIZE: nothing to ask back)
            return
        rel = releases(sent)
        assert rel and rel[0] - t_event <= DT + 1e-9      # released on the event's tick
        assert not driven(sent)
        assert not lands(since(t_event + DT))
        # repeated for release_duration, then nothing
        assert rel[-1] - rel[0] == pytest.approx(b.config.release_duration, abs=DT + 1e-9)
        assert b.state == State.IDLE
        if action == Action.STOP_DISARM:
            assert arm_commands(sent, 0.0)
    elif action in (Action.LAND_RELEASE, Action.RELEASE_NOW):
        now = [m for t, m in sent if t == t_event]
        land = [m for m in now if is_land(m)]
        rel = [m for m in now if m.get_type() == 'RC_CHANNELS_OVERRIDE'
               and sticks(m) == RELEASE[:3]]
        assert len(rel) == 3
        lands_expected = (action == Action.LAND_RELEASE and rig.armed
                          and b.config.failsafe_action == 'land')
        assert len(land) == (3 if lands_expected else 0)
        assert b.state == State.IDLE
        rig.step(5)
        assert not overrides(since(t_event + DT)) and not lands(since(t_event + DT))
    elif action == Action.NOTHING:
        rig.step(4)
        sent = since(t_event + DT)
        if after == State.HOLDING:
            assert all(sticks(m) == THROTTLE_MIN for _, m in overrides(sent))
            assert len(overrides(sent)) == 4
            assert not arm_commands(sent, 1.0)        # armed: the command stops
        elif row.event == Event.PARAMS_REFUSED:     # nothing of this arm ever went out
            assert not overrides(since(t0)) and not arm_commands(since(t0), 1.0)
        else:
            assert not overrides(since(t_event)) and not lands(since(t_event))
    else:
        raise AssertionError(f'no frame check for {row}')


CASES = [pytest.param(row, action, reach, id=f'{row.state}-{row.event}-{action}')
         for row in machine.ROWS for action, reach in setups(row)]


@pytest.mark.parametrize('row, failsafe_action, reach', CASES)
def test_row(row, failsafe_action, reach):
    rig = reach(failsafe_action=failsafe_action)
    b = rig.bridge
    assert b.state == row.state
    armed = rig.armed
    rig.obey_land = False               # LAND's resend is seen (LAND shown is its own row)
    t0, mark = raise_event(rig, row.event)
    tr = b.transition
    assert tr is not None and tr.event == row.event and tr.before == row.state, tr
    after = EXPECTED[(str(row.state), str(row.event))][0]
    if len(after) > 1:          # land needs an armed vehicle and failsafe_action land
        expected = 'landing' if failsafe_action == 'land' and armed else 'releasing'
    else:
        expected = after[0]
    assert tr.after == expected
    # the event is seen within a tick of its cause (a timeout: at its time, see below)
    check_frames(rig, row, expected, t0, tr.t, mark)
    if EXPECTED[(str(row.state), str(row.event))][1] in ('stop', 'stop, disarm'):
        assert b.failsafe == tr.reason and b.failsafe
    assert math.isfinite(tr.t)


# --------------------------------------------------- the timings of the timed events

def test_the_land_hold_gives_up_at_land_wait():
    rig = landing()
    start = rig.bridge._land_since
    raise_event(rig, Event.LAND_TIMEOUT)
    waited = rig.bridge.transition.t - start
    assert LAND_WAIT < waited <= LAND_WAIT + DT + 1e-9


def test_an_arm_request_gives_up_at_arm_timeout():
    rig = arming(arm_timeout=2.0)
    start = rig.bridge._arm[1]
    raise_event(rig, Event.ARM_TIMEOUT)
    assert 2.0 < rig.bridge.transition.t - start <= 2.0 + DT + 1e-9
    assert 'arm not confirmed within 2 s' in rig.bridge.arm_error


def test_the_release_lasts_release_duration():
    rig = driving(failsafe_action='release', release_duration=0.5)
    rig.call(rig.bridge.request_enable, False)
    start = rig.t
    raise_event(rig, Event.RELEASE_DONE)
    assert 0.5 < rig.bridge.transition.t - start <= 0.5 + DT + 1e-9


def test_stale_commands_stop_at_command_timeout_and_link_loss_at_link_timeout():
    rig = driving()
    last = rig.t
    raise_event(rig, Event.COMMAND_STALE)
    assert 0.15 < rig.bridge.transition.t - last <= 0.15 + DT + 1e-9
    rig = holding(link_timeout=1.0)
    last = rig.t
    raise_event(rig, Event.LINK_LOST)
    assert rig.bridge.transition.event == Event.LINK_LOST
    assert 1.0 < rig.bridge.transition.t - last <= 1.0 + DT + 1e-9


def test_a_silent_tracker_lands_at_tracker_timeout_saying_why():
    rig = driving_tracked(tracker_timeout=0.3)
    taken = rig.t - 0.002               # the last pose the tracker took
    raise_event(rig, Event.TRACKER_STALE)
    tr = rig.bridge.transition
    assert tr.event == Event.TRACKER_STALE and tr.after == State.LANDING
    assert 0.3 < tr.t - taken <= 0.3 + DT + 1e-9
    assert 'tracker pose stale' in tr.reason and 'tracker_timeout 0.3 s' in tr.reason
    assert lands(rig.since(tr.t))[0] == pytest.approx(tr.t)


def test_a_short_tracker_dropout_changes_nothing():
    rig = driving_tracked(tracker_timeout=0.3)
    rig.tracking = False
    rig.step(5)                         # 0.25 s without a pose
    rig.tracking = True
    rig.step(20)
    assert rig.bridge.state == State.DRIVING and rig.bridge.failsafe is None


# ------------------------------------------------------------ the disarm bug and kin

@pytest.mark.parametrize('how', ('requested', 'by the autopilot'))
def test_a_disarm_in_holding_hands_the_throttle_back_within_a_tick(how):
    # Before the table: the bridge stayed in holding and overrode 1500/1500/1100 for good
    rig = holding()
    if how == 'requested':
        assert rig.call(rig.bridge.request_arm, False)[0]
        rig.step()                          # the disarm command goes out; the vehicle obeys
    else:
        rig.armed = False                   # its auto-disarm on the ground
    rig.step()
    shown = rig.t                           # the first heartbeat that shows disarmed
    assert rig.bridge.state == State.RELEASING
    rig.step(int(5.0 / DT))
    after = rig.since(shown)
    assert releases(after)[0] == shown
    assert not driven(after)                # no throttle-min override after the release
    assert rig.bridge.state == State.IDLE
    assert not overrides(rig.since(shown + 1.5))


def test_a_disarm_while_arming_stops_the_throttle_min_sticks():
    rig = arming()
    withdrawn, mark = rig.t, len(rig.log)
    assert rig.call(rig.bridge.request_arm, False)[0]
    assert rig.bridge.state == State.RELEASING
    rig.step(int(3.0 / DT))
    assert not arm_commands(rig.since(withdrawn, mark), 1.0)     # the ARM never goes out
    assert not driven(rig.since(withdrawn, mark))
    assert rig.bridge.state == State.IDLE and rig.bridge._arm is None


def test_a_disarm_while_landing_releases_at_the_heartbeat():
    rig = landing()
    rig.armed = False
    rig.step()
    assert rig.bridge.state == State.RELEASING
    assert releases(rig.since(rig.t))


def test_no_re_enable_while_land_is_asked():
    rig = landing()
    rig.commanding = True
    rig.step()
    ok, why = rig.call(rig.bridge.request_enable, True)
    assert not ok and 'landing' in why
    assert rig.bridge.state == State.LANDING


def test_events_without_a_row_change_nothing():
    rig = idle()
    for event in Event:
        if machine.row(State.IDLE, event) is None:
            assert not rig.bridge._fire(event, rig.t, 'x')
            assert rig.bridge.state == State.IDLE and rig.bridge.transition is None
    assert machine.row('idle', 'armed') is None
    assert machine.row('driving', 'command_stale').after == FAILSAFE


def test_diagnostics_show_the_state_and_the_last_transition():
    rig = driving()
    raise_event(rig, Event.COMMAND_STALE)
    status = rig.bridge.status(rig.t)
    assert status['state'] == 'landing'
    assert status['transition'].startswith('driving --command_stale--> landing: cmd_accel stale')


def test_the_failsafe_choice():
    assert machine.failsafe_choice('land', True, Event.COMMAND_STALE) == (State.LANDING, False)
    assert machine.failsafe_choice('land', False, Event.COMMAND_STALE) == (State.RELEASING, True)
    assert machine.failsafe_choice('release', True, Event.DISABLE) == (State.RELEASING, True)
    assert machine.failsafe_choice('land', True, Event.PILOT_MODE) == (State.RELEASING, False)
    assert machine.failsafe_choice('release', True, Event.PILOT_MODE) == (State.RELEASING, False)
    assert machine.failsafe_choice('land', True, Event.LINK_LOST) == (State.RELEASING, False)
    assert machine.failsafe_choice('release', True, Event.LINK_LOST) == (State.RELEASING, True)


def test_due_judges_the_watchdogs_in_order():
    f = machine.Facts
    d = State.DRIVING
    assert machine.due(d, f()) is None
    assert machine.due(d, f(link_up=False, command_fresh=False)) == Event.LINK_LOST
    assert machine.due(d, f(command_fresh=False, telemetry_fresh=False)) == Event.COMMAND_STALE
    assert machine.due(d, f(telemetry_fresh=False, estimate_fault=True)) \
        == Event.TELEMETRY_STALE
    assert machine.due(d, f(telemetry_fresh=False, tracker_fresh=False)) \
        == Event.TELEMETRY_STALE
    assert machine.due(d, f(tracker_fresh=False, estimate_fault=True)) == Event.TRACKER_STALE
    assert machine.due(d, f(estimate_fault=True)) == Event.ESTIMATE_FAULT
    a = State.ARMING
    assert machine.due(a, f(link_up=False, param_error=True)) == Event.LINK_LOST
    assert machine.due(a, f(param_error=True, arm_age=9.0)) == Event.PARAMS_REFUSED
    assert machine.due(a, f(arm_age=5.0)) is None
    assert machine.due(a, f(arm_age=5.01)) == Event.ARM_TIMEOUT
    assert machine.due(State.HOLDING, f(arm_age=9.0, param_error=True)) is None
    assert machine.due(State.HOLDING, f(link_up=False)) == Event.LINK_LOST
    la = State.LANDING
    assert machine.due(la, f(land_shown=True, link_up=False)) == Event.LAND_SHOWN
    assert machine.due(la, f(link_up=False, land_age=9.0)) == Event.LINK_LOST
    assert machine.due(la, f(land_age=LAND_WAIT)) is None
    assert machine.due(la, f(land_age=LAND_WAIT + 0.01)) == Event.LAND_TIMEOUT
    r = State.RELEASING
    assert machine.due(r, f(release_left=0.0)) is None
    assert machine.due(r, f(release_left=-0.01)) == Event.RELEASE_DONE
    assert machine.due(State.IDLE, f(link_up=False)) is None


def test_the_pilots_mode():
    # the drive mode is never the pilot's; the mode of before only until the drive mode shows
    assert not machine.pilot_took_over(4, 4, 0, False)
    assert not machine.pilot_took_over(0, 4, 0, False)
    assert machine.pilot_took_over(0, 4, 0, True)
    assert machine.pilot_took_over(2, 4, 0, False)
    assert machine.pilot_took_over(2, 0, 0, False)


def test_the_diagram_has_a_line_per_row_in_the_tables_order():
    lines = machine.diagram().split('\n')
    assert lines[:2] == ['| state | event | next | action | rule |', '|---|---|---|---|---|']
    assert len(lines) == len(machine.ROWS) + 2
    assert lines[2] == ('| idle | arm_requested | arming | arm | '
                        'arm with the throttle held at minimum |')
    for line, r in zip(lines[2:], machine.ROWS):
        cells = [c.strip() for c in line.strip('|').split('|')]
        assert cells == [r.state.value, r.event.value, ' or '.join(s.value for s in r.after),
                         r.action.value, r.why]
    assert '| driving | command_stale | landing or releasing | stop |' in machine.diagram()


def test_a_disarm_the_autopilot_refuses_is_retried_until_arm_timeout_then_reported():
    rig = holding(arm_timeout=2.0)
    rig.obey_disarm = False
    asked = rig.t
    assert rig.call(rig.bridge.request_arm, False)[0]
    rig.step(int(4.0 / DT))
    sent = arm_commands(rig.since(asked), 0.0)
    # every ARM_RESEND from the next tick, within arm_timeout of the request, then no more
    assert sent == pytest.approx([asked + DT + k * ARM_RESEND for k in range(4)])
    assert 'disarm not confirmed within 2 s' in rig.bridge.arm_error
    assert rig.bridge.state == State.HOLDING   # still armed: the sticks stay down
    assert all(sticks(m) == THROTTLE_MIN for _, m in overrides(rig.since(asked + DT)))
