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
The bridge's safety rules as one transition table: (state, event) -> (next, action).

Pure data and pure functions: no link, no clock.  ``core.Bridge`` observes the vehicle
and the requests, names what happened as an ``Event``, and carries out the ``Row``
this table gives; a (state, event) pair that is not in the table changes nothing.
Which failsafe runs (land or release) is chosen in one place, ``failsafe_choice``.
Which event a tick raises, and in which order the watchdogs are judged, is ``due``.

The table is documented in docs/bridge.md by ``diagram()`` (test_docs checks that
the two agree), and every row has a unit test (test_machine).

The states:

- ``idle``: the bridge sends nothing;
- ``arming``: throttle-min sticks, then the arm command (retried) until a heartbeat
  shows armed;
- ``holding``: armed on the ground, throttle-min sticks until enable;
- ``driving``: the command path flies cmd_accel;
- ``landing``: LAND asked (re-sent every ``LAND_RESEND``), level at the hover estimate,
  until the heartbeat shows LAND, the vehicle disarms, the link is lost or
  ``LAND_WAIT`` passes;
- ``releasing``: the command path hands the vehicle back for ``release_duration``.
"""

from enum import Enum
from typing import NamedTuple

ARM_SETTLE = 0.2      #: [s] of throttle-min sticks before the arm command
ARM_RESEND = 0.5      #: [s] between arm (or disarm) commands until the heartbeat shows it
LAND_WAIT = 3.0       #: [s] the LAND hold waits for the heartbeat to show LAND
LAND_RESEND = 0.25    #: [s] between LAND requests while landing


class State(str, Enum):
    """The bridge's states (their values are what /diagnostics shows)."""

    IDLE = 'idle'
    ARMING = 'arming'
    HOLDING = 'holding'
    DRIVING = 'driving'
    LANDING = 'landing'
    RELEASING = 'releasing'

    def __str__(self):
        """Return the value ('idle', ...)."""
        return self.value


class Event(str, Enum):
    """What can happen to the bridge (requests, the vehicle's heartbeat, watchdogs)."""

    ARM_REQUESTED = 'arm_requested'          #: ~/arm true
    DISARM_REQUESTED = 'disarm_requested'    #: ~/arm false
    ENABLE = 'enable'                        #: ~/enable true, every check passed
    DISABLE = 'disable'                      #: ~/enable false
    ARMED = 'armed'                          #: a heartbeat shows armed
    DISARMED = 'disarmed'                    #: a heartbeat shows disarmed
    PILOT_MODE = 'pilot_mode'                #: a heartbeat shows a mode the bridge did not ask
    MODE_TIMEOUT = 'mode_timeout'            #: the path's mode not entered in its time
    COMMAND_STALE = 'command_stale'          #: cmd_accel older than command_timeout
    TELEMETRY_STALE = 'telemetry_stale'      #: ATTITUDE or position older than its timeout
    TRACKER_STALE = 'tracker_stale'          #: no tracker pose within tracker_timeout
    ESTIMATE_FAULT = 'estimate_fault'        #: the position runs away from its velocity
    LINK_LOST = 'link_lost'                  #: no vehicle heartbeat for link_timeout
    LAND_SHOWN = 'land_shown'                #: the heartbeat shows LAND
    LAND_TIMEOUT = 'land_timeout'            #: LAND not shown within LAND_WAIT
    ARM_TIMEOUT = 'arm_timeout'              #: armed not shown within arm_timeout
    PARAMS_REFUSED = 'params_refused'        #: the autopilot's parameters refused
    RELEASE_DONE = 'release_done'            #: release_duration over
    SHUTDOWN = 'shutdown'                    #: the bridge is going away

    def __str__(self):
        """Return the value ('arm_requested', ...)."""
        return self.value


class Action(str, Enum):
    """What the core does on a transition (``core.Bridge._do``)."""

    NOTHING = 'nothing'      #: the state changes, no frame of its own
    ARM = 'arm'              #: start an arm request (throttle-min sticks, then the command)
    DISARM = 'disarm'        #: send the disarm command until a heartbeat shows it
    DRIVE = 'drive'          #: start the command path and the adapter
    STOP = 'stop'            #: stop driving; land or release as ``failsafe_choice`` says
    STOP_DISARM = 'stop, disarm'    #: STOP, then DISARM
    RELEASE = 'release'      #: hand the vehicle back (no mode asked back)
    LAND_RELEASE = 'LAND, release now'   #: LAND (if ``failsafe_choice`` lands), release
    RELEASE_NOW = 'release now'          #: the release frames at once, no LAND

    def __str__(self):
        """Return the value ('arm', ...)."""
        return self.value


#: STOP's next state is one of these, chosen by ``failsafe_choice``
FAILSAFE = (State.LANDING, State.RELEASING)


class Row(NamedTuple):
    """One transition: in ``state``, on ``event``, go to ``after`` and do ``action``."""

    state: State
    event: Event
    after: tuple        #: the next state (one), or FAILSAFE for ``failsafe_choice``
    action: Action
    why: str            #: the rule in words, for the docs


