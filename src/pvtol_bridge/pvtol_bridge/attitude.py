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
The attitude-loop inversion: make the autopilot's pitch axis behave as theta'' = u2.

Model (2) takes u2 as the pitch angular acceleration.  No ArduCopter mode gives that:
in STABILIZE the pitch stick is a lean-angle setpoint (full stick = ANGLE_MAX) behind
an attitude loop with lag (input shaping ATC_INPUT_TC, then the angle and rate loops);
in ACRO it is a body-rate setpoint (full stick = ACRO_RP_RATE through ACRO_RP_EXPO)
whose attitude target the trainer (ACRO_TRAINER, default on) pulls back to level at
ACRO_BAL_PITCH per second.  The bridge therefore keeps a *reference* pitch and rate,

    theta_r'' = u2,

integrated exactly over each tick (u2 is held, as the controller assumes), and sends
the setpoint that makes the calibrated loop follow the reference:

- ``angle`` (STABILIZE, PX4 STABILIZED): the loop is taken as
  theta / theta_sp = 1 / ((tau1 s + 1)(tau2 s + 1)), so the setpoint is its inverse
  applied to the reference, ``theta_sp = theta_r + lead1 theta_r' + lead2 u2`` with
  lead1 = tau1 + tau2 and lead2 = tau1 tau2;
- ``rate`` (ACRO): the target attitude integrates the stick rate minus the trainer's
  levelling, theta_t' = w - k_level theta_t, and the vehicle follows the target with
  lag ``lead1``; so ``w = theta_r' + lead1 u2 + k_level (theta_r + lead1 theta_r')``.
  ``k_level`` is ACRO_BAL_PITCH with the trainer on, 0 with ACRO_TRAINER = 0;
- ``direct``: the paper's mapping (stick proportional to u2, full stick =
  ``accel_max``), for a vehicle whose stick drives the motor mixer (the paper's).

The reference is the vehicle's pitch as the controller should see it.  It starts at
the measured pitch and rate; follows the measurement while the ground holds the
vehicle (``hold``: centred stick until lift-off); never runs more than ``max_lead``
ahead of the measured pitch, so a vehicle that does not follow, for whatever reason,
cannot wind it up (in flight it is a fraction of a degree ahead); is bounded
(``limit``: the reference stops there and its rate is zeroed); and drifts back to the
measured pitch with time constant ``sync_time`` (0: never).  The setpoint is
evaluated in the middle of the tick it holds for.  ``pvtol_bridge.calibrate`` fits
lead1, lead2 and the rate lead from step tests on the vehicle.

Signs: everything here is ROS (pitch nose-down positive) and the pitch is the tilt of
the thrust: the autopilot's pitch less ``trim``, the pitch it reports while its
thrust points straight up (a calibrated few tenths of a degree on SITL, often a
degree on a real airframe: with the paper's gains 1 degree of it would hold the
vehicle 1 m off its setpoint).  The sticks come out in the autopilot's sign (positive
= PWM above trim = nose up).
Pure: numbers in, numbers out.
"""

from dataclasses import dataclass
import math

ANGLE, RATE, DIRECT = 'angle', 'rate', 'direct'
MAPPINGS = (ANGLE, RATE, DIRECT)


@dataclass(frozen=True)
class AxisModel:
    """The calibrated model of one attitude axis (see the module docstring)."""

    mapping: str = ANGLE
    angle_max: float = math.radians(30.0)   #: full stick in ``angle`` (ANGLE_MAX) [rad]
    rate_max: float = math.radians(360.0)   #: full stick in ``rate`` (ACRO_RP_RATE) [rad/s]
    expo: float = 0.3                       #: ACRO_RP_EXPO
    k_level: float = 1.0                    #: ACRO trainer levelling (ACRO_BAL_PITCH) [1/s]
    lead1: float = 0.2                      #: [s]
    lead2: float = 0.01                     #: [s^2]
    accel_max: float = 1.0                  #: full stick in ``direct`` [rad/s^2]
    limit: float = math.radians(20.0)       #: bound of the reference pitch [rad]
    rate_limit: float = math.radians(60.0)  #: bound of the reference rate [rad/s]
    sync_time: float = 2.0                  #: [s] reference -> measured; 0: never
    max_lead: float = math.radians(3.0)     #: the reference stays this close to the measured
    trim: float = 0.0                       #: autopilot angle at which thrust is vertical

    def __post_init__(self):
        """Refuse a model that cannot be inverted, with the reason."""
        if self.mapping not in MAPPINGS:
            raise ValueError(f'pitch mapping {self.mapping!r} not in {MAPPINGS}')
        for name in ('angle_max', 'rate_max', 'accel_max', 'limit', 'rate_limit', 'max_lead'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f'{name} must be positive and finite, got {value!r}')
        for name in ('lead1', 'lead2', 'k_level', 'sync_time'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f'{name} must be finite and not negative, got {value!r}')
        if not (math.isfinite(self.trim) and abs(self.trim) < math.radians(15.0)):
            raise ValueError(f'trim {self.trim!r} must be finite and within 15 degrees')
        if not -0.5 <= self.expo < 0.95:
            raise ValueError(f'expo {self.expo} must be in [-0.5, 0.95) (ACRO_RP_EXPO)')
        if self.mapping == ANGLE and self.limit >= self.angle_max:
            raise ValueError(f'the reference limit ({math.degrees(self.limit):.1f} deg) must '
                             f'be below ANGLE_MAX ({math.degrees(self.angle_max):.1f} deg)')


def input_expo(x, expo):
    """Return ArduPilot's ``input_expo`` (AP_Math/control.cpp) of a stick: the rate fraction."""
    x = max(-1.0, min(1.0, x))
    if expo < 0.95:
        return (1.0 - expo) * x / (1.0 - expo * abs(x))
    return x


