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
The vehicle adapter: what makes a real autopilot present the paper's model (2).

The controller stays the paper's and assumes u1 = thrust / weight and u2 = the pitch
angular acceleration.  One ``VehicleAdapter`` holds the pieces that make that true on
a real vehicle, each its own pure module:

- ``telemetry``: the plane's pose and imu from ATTITUDE and LOCAL_POSITION_NED, with
  the trim and the drag model (2) has no term for;
- ``hover``: the hover-thrust estimate, so u1 = 1 means hover, told lift-off and the
  ground by a downward range sensor where there is one (``ground``);
- ``attitude``: the attitude-loop inversion, so the pitch acceleration follows u2;
- ``crossaxis``: the out-of-plane hold (outside the paper);
- ``wind``: the steady horizontal force of the wind (and trim), cancelled with tilt
  along the plane and across it (outside the paper).

Just after lift-off, and when the bridge is enabled in the air (a safety pilot's
start), the hover estimate stops the climb before u1 is passed on (``hover``); the
motion along the plane is stopped the same way: until the climb is stopped and the
vehicle moves along the plane slower than ``ARREST_SPEED``, the reference pitch is
steered to the tilt that brakes it, atan(-``ARREST_GAIN`` vx / g), and the
controller's u2 waits (its slow law would take tens of seconds to stop a vehicle
the wind carried at 1 m/s).

It turns one command (u1, u2) into what the autopilot is asked, in the autopilot's
terms: sticks (``sticks``: throttle through the autopilot's curve, pitch and roll)
for the RC override and MANUAL_CONTROL paths, or setpoints (``setpoints``: roll and
pitch angles or rates, throttle output) for attitude targets.  How that reaches the
autopilot is the command path's (``rc_override``, ``manual_control``,
``attitude_target``).  Pure: time is an argument.
"""

from dataclasses import dataclass, replace
import math

from pvtol_bridge import rc_mapping
from pvtol_bridge.attitude import ANGLE, AxisModel, bounded, DIRECT, hold_stick, hold_target
from pvtol_bridge.attitude import PitchAdapter, RATE
from pvtol_bridge.crossaxis import CrossAxisConfig, CrossAxisHold
from pvtol_bridge.ground import RangeHeight
from pvtol_bridge.hover import GRAVITY, HoverConfig, HoverEstimator
from pvtol_bridge.telemetry import PlaneTelemetry
from pvtol_bridge.wind import WindConfig, WindEstimator


@dataclass(frozen=True)
class AdapterConfig:
    """The vehicle adapter's settings: RC mapping, attitude models, hover, out-of-plane."""

    mapping: rc_mapping.RcMapping
    pitch_mapping: str
    angle: AxisModel
    rate: AxisModel
    direct: AxisModel
    angle_boost: bool
    hover_pitch: float
    hover_roll: float
    horizontal_drag: float
    hover: HoverConfig
    cross: CrossAxisConfig
    wind: WindConfig
    velocity_window: float = 0.0
    ground_range: bool = True
    pitch_rate_cutoff: float = 0.0     #: [Hz] the pitch rate's low-pass; 0: none

    @classmethod
    def from_params(cls, p):
        """Build from validated bridge parameters; ValueError/ParamError says what is wrong."""
        common = {'limit': p['pitch_limit'], 'sync_time': p['pitch_sync_time'],
                  'angle_max': p['angle_max'], 'rate_max': p['rate_max'],
                  'expo': p['rate_expo'], 'k_level': p['level_gain'],
                  'accel_max': p['pitch_accel_max'], 'trim': p['hover_pitch']}
        drag = p['horizontal_drag'] if p['drag_compensation'] else 0.0
        return cls(
            rc_mapping.RcMapping.from_params(p), p['pitch_mapping'],
            AxisModel(ANGLE, lead1=p['angle_lead1'], lead2=p['angle_lead2'], **common),
            AxisModel(RATE, lead1=p['rate_lead'], lead2=0.0, **common),
            AxisModel(DIRECT, **common),
            p['angle_boost'], p['hover_pitch'], p['hover_roll'], drag,
            HoverConfig(enabled=p['hover_estimation'], bound=p['hover_range'],
                        search_start=p['hover_search_start'],
                        search_rate=p['hover_search_rate'], drift=p['hover_drift'],
                        thrust_delay=p['thrust_delay'], vertical_drag=p['vertical_drag'],
                        drag_compensation=p['drag_compensation']),
            CrossAxisConfig(enabled=p['out_of_plane_hold'], kp=p['out_of_plane_kp'],
                            kd=p['out_of_plane_kd'], max_angle=p['out_of_plane_max_angle']),
            WindConfig(enabled=p['wind_estimation'], drag=drag, quadratic=p['quadratic_drag'],
                       drift=p['wind_drift'], tilt_limit=p['wind_tilt_limit'] * p['angle_max']),
            p['velocity_window'], p['ground_range'], p['pitch_rate_cutoff_hz'])

    def model(self, mapping):
        """Return the pitch AxisModel of ``mapping`` (angle, rate or direct)."""
        return {ANGLE: self.angle, RATE: self.rate, DIRECT: self.direct}[mapping]

    def roll_model(self, mapping):
        """Return the roll AxisModel of ``mapping``: the pitch's, the hover roll its trim."""
        return replace(self.model(mapping), trim=self.hover_roll)


