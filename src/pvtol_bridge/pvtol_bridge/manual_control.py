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
PX4's MANUAL_CONTROL (69): the adapter's sticks as a pilot's, in STABILIZED or ACRO.

What PX4 (main of 2026-03-02) does with it, read in its source, and inverted here:

- decoding (``mavlink_receiver.cpp`` ``handle_message_manual_control``): x is the
  pitch stick in [-1000, 1000], positive *nose down* (the opposite of ArduPilot's PWM
  above trim), y the roll (positive right), r the yaw (positive clockwise), z the
  throttle in [0, 1000] taken as ``z / 500 - 1`` in [-1, 1]; an axis out of range
  reads 0, i.e. a z below 0 is *mid stick*, never minimum (so z is always clamped).
  With ``COM_RC_IN_MODE`` 1 (PX4 SITL's start-up) MANUAL_CONTROL is the vehicle's RC;
  0 and 4 ignore it (enable is refused).
- STABILIZED (``mc_att_control_main.cpp``): the roll and pitch sticks are a tilt
  rotation vector, full stick MPC_MAN_TILT_MAX, no dead zone and no expo; r = 0 holds
  the heading.  The throttle goes through ``throttle_curve``: with MPC_THR_CURVE 0 (the
  default) piecewise linear through (z 0, m), (500, h), (1000, MPC_THR_MAX), where m is
  0 on the ground and MPC_MANTHR_MIN (0.08) in the air (slewed at 0.05 /s) and h
  starts at MPC_THR_HOVER and then follows PX4's own hover-thrust estimate, slewed at
  0.05 /s, once that is valid (more than 1 m up for a few seconds); MPC_THR_CURVE 2
  keeps h at MPC_THR_HOVER, 1 is linear from m to MPC_THR_MAX.  It is collective
  thrust along the body z axis, not divided by cos(tilt) (no angle boost), and capped
  to 0 for COM_SPOOLUP_TIME after arming, then rising at 0.5 /s.
- ACRO (``MulticopterRateControl.cpp``): body rates, full stick MC_ACRO_R_MAX /
  MC_ACRO_P_MAX / MC_ACRO_Y_MAX, through a super-expo that is linear with the defaults
  (MC_ACRO_EXPO, MC_ACRO_SUPEXPO 0; other values refuse enable, the bridge does not
  invert them); thrust = z / 1000, no curve, no minimum, no spool cap.  r holds the
  heading here (ACRO has no heading lock).

Since h moves during a flight (PX4 SIH: 0.5 -> 0.49 within seconds of passing 1 m;
0.07 when MPC_THR_HOVER is 15 % off), a fixed curve would be wrong by up to that much
of thrust.  The bridge therefore watches what PX4 does: in STABILIZED it streams
ATTITUDE_TARGET (50 Hz), whose ``thrust`` is the curve's output for the z in force,
and solves the curve for h (``Px4Throttle``); m follows EXTENDED_SYS_STATE's landed
state as PX4's does.  The thrust the adapter asks is then sent as the z that gives it,
with the rounding error carried to the next tick.

Landing (failsafe ``land``): PX4 switches an AUTO mode to POSCTL when the sticks move
faster than COM_RC_STICK_OV (30 % of full scale a second, ``ManualControl.cpp``), so
while LAND is asked the sticks are held: the throttle as last sent, pitch and roll
brought to centre at a third of that rate.

Release: the stream stops.  PX4 then runs its own RC-loss rules: after COM_RC_LOSS_T
(0.5 s) the failsafe NAV_RCL_ACT (2, Return) with COM_FAIL_ACT_T (5 s) of Hold first
("Failsafe activated: entering Hold for 5 seconds"), then RTL (climb to RTL_RETURN_ALT,
30 m for a multicopter, fly home, land); in AUTO.LAND it only warns and keeps landing.
There is no per-channel hand-back as with ArduPilot's override.
"""

from collections import deque
import math

from pvtol_bridge import modes, rc_mapping
from pvtol_bridge.attitude import RATE
from pvtol_bridge.interface import StickPath
from pvtol_bridge.sender import mavlink, Sent

SLEW = 0.05             #: [1/s] PX4's slew of h and m (``SlewRate`` in mc_att_control)
LANDING_STICK_RATE = 0.1    #: [full scale/s] the sticks' motion while LAND is asked
FEEDBACK_TAU = 0.1      #: [s] low-pass of h solved from ATTITUDE_TARGET
FEEDBACK_LATENCY = 0.01     #: [s] from a MANUAL_CONTROL sent to the thrust PX4 reports
YAW_TAU = 0.5           #: [s] ACRO: the heading is steered back with this time constant
#: PX4's defaults, used until (or unless) the autopilot's values are read.
PX4_DEFAULTS = {'MPC_THR_HOVER': 0.5, 'MPC_THR_CURVE': 0, 'MPC_MANTHR_MIN': 0.08,
                'MPC_THR_MAX': 1.0, 'COM_SPOOLUP_TIME': 1.0, 'MC_ACRO_R_MAX': 100.0,
                'MC_ACRO_P_MAX': 100.0, 'MC_ACRO_Y_MAX': 100.0, 'MC_ACRO_EXPO': 0.0,
                'MC_ACRO_SUPEXPO': 0.0, 'COM_RC_IN_MODE': 1, 'COM_RC_STICK_OV': 30.0}


def _clamp(value, low, high):
    return low if value < low else high if value > high else value


def _read(read, name):
    value = read.get(name)
    return PX4_DEFAULTS[name] if value is None or not math.isfinite(value) else value


class Px4Throttle:
    """
    PX4's throttle curve in the mode the bridge drives, with h and m tracked.

    ``thrust(z)`` is what PX4 makes of a throttle z in [0, 1000]; ``stick(thrust)`` its
    inverse (a float z; 0 below the curve's minimum).  In STABILIZED ``observe`` takes
    the thrust PX4 reported for the z in force and moves h to the value that explains it.
    """

    def __init__(self, read, rate_mode, on_ground=True):
        self.rate_mode = rate_mode
        self.curve = int(round(_read(read, 'MPC_THR_CURVE')))
        self.maximum = _clamp(_read(read, 'MPC_THR_MAX'), 0.1, 1.0)
        self.minimum_air = _clamp(_read(read, 'MPC_MANTHR_MIN'), 0.0, 0.5)
        self.hover_param = _clamp(_read(read, 'MPC_THR_HOVER'), 0.05, 0.9)
        self.hover = self.hover_param       #: h: the thrust at mid stick (z 500)
        self.minimum = 0.0 if on_ground else self.minimum_air   #: m: at z 0
        self.landed = on_ground
        self.observed = 0                   #: ATTITUDE_TARGET samples that moved h
        self._t = None

    def advance(self, now):
        """Slew m toward its target (0 landed, MPC_MANTHR_MIN in the air) as PX4 does."""
        if self._t is not None and now > self._t:
            target = 0.0 if self.landed else self.minimum_air
            step = SLEW * (now - self._t)
            self.minimum += _clamp(target - self.minimum, -step, step)
        self._t = now

    def _centre(self):
        return self.hover_param if self.curve == 2 else self.hover

    def thrust(self, z):
        """Return the collective thrust [0, 1] PX4 makes of throttle ``z`` (no spool cap)."""
        z = _clamp(z, 0.0, 1000.0)
        if self.rate_mode:
            return z / 1000.0
        m, top = self.minimum, self.maximum
        if self.curve == 1:
            return m + z / 1000.0 * (top - m)
        h = self._centre()
        return m + z / 500.0 * (h - m) if z <= 500.0 else h + (z - 500.0) / 500.0 * (top - h)

    def stick(self, thrust):
        """Return the z in [0, 1000] whose thrust is ``thrust`` (non-finite: ValueError)."""
        if not math.isfinite(thrust):
            raise ValueError(f'non-finite thrust {thrust!r}')
        if self.rate_mode:
            return _clamp(1000.0 * thrust, 0.0, 1000.0)
        m, top = self.minimum, self.maximum
        if self.curve == 1:
            return _clamp(1000.0 * (thrust - m) / max(top - m, 1e-3), 0.0, 1000.0)
        h = self._centre()
        if thrust <= h:
            z = 500.0 * (thrust - m) / max(h - m, 1e-3)
        else:
            z = 500.0 + 500.0 * (thrust - h) / max(top - h, 1e-3)
        return _clamp(z, 0.0, 1000.0)

    def observe(self, dt, z, thrust):
        """
        Take PX4's reported ``thrust`` for throttle ``z``: solve the curve for h.

        Only with MPC_THR_CURVE 0 (the others have a fixed h) and where the curve is
        well conditioned (z 250..900); h is low-passed (``FEEDBACK_TAU``) and bounded as
        PX4 bounds its estimate (0.05..0.9).
        """
        if self.rate_mode or self.curve not in (0,) or not 250.0 <= z <= 900.0 \
                or not math.isfinite(thrust):
            return
        m, top = self.minimum, self.maximum
        if z <= 500.0:
            h = m + (thrust - m) * 500.0 / z
        else:
            s = (z - 500.0) / 500.0
            h = (thrust - s * top) / (1.0 - s)
        if not math.isfinite(h):
            return
        h = _clamp(h, 0.05, 0.9)
        self.hover += (h - self.hover) * (1.0 - math.exp(-max(dt, 0.0) / FEEDBACK_TAU))
        self.observed += 1


def manual_control(sender, x, y, z, r):
    """Send one MANUAL_CONTROL to the locked vehicle (axes clamped to PX4's ranges)."""
    x, y = (int(_clamp(round(v), -1000, 1000)) for v in (x, y))
    z, r = int(_clamp(round(z), 0, 1000)), int(_clamp(round(r), -1000, 1000))
    sender.send(mavlink.MAVLink_manual_control_message(sender.target[0], x, y, z, r, 0))
    return x, y, z, r


class ManualControl(StickPath):
    """MANUAL_CONTROL in the pilot's STABILIZED or ACRO (see the module docstring)."""

    kind = 'manual'
    #: what the bridge asks PX4 to stream for this path: (message id, name, rate [Hz])
    streams = ((mavlink.MAVLINK_MSG_ID_ATTITUDE_TARGET, 'ATTITUDE_TARGET', 50.0),)
    #: the messages it watches (``observe``)
    observes = ('ATTITUDE_TARGET', 'EXTENDED_SYS_STATE')

    def __init__(self, profile, sender, vehicle, rate_hz):
        super().__init__(profile, sender, vehicle, rate_hz)
        self.throttle = Px4Throttle({}, rate_mode=False)
        self._read = {}
        self._started = None
        self._residual = 0.0
        self._last = (0, 0, 0, 0)           #: the last x, y, z, r sent
        self._sent = deque(maxlen=40)       #: (time, z) of the last ticks
        self._landed = True                 #: PX4's landed state (EXTENDED_SYS_STATE)

    @property
    def curve(self):
        """Return a linear curve: the adapter's throttle is the thrust, turned into z here."""
        m = self.vehicle.config.mapping
        return rc_mapping.RcMapping(m.throttle, m.pitch, m.roll, m.hover_throttle, 'linear')

    def refusal(self, custom_mode, read):
        """Enable needs MANUAL_CONTROL to be PX4's RC and ACRO's rates to be linear."""
        why = super().refusal(custom_mode, read)
        if why:
            return why
        rc_in = int(round(_read(read, 'COM_RC_IN_MODE')))
        if rc_in in (0, 4):
            return (f'COM_RC_IN_MODE is {rc_in}: PX4 ignores MANUAL_CONTROL (set 1, MAVLink '
                    'only, as PX4 SITL does, or 2/3 with a radio)')
        if modes.stick_meaning(self.profile, custom_mode) == RATE:
            expo = (_read(read, 'MC_ACRO_EXPO'), _read(read, 'MC_ACRO_SUPEXPO'))
            if any(v != 0.0 for v in expo):
                return (f'MC_ACRO_EXPO {expo[0]:g} and MC_ACRO_SUPEXPO {expo[1]:g}: the '
                        "bridge inverts only ACRO's linear rates (set both to 0)")
        return ''

    def start(self, now, custom_mode, read):
        """Drive in the pilot's mode: PX4's curve of that mode, h from MPC_THR_HOVER."""
        mapping = super().start(now, custom_mode, read)
        self._read = dict(read)
        rate_mode = modes.stick_meaning(self.profile, custom_mode) == RATE
        self.throttle = Px4Throttle(read, rate_mode, self._landed)
        self._started = now
        self._residual = 0.0
        self._sent.clear()
        return mapping

    def observe(self, msg, now):
        """Follow PX4's landed state (m) and, in STABILIZED, the thrust it reports (h)."""
        kind = msg.get_type()
        throttle = self.throttle
        if kind == 'EXTENDED_SYS_STATE':
            self._landed = msg.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND
            throttle.landed = self._landed
            return
        if self._started is None or throttle.rate_mode or not self._sent:
            return
        spool = _read(self._read, 'COM_SPOOLUP_TIME') + 1.0 / 0.5 + 0.5
        if now - self._started < spool:     # PX4 caps the thrust while it spools up
            return
        offset = self.vehicle.telemetry.boot_clock.offset
        sample = msg.time_boot_ms / 1000.0 + offset if offset is not None else now
        z = self._z_at(sample - FEEDBACK_LATENCY)
        if z is None:
            return
        throttle.observe(self.dt, z, msg.thrust)

    def begin_release(self, mode_back):
        """Stop reading PX4's thrust: out of STABILIZED it is no longer the curve's."""
        self._started = None

    def _z_at(self, t):
        """Return the z in force at ``t`` if it had been steady (20 units) a tick before."""
        before = [(ts, z) for ts, z in self._sent if ts <= t]
        if len(before) < 2 or t - before[-1][0] > 2.0 * self.dt:
            return None
        if abs(before[-1][1] - before[-2][1]) > 20.0:
            return None
        return before[-1][1]

    def encode(self, now, sticks, reason):
        """
        Send the sticks as MANUAL_CONTROL: z for the thrust asked, x nose down, r holding.

        ``sticks.throttle`` is the thrust (the curve is linear, see ``curve``); y is 0
        without the out-of-plane hold.
        """
        self.throttle.advance(now)
        if sticks.throttle <= 0.0:
            z, self._residual = 0, 0.0
        else:
            exact = self.throttle.stick(sticks.throttle) + self._residual
            z = int(_clamp(round(exact), 0, 1000))
            self._residual = _clamp(exact - z, -1.0, 1.0)
        x = -1000.0 * _clamp(sticks.pitch, -1.0, 1.0)
        y = 1000.0 * _clamp(sticks.roll, -1.0, 1.0) if self.vehicle.config.cross.enabled else 0
        r = self._yaw_stick() if self.throttle.rate_mode and self.drive_mode is not None else 0
        self._last = manual_control(self.sender, x, y, z, r)
        self._sent.append((now, float(self._last[2])))
        return Sent('manual', self._last, reason)

    def _yaw_stick(self):
        """ACRO: the yaw stick that holds the heading of enable (MC_ACRO_Y_MAX at full)."""
        tel = self.vehicle.telemetry
        if tel.attitude is None or tel.yaw0 is None:
            return 0
        rate = math.remainder(tel.yaw0 - tel.attitude.yaw, 2.0 * math.pi) / YAW_TAU
        return 1000.0 * rate / math.radians(_read(self._read, 'MC_ACRO_Y_MAX'))

    def hold_level(self, now):
        """
        While LAND is asked: the throttle as last sent, pitch and roll slowly to centre.

        PX4 takes moving sticks in an AUTO mode as the pilot taking over (POSCTL), so
        nothing moves faster than ``LANDING_STICK_RATE`` (COM_RC_STICK_OV is 0.3).
        """
        x, y, z, _ = self._last
        step = 1000.0 * LANDING_STICK_RATE * self.dt
        x, y = (v - _clamp(v, -step, step) for v in (x, y))
        self._last = manual_control(self.sender, x, y, z, 0)
        return Sent('manual', self._last, 'landing: LAND requested, sticks held')

    def release(self, custom_mode):
        """Send nothing: PX4's release is the stream stopping (see the module docstring)."""
        return Sent('none', (), 'released (MANUAL_CONTROL stopped)')

    def status(self):
        """Return the curve PX4 is taken to fly: h, m and how many reports moved h."""
        t = self.throttle
        return {'px4_throttle_hover': t.hover, 'px4_throttle_minimum': t.minimum,
                'px4_thrust_reports': t.observed}