def inverse_expo(y, expo):
    """Return the stick in [-1, 1] whose ``input_expo`` is ``y`` (clamped)."""
    y = max(-1.0, min(1.0, y))
    if expo < 0.95:
        return y / ((1.0 - expo) + expo * abs(y))
    return y


class PitchAdapter:
    """The reference pitch theta_r'' = u2 and the setpoint that makes the vehicle follow it."""

    def __init__(self, model=None):
        self.model = model or AxisModel()
        self.theta = 0.0        #: reference pitch [rad, ROS]
        self.rate = 0.0         #: reference pitch rate [rad/s, ROS]
        self.limited = False    #: the reference is held at its bound
        self.setpoint = 0.0     #: last angle [rad] or rate [rad/s] setpoint (ROS sign)

    def reset(self, theta, rate=0.0):
        """Start the reference at the measured pitch ``theta`` and ``rate``."""
        m = self.model
        self.theta = max(-m.limit, min(m.limit, theta)) if math.isfinite(theta) else 0.0
        self.rate = max(-m.rate_limit, min(m.rate_limit, rate)) if math.isfinite(rate) else 0.0
        self.limited = False

    def hold(self, theta, rate=0.0):
        """
        Return the centred stick and follow the measurement (the ground holds the vehicle).

        On the ground the vehicle cannot turn, so integrating u2 there would wind the
        reference up and tip the vehicle at lift-off; the reference stays at the
        measured pitch and the autopilot is asked for level until the bridge lifts off.
        """
        self.reset(theta, rate)
        self.setpoint = 0.0
        return 0.0

    def target(self, dt, u2, measured_theta, offset=0.0, offset_rate=0.0):
        """
        Return the autopilot's setpoint for u2 held over the next ``dt`` s.

        An angle [rad] (``angle``) or a body rate [rad/s] (``rate``), autopilot sign
        (nose up positive), trim included: what an attitude target carries, and what
        the stick encodes (``stick``).  ``measured_theta`` [rad, ROS] pulls the
        reference back (``sync_time``).  ``offset``, ``offset_rate``: what the vehicle
        must tilt beyond the reference, and how fast that changes (the tilt that holds
        the drag of its motion, so the reference is the tilt model (2) sees).
        Non-finite input raises ValueError: it must never reach an actuator.  The
        ``direct`` mapping has no setpoint meaning: ValueError.
        """
        if not (math.isfinite(dt) and dt > 0.0 and math.isfinite(u2)
                and math.isfinite(measured_theta) and math.isfinite(offset)
                and math.isfinite(offset_rate)):
            raise ValueError(f'non-finite or bad input: dt={dt!r} u2={u2!r} '
                             f'theta={measured_theta!r} offset={offset!r}')
        m = self.model
        if m.mapping == DIRECT:
            raise ValueError('the direct mapping has no angle or rate setpoint')
        h = 0.5 * dt
        theta_mid = self.theta + self.rate * h + 0.5 * u2 * h * h + offset + offset_rate * h
        rate_mid = self.rate + u2 * h + offset_rate
        if m.mapping == ANGLE:
            sp = theta_mid + m.lead1 * rate_mid + m.lead2 * u2
            out = m.trim - sp
        else:
            sp = rate_mid + m.lead1 * u2 + m.k_level * (theta_mid + m.lead1 * rate_mid)
            out = m.k_level * m.trim - sp
        self.setpoint = sp
        self._advance(dt, u2, measured_theta)
        return out

    def step(self, dt, u2, measured_theta, offset=0.0, offset_rate=0.0):
        """
        Return the stick in [-1, 1] (autopilot sign) for u2 held over the next ``dt`` s.

        The ``target`` through the stick's meaning (``stick``); ``direct``: the paper's
        stick = -u2 / ``accel_max``.  Non-finite input raises ValueError.
        """
        m = self.model
        if m.mapping == DIRECT:
            if not math.isfinite(u2):
                raise ValueError(f'non-finite or bad input: u2={u2!r}')
            self.setpoint = u2
            return max(-1.0, min(1.0, -u2 / m.accel_max))
        return stick(m, self.target(dt, u2, measured_theta, offset, offset_rate))

    def _advance(self, dt, u2, measured):
        m = self.model
        theta = self.theta + self.rate * dt + 0.5 * u2 * dt * dt
        rate = self.rate + u2 * dt
        if m.sync_time > 0.0:
            theta += (measured - theta) * min(1.0, dt / m.sync_time)
        ahead = theta - measured
        if abs(ahead) > m.max_lead:     # the vehicle does not follow: do not wind up
            theta = measured + math.copysign(m.max_lead, ahead)
            if rate * ahead > 0.0:
                rate = 0.0
        rate = max(-m.rate_limit, min(m.rate_limit, rate))
        self.limited = abs(theta) >= m.limit
        if self.limited:
            theta = math.copysign(m.limit, theta)
            if rate * theta > 0.0:
                rate = 0.0
        self.theta, self.rate = theta, rate