S, E, A = State, Event, Action
_ROWS = (
    Row(S.IDLE, E.ARM_REQUESTED, (S.ARMING,), A.ARM,
        'arm with the throttle held at minimum'),
    Row(S.IDLE, E.DISARM_REQUESTED, (S.IDLE,), A.DISARM,
        'disarm a vehicle the bridge does not hold'),
    Row(S.IDLE, E.ENABLE, (S.DRIVING,), A.DRIVE,
        'engage a vehicle armed by the pilot (in the air or on the ground)'),
    Row(S.ARMING, E.ARMED, (S.HOLDING,), A.NOTHING,
        'armed: hold the throttle at minimum until enable'),
    Row(S.ARMING, E.DISARM_REQUESTED, (S.RELEASING,), A.RELEASE,
        'the arm request is withdrawn: hand the sticks back'),
    Row(S.ARMING, E.ARM_TIMEOUT, (S.RELEASING,), A.RELEASE,
        'the autopilot refused to arm: hand the sticks back'),
    Row(S.ARMING, E.PARAMS_REFUSED, (S.IDLE,), A.NOTHING,
        'no throttle minimum to arm with: nothing was sent'),
    Row(S.ARMING, E.LINK_LOST, (S.RELEASING,), A.RELEASE,
        'no heartbeat: hand the sticks back'),
    Row(S.ARMING, E.SHUTDOWN, (S.IDLE,), A.RELEASE_NOW,
        'the bridge goes away: release now'),
    Row(S.HOLDING, E.ENABLE, (S.DRIVING,), A.DRIVE,
        'take off from the ground'),
    Row(S.HOLDING, E.DISARM_REQUESTED, (S.HOLDING,), A.DISARM,
        'disarm; the sticks stay down until the heartbeat shows it'),
    Row(S.HOLDING, E.DISARMED, (S.RELEASING,), A.RELEASE,
        'disarmed (asked, or the autopilot on its own): the radio gets its throttle back'),
    Row(S.HOLDING, E.LINK_LOST, (S.RELEASING,), A.RELEASE,
        'no heartbeat: hand the sticks back'),
    Row(S.HOLDING, E.SHUTDOWN, (S.IDLE,), A.LAND_RELEASE,
        'the bridge goes away: LAND and release now'),
    Row(S.DRIVING, E.DISABLE, FAILSAFE, A.STOP,
        'the operator stops the bridge'),
    Row(S.DRIVING, E.DISARM_REQUESTED, FAILSAFE, A.STOP_DISARM,
        'stop driving, then disarm'),
    Row(S.DRIVING, E.COMMAND_STALE, FAILSAFE, A.STOP,
        'no fresh cmd_accel: the controller is gone'),
    Row(S.DRIVING, E.TELEMETRY_STALE, FAILSAFE, A.STOP,
        'no fresh pose: the controller flies blind'),
    Row(S.DRIVING, E.TRACKER_STALE, FAILSAFE, A.STOP,
        'no fresh tracker pose (occlusion, the driver gone): the controller flies blind'),
    Row(S.DRIVING, E.ESTIMATE_FAULT, FAILSAFE, A.STOP,
        "the autopilot's position is not believed"),
    Row(S.DRIVING, E.MODE_TIMEOUT, FAILSAFE, A.STOP,
        "the path's mode was not entered"),
    Row(S.DRIVING, E.LINK_LOST, (S.RELEASING,), A.STOP,
        'no heartbeat: release (a LAND could not be seen)'),
    Row(S.DRIVING, E.PILOT_MODE, (S.RELEASING,), A.STOP,
        "the pilot's mode switch: release to the pilot at once"),
    Row(S.DRIVING, E.DISARMED, (S.RELEASING,), A.STOP,
        'disarmed under the bridge: release'),
    Row(S.DRIVING, E.SHUTDOWN, (S.IDLE,), A.LAND_RELEASE,
        'the bridge goes away: LAND and release now'),
    Row(S.LANDING, E.LAND_SHOWN, (S.RELEASING,), A.NOTHING,
        'the autopilot lands: release'),
    Row(S.LANDING, E.LAND_TIMEOUT, (S.RELEASING,), A.NOTHING,
        'LAND not shown in time: release'),
    Row(S.LANDING, E.DISARMED, (S.RELEASING,), A.NOTHING,
        'disarmed: nothing left to land'),
    Row(S.LANDING, E.LINK_LOST, (S.RELEASING,), A.NOTHING,
        'no heartbeat: release'),
    Row(S.LANDING, E.DISARM_REQUESTED, (S.LANDING,), A.DISARM,
        'disarm (the autopilot refuses in the air); LAND goes on'),
    Row(S.LANDING, E.SHUTDOWN, (S.IDLE,), A.LAND_RELEASE,
        'the bridge goes away: LAND and release now'),
    Row(S.RELEASING, E.RELEASE_DONE, (S.IDLE,), A.NOTHING,
        'released'),
    Row(S.RELEASING, E.ENABLE, (S.DRIVING,), A.DRIVE,
        'the operator takes the vehicle back (during LAND a new enable is refused)'),
    Row(S.RELEASING, E.ARM_REQUESTED, (S.ARMING,), A.ARM,
        'arm again'),
    Row(S.RELEASING, E.DISARM_REQUESTED, (S.RELEASING,), A.DISARM,
        'disarm while the release goes on'),
    Row(S.RELEASING, E.SHUTDOWN, (S.IDLE,), A.RELEASE_NOW,
        'the bridge goes away: release now'),
)
del S, E, A

