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
The one place where the bridge's sticks meet the autopilot's PWM and throttle curve.

What an autopilot does with RC input, written from its source, so the bridge can
invert it (pure: numbers in, numbers out).  The attitude meaning of the pitch and
roll sticks (lean angle, rate) is ``attitude``'s; the thrust the throttle output
gives is ``hover``'s to estimate.  The MAVLink vehicle simulator does not use this
module: it models the autopilot on its own (``pvtol_sim.ardupilot``), so a test
between the two can disagree.

Sticks.  ``throttle`` is in [0, 1] (0 = stick down): ArduPilot's ``control_in`` / 1000.
``pitch`` and ``roll`` are in [-1, 1] with ArduPilot's sign: positive is PWM above
trim, i.e. pitch *nose up* and roll *right wing down*.  ROS pitch is nose-down positive
(pvtol_control.core.frames), so a positive ROS pitch command is a negative stick.

PWM (ArduPilot RC_Channel.cpp).  A throttle channel reads
``control_in = int(1000 (pwm - (min + dz)) / (max - (min + dz)))`` (``pwm_to_range_dz``,
truncated to an integer); a centred channel reads ``norm_input_dz``:
``(pwm - (trim + dz)) / (max - (trim + dz))`` above trim + dz,
``(pwm - (trim - dz)) / (trim - dz - min)`` below trim - dz, 0 in the dead zone;
reversal mirrors the reading.  The encoder compensates the dead band (any non-zero
stick is placed just outside it) and the truncation (it aims at the middle of a
``control_in`` count), and PWM is always clamped to the configured [min, max].

Throttle curve (stick -> throttle output in [0, 1]), ``throttle_curve``:

- ``ardupilot`` (Copter ``Mode::get_pilot_desired_throttle``): the stick is first
  normalized about the channel's mid-stick ``get_control_mid()`` (484 of 1000 for RC3
  1000-2000, dead zone 30) to ``t`` in [0, 1] with 0.5 at mid stick, then
  ``out = t (1 - e) + e t^3`` with ``e = clamp(-(hover - 0.5) / 0.375, -0.5, 1)`` and
  ``hover`` = MOT_THST_HOVER (ACRO_THR_MID in ACRO when it is set);
- ``px4`` (PX4's STABILIZED, ``MulticopterAttitudeControl::throttle_curve`` with
  MPC_THR_CURVE 0 and PX4's defaults, in the air): piecewise linear through (0,
  MPC_MANTHR_MIN 0.08), (0.5, hover), (1, MPC_THR_MAX 1) with ``hover`` = MPC_THR_HOVER
  (``px4_thrust``).  PX4 moves the minimum (0 on the ground) and the centre (its
  hover-thrust estimate) during a flight, so its MANUAL_CONTROL path tracks them
  (``manual_control.Px4Throttle``) rather than use this fixed curve;
- ``linear``: out = stick.