def bounded(model, value):
    """
    Return a setpoint within what full stick would ask: +-``angle_max`` or +-``rate_max``.

    The attitude-target path has no stick to saturate, so this is its bound: a setpoint
    the RC path could not send is not sent either, whatever u2 came in.
    """
    if model.mapping == ANGLE:
        return max(-model.angle_max, min(model.angle_max, value))
    if model.mapping == RATE:
        return max(-model.rate_max, min(model.rate_max, value))
    raise ValueError(f'no angle or rate setpoint in the {model.mapping!r} mapping')


def stick(model, value):
    """
    Return the stick in [-1, 1] that asks the autopilot for ``value`` (autopilot sign).

    ``angle``: a lean angle [rad], full stick ANGLE_MAX; ``rate``: a body rate [rad/s]
    through ACRO's expo, full stick ACRO_RP_RATE (the rate before the trainer's
    levelling).  ``direct`` has no such meaning: ValueError.
    """
    if model.mapping == ANGLE:
        return max(-1.0, min(1.0, value / model.angle_max))
    if model.mapping == RATE:
        return inverse_expo(value / model.rate_max, model.expo)
    raise ValueError(f'no angle or rate stick in the {model.mapping!r} mapping')


def probe_stick(model, value):
    """Stick for a step test: an autopilot angle [rad] or rate [rad/s]; see ``stick``."""
    if model.mapping == DIRECT:
        raise ValueError(f'no step test for the {model.mapping!r} mapping')
    return stick(model, value)


def hold_target(model, angle, measured, time_constant=0.5):
    """
    Return the setpoint that steers one axis to a tilt ``angle`` [rad] (autopilot sign).

    The tilt is of the thrust, so the autopilot is asked for ``angle + trim``.
    ``angle``: that angle.  ``rate``: the rate [rad/s] that settles the measured angle
    ``measured`` there with ``time_constant``, plus the trainer's pull (``k_level``).
    """
    target = angle + model.trim
    if model.mapping == ANGLE:
        return target
    if model.mapping == RATE:
        return model.k_level * target + (target - measured) / time_constant
    raise ValueError(f'no hold setpoint in the {model.mapping!r} mapping')


def hold_stick(model, angle, measured, time_constant=0.5):
    """
    Stick that steers one axis to a tilt ``angle`` [rad] (autopilot sign) in either mode.

    ``hold_target`` through ``stick``; ``direct`` has no lean-angle meaning and gives 0.
    """
    if model.mapping == DIRECT:
        return 0.0
    return stick(model, hold_target(model, angle, measured, time_constant))