#: (state, event) -> Row; a pair not here changes nothing
TABLE = {(row.state, row.event): row for row in _ROWS}
ROWS = _ROWS


def row(state, event):
    """Return the Row for (``state``, ``event``), or None: the event changes nothing."""
    return TABLE.get((State(state), Event(event)))


def failsafe_choice(failsafe_action, armed, event):
    """
    Choose the failsafe of a STOP or a LAND_RELEASE: return (next state, ask mode back).

    Land (``failsafe_action`` land) needs an armed vehicle whose heartbeat the bridge
    can see: after the pilot's mode switch, a disarm or a lost link it releases.  The
    mode of before enable is asked back only on a release the operator chose
    (``failsafe_action`` release): after a LAND, the pilot's switch or a disarm nothing
    asks for another mode, nor after a lost link unless the operator chose release.
    """
    land = failsafe_action == 'land' and armed
    if event in (Event.PILOT_MODE, Event.DISARMED):
        return State.RELEASING, False
    if event == Event.LINK_LOST:
        return State.RELEASING, not land
    if land:
        return State.LANDING, False
    return State.RELEASING, True


class Facts(NamedTuple):
    """What a tick knows, for ``due`` (ages in s; booleans as observed)."""

    link_up: bool = True
    command_fresh: bool = True
    telemetry_fresh: bool = True
    tracker_fresh: bool = True      #: with pose_source tracker: a pose within tracker_timeout
    estimate_fault: bool = False
    land_shown: bool = False        #: the heartbeat shows the profile's LAND mode
    param_error: bool = False       #: the autopilot's parameters were refused
    arm_age: float = 0.0            #: since the arm request (or since its parameters came)
    arm_timeout: float = 5.0
    land_age: float = 0.0           #: since landing began
    release_left: float = 0.0       #: of release_duration


def due(state, facts):
    """
    Return the Event a tick raises in ``state`` (None: none), the watchdogs in order.

    Driving: the link, then the command, the telemetry, the tracker, the estimate.  Arming and
    holding: the link; arming then the parameters and its time.  Landing: LAND shown,
    the link, its time.  Releasing: its time.  The path's mode and the heartbeat's
    events (armed, disarmed, the pilot's mode) are raised where they are seen (``core``).
    """
    f = facts
    if state == State.DRIVING:
        if not f.link_up:
            return Event.LINK_LOST
        if not f.command_fresh:
            return Event.COMMAND_STALE
        if not f.telemetry_fresh:
            return Event.TELEMETRY_STALE
        if not f.tracker_fresh:
            return Event.TRACKER_STALE
        if f.estimate_fault:
            return Event.ESTIMATE_FAULT
        return None
    if state in (State.ARMING, State.HOLDING):
        if not f.link_up:
            return Event.LINK_LOST
        if state == State.ARMING and f.param_error:
            return Event.PARAMS_REFUSED
        if state == State.ARMING and f.arm_age > f.arm_timeout:
            return Event.ARM_TIMEOUT
        return None
    if state == State.LANDING:
        if f.land_shown:
            return Event.LAND_SHOWN
        if not f.link_up:
            return Event.LINK_LOST
        if f.land_age > LAND_WAIT:
            return Event.LAND_TIMEOUT
        return None
    if state == State.RELEASING and f.release_left < 0.0:
        return Event.RELEASE_DONE
    return None


def pilot_took_over(custom_mode, drive_mode, mode_before, confirmed):
    """
    Whether a heartbeat's mode while driving is the pilot's switch, not the bridge's.

    The drive mode is the bridge's; the mode of before enable is still expected until
    the drive mode has been shown once (a path that switches modes, e.g. to GUIDED);
    anything else is the pilot's.
    """
    if custom_mode == drive_mode:
        return False
    return confirmed or custom_mode != mode_before


def diagram():
    """Return the table as Markdown: one line per row, for docs/bridge.md."""
    lines = ['| state | event | next | action | rule |', '|---|---|---|---|---|']
    for r in ROWS:
        nxt = ' or '.join(str(s) for s in r.after)
        lines.append(f'| {r.state} | {r.event} | {nxt} | {r.action} | {r.why} |')
    return '\n'.join(lines)