ARREST_GAIN = 1.0                       #: [1/s] braking along the plane after lift-off
ARREST_SPEED = 0.1                      #: [m/s] below this the controller's u2 takes over
ARREST_MAX = 10.0                       #: [s] the longest the arrest along the plane lasts
ARREST_TILT = math.radians(10.0)        #: the largest braking tilt
ARREST_OMEGA = 4.0                      #: [rad/s] the reference is steered to it this fast


def _or_nan(value):
    return math.nan if value is None else value


def _clamp(value, low=-1.0, high=1.0):
    return max(low, min(high, value))


class VehicleAdapter:
    """
    The adapter's state while the bridge drives; see the module docstring.

    ``no_trainer``: the setpoints go to a mode without ACRO's trainer (attitude
    targets in GUIDED_NOGPS / OFFBOARD), so the ``rate`` model's levelling is 0.
    """

    def __init__(self, config, no_trainer=False):
        self.config = config
        self.no_trainer = no_trainer
        self.telemetry = PlaneTelemetry(config.hover_pitch, config.horizontal_drag,
                                        config.velocity_window,
                                        rate_cutoff=config.pitch_rate_cutoff)
        self.hover = HoverEstimator(config.hover, config.mapping.hover_throttle)
        self.ground = RangeHeight()
        self.pitch = PitchAdapter(config.angle)
        self.cross = CrossAxisHold(config.cross)
        self.wind = WindEstimator(config.wind)
        self.mapping = None         #: angle, rate or direct while driving
        self.probe_input = None     #: a core.ProbeInput while ``calibrate`` flies a test
        self.arresting = False      #: braking the motion along the plane (see the docstring)
        self._arrest_since = None
        self._compensated_at = None
        self._lag = [(0.0, 0.0), (0.0, 0.0)]

    def configure(self, config):
        """Take new settings (a parameter change, or the autopilot's values read)."""
        self.config = config
        self.telemetry.configure(config.hover_pitch, config.horizontal_drag,
                                 config.velocity_window, config.pitch_rate_cutoff)
        self.hover.config = config.hover
        self.cross.config = config.cross
        self.wind.configure(config.wind)
        if self.mapping is not None:
            self.pitch.model = self.axis_model(self.mapping)

    def axis_model(self, mapping, roll=False):
        """Return the AxisModel of ``mapping`` (no trainer's levelling where there is none)."""
        cfg = self.config
        model = cfg.roll_model(mapping) if roll else cfg.model(mapping)
        if self.no_trainer and mapping == RATE:
            model = replace(model, k_level=0.0)
        return model

    # --------------------------------------------------------------- driving

    def start(self, now, mapping, seed, on_ground):
        """Start driving with ``mapping``: hold the heading, reset the references."""
        tel = self.telemetry
        tel.hold_heading()
        self.mapping = mapping
        self.pitch.model = self.axis_model(mapping)
        self.pitch.reset(tel.plane_pitch(), tel.plane_pitch_rate())
        self.cross.reset(tel.cross()[0])
        pos = tel.position
        if on_ground:
            self.ground.level(now, tel.cos_tilt())
        self.hover.start(now, seed, on_ground, -pos.down, -pos.v_down)
        self.wind.start(now, tel.velocity(), self._tilts())
        self._compensate(now, follow=True)
        self.arresting, self._arrest_since = False, None

    def stop(self):
        """Stop driving (a failsafe): the estimates stop, no probe input survives."""
        self.hover.stop()
        self.wind.stop()
        self._compensate(None, follow=True)
        self.mapping = None
        self.probe_input = None

    def _tilts(self):
        tel = self.telemetry
        return tel.tilt_along(), tel.tilt_across(self.config.hover_roll)

    def _compensate(self, now, follow=False):
        """
        Hand the wind's force the bounded tilt cancels to the telemetry (``force``).

        It goes to the setpoints at once (a gust is stopped only if it is met at once);
        ``force_seen``, what the controller's pitch has taken off, follows it through
        the calibrated attitude loop, as the vehicle leans.  ``follow``: at once (a start
        from a vehicle already leaning, or the end).
        """
        tel = self.telemetry
        tel.force = (self.wind.compensated(0), self.wind.compensated(1))
        last, self._compensated_at = self._compensated_at, now
        if follow:
            tel.force_seen, tel.force_seen_rate = tel.force, (0.0, 0.0)
            self._lag = [tel.force, tel.force]
            return
        if last is None or now is None or now <= last:
            return
        # the calibrated loop 1 / ((tau1 s + 1)(tau2 s + 1)), lead1 = tau1 + tau2 and
        # lead2 = tau1 tau2 (attitude: ``angle``; the rate model's lag is lead1 alone)
        m = self.pitch.model
        disc = max(m.lead1 * m.lead1 - 4.0 * m.lead2, 0.0)
        taus = (max(0.5 * (m.lead1 + math.sqrt(disc)), 0.02),
                max(0.5 * (m.lead1 - math.sqrt(disc)), 0.01))
        value = tel.force
        for i, tau in enumerate(taus):
            k = 1.0 - math.exp(-(now - last) / tau)
            self._lag[i] = tuple(s + (f - s) * k for s, f in zip(self._lag[i], value))
            value = self._lag[i]
        tel.force_seen = value
        tel.force_seen_rate = tuple((a - b) / taus[1] for a, b in zip(*self._lag))

    def measure(self, now, pose):
        """Let the hover and wind estimates learn from a PoseSample taken while driving."""
        tel = self.telemetry
        cos_tilt = tel.cos_tilt()
        height = self.ground.height(now, cos_tilt) if self.config.ground_range else None
        self.hover.measure(now, pose.z, pose.vz, math.acos(_clamp(cos_tilt)), height)
        # the wind is learnt on the ground too: there the vehicle stands still and level,
        # which teaches little, but in the ground zone before lift-off it drifts free
        self.wind.measure(now, tel.velocity(), self._tilts())
        self._compensate(now)
        self._arrest_step(now)

    def _arrest_step(self, now):
        """Start the arrest along the plane with the hover's; end it once the motion stopped."""
        if self.hover.arresting and self._arrest_since is None:
            self.arresting, self._arrest_since = True, now
        if self.arresting and not self.hover.arresting \
                and (abs(self.telemetry.velocity()[0]) < ARREST_SPEED
                     or now - self._arrest_since > ARREST_MAX):
            self.arresting = False

    def _u2(self, u2):
        """Return the controller's u2, or while arresting the u2 that brakes (see docstring)."""
        if not self.arresting:
            return u2
        vx = self.telemetry.velocity()[0]
        target = max(-ARREST_TILT, min(ARREST_TILT, math.atan(-ARREST_GAIN * vx / GRAVITY)))
        w = ARREST_OMEGA               # critically damped
        return w * w * (target - self.pitch.theta) - 2.0 * w * self.pitch.rate

    def _cross_angle(self, airborne):
        """Return the out-of-plane hold's roll [rad, autopilot sign], or None (off, ground)."""
        y, vy = self.telemetry.cross()
        if not airborne:        # the hold's target stays where the bridge was enabled:
            return None         # a take-off in wind drifts before lift-off, and comes back
        if not self.config.cross.enabled:
            return None
        hold = self.cross.step(y, vy)
        return math.atan(math.tan(hold) + math.tan(self.wind.tilt(1)))

    def thrust_output(self, now, u1, boost):
        """
        Return the throttle output [0, 1] that gives the vertical thrust of model (2).

        u1 = 1 is the hover estimate's throttle (with the climb drag's term).  Model (2)
        tilts u1 by the pitch the controller sees, so its vertical thrust is
        u1 cos(plane_pitch); the vehicle leans further (the drag and the wind the
        bridge cancels, the out-of-plane hold's roll: 6 degrees in 3 m/s of wind, whose
        0.6 % of thrust would leave the paper's soft altitude law 1.5 m low), so the
        thrust is scaled by cos(plane_pitch) / cos(tilt) to give that vertical thrust.
        ``boost``: the autopilot divides the output by cos(tilt) itself.
        """
        tel = self.telemetry
        thrust = self.hover.thrust(now, u1, -tel.position.v_down)
        test = self.probe_input
        if test is not None and test.thrust_scale is not None:
            thrust *= test.thrust_scale
        cos_tilt = tel.cos_tilt()
        vertical = thrust * math.cos(tel.plane_pitch()) * self.hover.hover(now)
        out = vertical if boost else vertical / max(cos_tilt, 0.5)
        out = min(max(out, 0.0), 1.0)
        self.hover.command(now, out if boost else out * cos_tilt)
        return out

    def sticks(self, now, dt, u1, u2, curve, boost):
        """
        Return the rc_mapping.Sticks for u1, u2 held over the next ``dt`` s.

        The pitch stick of the loop inversion (a step test's stick instead while
        ``calibrate`` injects one; centred while the ground holds the vehicle), the
        roll stick of the out-of-plane hold, the throttle stick through ``curve``.
        """
        tel = self.telemetry
        airborne = self.hover.airborne
        test = self.probe_input
        if test is not None and test.pitch_stick is not None:
            pitch = _clamp(test.pitch_stick)
            self.pitch.reset(tel.plane_pitch(), tel.plane_pitch_rate())
        elif airborne:
            pitch = self.pitch.step(dt, self._u2(u2), tel.plane_pitch(),
                                    *tel.tilt_offset(self.pitch.theta))
        else:
            pitch = self.pitch.hold(tel.plane_pitch(), tel.plane_pitch_rate())
        angle = self._cross_angle(airborne)
        roll = 0.0
        if angle is not None and self.mapping != DIRECT:
            roll = hold_stick(self.axis_model(self.mapping, roll=True), angle,
                              tel.attitude.roll)
        out = self.thrust_output(now, u1, boost)
        return rc_mapping.Sticks(rc_mapping.throttle_for_output(curve, out), pitch,
                                 _clamp(roll))

    def setpoints(self, now, dt, u1, u2, boost):
        """
        Return (roll, pitch, throttle output) for u1, u2 held over the next ``dt`` s.

        Angles [rad] (``angle``) or body rates [rad/s] (``rate``), autopilot sign,
        each within what full stick would ask (``attitude.bounded``); level while the
        ground holds the vehicle.
        """
        tel = self.telemetry
        airborne = self.hover.airborne
        if airborne:
            pitch = self.pitch.target(dt, self._u2(u2), tel.plane_pitch(),
                                      *tel.tilt_offset(self.pitch.theta))
        else:
            self.pitch.hold(tel.plane_pitch(), tel.plane_pitch_rate())
            pitch = 0.0
        angle = self._cross_angle(airborne)
        roll_model = self.axis_model(self.mapping, roll=True)
        roll = 0.0
        if airborne:
            roll = hold_target(roll_model, 0.0 if angle is None else angle,
                               tel.attitude.roll)
        out = self.thrust_output(now, u1, boost)
        return bounded(roll_model, roll), bounded(self.pitch.model, pitch), out

    def hover_output(self, now):
        """Return the throttle output taken to hover now (the LAND hold's)."""
        return self.hover.hover(now)

    def status(self, now):
        """Return the adapter's state for /diagnostics."""
        status = {'arrest': self.arresting, 'pitch_reference': self.pitch.theta,
                  'pitch_reference_limited': self.pitch.limited,
                  'out_of_plane_roll': self.cross.angle,
                  'ground_range': _or_nan(self.ground.fresh(now))}   # [m] the range sensor
        status.update(self.hover.status(now))
        status.update(self.wind.status())
        return status