MOT_THST_HOVER here is only the curve's shape: in manual-throttle modes ArduCopter
never learns it, so the throttle that really hovers is another number (``hover``).
"""

from dataclasses import dataclass
import math
from typing import NamedTuple

from pvtol_bridge.params import RC_MAPPING_PARAMS, THROTTLE_CURVES
from pvtol_control.nodes.paramspec import defaults

#: Default values come from the parameter table, their one place (ArduCopter's).
_D = defaults(RC_MAPPING_PARAMS)


@dataclass(frozen=True)
class Channel:
    """One RC channel: 1-based number, PWM limits [us], dead zone [us], reversal."""

    number: int
    low: int = 1100
    trim: int = 1500
    high: int = 1900
    dead_zone: int = 0
    reverse: bool = False

    def check(self, name):
        """Raise ValueError with the reason if the limits are inconsistent."""
        if not 1 <= self.number <= 18:
            raise ValueError(f'{name}: channel {self.number} is not in 1..18')
        if not 800 <= self.low < self.high <= 2200:
            raise ValueError(f'{name}: need 800 <= low ({self.low}) < high ({self.high}) <= 2200')
        if not self.low <= self.trim <= self.high:
            raise ValueError(f'{name}: trim {self.trim} is outside [{self.low}, {self.high}]')
        if self.dead_zone < 0:
            raise ValueError(f'{name}: dead zone {self.dead_zone} is negative')


def _channel(p, name, number):
    trim = p[f'{name}_min'] if name == 'throttle' else p[f'{name}_trim']
    return Channel(number, p[f'{name}_min'], trim, p[f'{name}_max'], p[f'{name}_dead_zone'],
                   p[f'{name}_reversed'])


@dataclass(frozen=True)
class RcMapping:
    """The autopilot's RC setup and throttle curve (defaults: ArduCopter's)."""

    throttle: Channel = _channel(_D, 'throttle', _D['throttle_channel'])
    pitch: Channel = _channel(_D, 'pitch', _D['pitch_channel'])
    roll: Channel = _channel(_D, 'roll', _D['roll_channel'])
    hover_throttle: float = _D['hover_throttle']
    throttle_curve: str = _D['throttle_curve']

    def __post_init__(self):
        """Refuse inconsistent settings with a reason (ValueError)."""
        self.throttle.check('throttle')
        self.pitch.check('pitch')
        self.roll.check('roll')
        numbers = (self.throttle.number, self.pitch.number, self.roll.number)
        if len(set(numbers)) != 3:
            raise ValueError(f'throttle, pitch and roll must be three channels, got {numbers}')
        t = self.throttle
        if t.low + t.dead_zone >= t.high:
            raise ValueError('throttle: the dead zone covers the whole range')
        for name in ('pitch', 'roll'):
            c = getattr(self, name)
            if c.trim - c.dead_zone <= c.low or c.trim + c.dead_zone >= c.high:
                raise ValueError(f'{name}: the dead zone reaches min or max')
        if self.throttle_curve not in THROTTLE_CURVES:
            raise ValueError(f'throttle_curve {self.throttle_curve!r} not in {THROTTLE_CURVES}')
        h = self.hover_throttle
        if not (math.isfinite(h) and 0.0 < h < 1.0):
            raise ValueError(f'hover_throttle {h!r} must be in (0, 1)')

    @classmethod
    def from_params(cls, p):
        """Build from a validated parameter dict (the names of ``params.RC_MAPPING_PARAMS``)."""
        return cls(_channel(p, 'throttle', p['throttle_channel']),
                   _channel(p, 'pitch', p['pitch_channel']),
                   _channel(p, 'roll', p['roll_channel']),
                   p['hover_throttle'], p['throttle_curve'])

    @property
    def min_throttle_pwm(self):
        """Return the PWM of the throttle stick at minimum (what arming needs)."""
        return self.throttle.high if self.throttle.reverse else self.throttle.low

    @property
    def channels(self):
        """Return the channel numbers the bridge drives: throttle, pitch, roll."""
        return (self.throttle.number, self.pitch.number, self.roll.number)


class Sticks(NamedTuple):
    """Stick positions: throttle in [0, 1]; pitch (+ nose up), roll (+ right) in [-1, 1]."""

    throttle: float
    pitch: float
    roll: float = 0.0


def _clamp(value, low, high):
    return low if value < low else high if value > high else value


def _expo(hover):
    return _clamp(-(hover - 0.5) / 0.375, -0.5, 1.0)


def throttle_mid(channel):
    """Return ``RC_Channel::get_control_mid()`` / 1000 (ArduPilot): the stick at mid PWM."""
    r_in = (channel.low + channel.high) // 2
    low = channel.low + channel.dead_zone
    return (1000 * (r_in - low) // (channel.high - low)) / 1000.0


PX4_MANTHR_MIN = 0.08      #: MPC_MANTHR_MIN's default (multicopter_stabilized_mode_params.c)


def px4_thrust(stick, minimum, hover, maximum=1.0):
    """PX4's ``interpolateNXY`` of a stick in [0, 1] through (0, min), (0.5, hover), (1, max)."""
    s = _clamp(stick, 0.0, 1.0)
    if s <= 0.5:
        return minimum + 2.0 * s * (hover - minimum)
    return hover + (s - 0.5) * 2.0 * (maximum - hover)


def px4_stick(output, minimum, hover, maximum=1.0):
    """Return the stick in [0, 1] whose ``px4_thrust`` is ``output`` (0 below the minimum)."""
    if output <= hover:
        return _clamp(0.5 * (output - minimum) / max(hover - minimum, 1e-3), 0.0, 0.5)
    return _clamp(0.5 + 0.5 * (output - hover) / max(maximum - hover, 1e-3), 0.5, 1.0)


def _ardupilot_curve(s, mid, e):
    t = s * 0.5 / mid if s < mid else 0.5 + (s - mid) * 0.5 / (1.0 - mid)
    return t * (1.0 - e) + e * t * t * t


def curve(mapping, stick):
    """Throttle output in [0, 1] for a throttle stick in [0, 1] (the autopilot's curve)."""
    s = _clamp(stick, 0.0, 1.0)
    hover = mapping.hover_throttle
    if mapping.throttle_curve == 'ardupilot':
        return _ardupilot_curve(s, throttle_mid(mapping.throttle), _expo(hover))
    if mapping.throttle_curve == 'px4':
        return px4_thrust(s, PX4_MANTHR_MIN, hover)
    return s


def inverse_curve(mapping, output):
    """Throttle stick in [0, 1] that gives throttle ``output`` (clamped to [0, 1])."""
    out = _clamp(output, 0.0, 1.0)
    hover = mapping.hover_throttle
    if mapping.throttle_curve == 'px4':
        return px4_stick(out, PX4_MANTHR_MIN, hover)
    if out <= 0.0 or out >= 1.0:
        return out
    if mapping.throttle_curve == 'linear':
        return out
    stick_mid, e = throttle_mid(mapping.throttle), _expo(hover)
    low, high = 0.0, 1.0   # the curve is increasing on [0, 1]: bisect
    for _ in range(50):
        mid = 0.5 * (low + high)
        if _ardupilot_curve(mid, stick_mid, e) < out:
            low = mid
        else:
            high = mid
    return 0.5 * (low + high)


def _pwm(channel, value, exact):
    if exact:
        return float(_clamp(value, channel.low, channel.high))
    return int(_clamp(round(value), channel.low, channel.high))


def quantize(channel, pwm, residual):
    """
    Round ``pwm`` with error feedback: return (integer PWM, new residual).

    Autopilots read whole microseconds; near hover one microsecond of throttle is about
    1 % of thrust, more than the altitude law's corrections.  Carrying the rounding
    error to the next frame makes the average PWM equal the exact one.  The result is
    clamped to the channel's limits like every PWM.
    """
    target = pwm + residual
    out = int(_clamp(round(target), channel.low, channel.high))
    return out, _clamp(target - out, -1.0, 1.0)


def quantize_centred(channel, stick, residual):
    """
    PWM for a pitch/roll stick with error feedback on what the autopilot reads.

    Return (integer PWM, new residual).  Beyond the dead zone each microsecond is one
    step of the reading; inside it everything reads 0.  Rounding the PWM would throw a
    stick near zero from one edge of the dead zone to the other (40 us of chatter for
    nothing), so the error is carried in steps of the reading instead, and a step is
    sent only once a whole one has built up: a small stick is mostly trim, now and then
    one step out, noise around zero mostly stays at trim, and the reading averages to
    the stick.
    """
    s = _clamp(stick, -1.0, 1.0)
    if channel.reverse:
        s = -s
    high = channel.trim + channel.dead_zone
    low = channel.trim - channel.dead_zone
    steps = s * ((channel.high - high) if s >= 0.0 else (low - channel.low)) + residual
    n = int(steps)          # toward zero: a full step must build up before one is sent
    if n > 0:
        pwm = min(high + n, channel.high)
    elif n < 0:
        pwm = max(low + n, channel.low)
    else:
        pwm = channel.trim
    return pwm, _clamp(steps - n, -1.0, 1.0)


def throttle_pwm(channel, stick, exact=False):
    """
    PWM for a throttle stick in [0, 1], clamped (float if ``exact``).

    Dead band compensated, and aimed at the middle of the ``control_in`` count the
    autopilot truncates to, so that on average it reads ``stick``.
    """
    s = _clamp(stick, 0.0, 1.0)
    low = channel.low + channel.dead_zone
    if s <= 0.0:
        pwm = channel.low
    else:
        pwm = low + min(1000.0, s * 1000.0 + 0.5) * (channel.high - low) / 1000.0
    if channel.reverse:
        pwm = channel.high + channel.low - pwm
    return _pwm(channel, pwm, exact)


def throttle_stick(channel, pwm):
    """Return the throttle stick in [0, 1] the autopilot reads from ``pwm`` (unrounded)."""
    r = _clamp(pwm, channel.low, channel.high)
    if channel.reverse:
        r = channel.high + channel.low - r
    low = channel.low + channel.dead_zone
    return max(0.0, (r - low) / (channel.high - low))


def centred_pwm(channel, stick, exact=False):
    """PWM for a pitch/roll stick in [-1, 1] (positive = above trim), compensated, clamped."""
    s = _clamp(stick, -1.0, 1.0)
    if channel.reverse:
        s = -s
    high = channel.trim + channel.dead_zone
    low = channel.trim - channel.dead_zone
    if s > 0.0:
        pwm = high + s * (channel.high - high)
    elif s < 0.0:
        pwm = low + s * (low - channel.low)
    else:
        pwm = channel.trim
    return _pwm(channel, pwm, exact)


def centred_stick(channel, pwm):
    """Return the pitch/roll stick in [-1, 1] the autopilot reads (0 in the dead zone)."""
    r = _clamp(pwm, channel.low, channel.high)
    high = channel.trim + channel.dead_zone
    low = channel.trim - channel.dead_zone
    if r > high:
        s = (r - high) / (channel.high - high)
    elif r < low:
        s = (r - low) / (low - channel.low)
    else:
        s = 0.0
    return -s if channel.reverse else s


def to_pwm(mapping, sticks, exact=False):
    """(throttle, pitch, roll) PWM for ``sticks`` (floats, unrounded, if ``exact``)."""
    return (throttle_pwm(mapping.throttle, sticks.throttle, exact),
            centred_pwm(mapping.pitch, sticks.pitch, exact),
            centred_pwm(mapping.roll, sticks.roll, exact))


def from_pwm(mapping, throttle, pitch, roll=None):
    """Return the sticks the autopilot reads from (throttle, pitch, roll) PWM."""
    return Sticks(throttle_stick(mapping.throttle, throttle),
                  centred_stick(mapping.pitch, pitch),
                  0.0 if roll is None else centred_stick(mapping.roll, roll))


def throttle_for_output(mapping, output):
    """Return the throttle stick for a throttle output; non-finite raises ValueError."""
    if not math.isfinite(output):
        raise ValueError(f'non-finite throttle output {output!r}')
    return inverse_curve(mapping, output)
