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
The out-of-plane hold: keep a real quad-rotor in the paper's plane.

Outside the paper.  Model (2) is planar; a quad-rotor is not, and with its roll channel
left alone any sideways velocity persists (SITL drifted metres in a minute).  This loop
holds the cross-plane axis (horizontal, perpendicular to the flight plane: the body's
right at the held heading) at the position and zero velocity it had when the bridge
was enabled, with a bounded lean angle:

    roll = clamp(-(kp e + kd v) / g, -max_angle, max_angle)

with e, v the cross-plane position error [m] and velocity [m/s].  kp 0.6 1/s^2 and kd
1.2 1/s give a 0.77 rad/s loop damped 0.77, slow next to the attitude loop; a steady
wind across is the wind estimate's to cancel (``wind``: its tilt is added to this
one), so this loop only brings the vehicle back, e.g. after a take-off in wind drifted
it sideways before lift-off (3 m/s across: 5 m, back within 0.3 m in 8 s).
``max_angle`` (5 degrees) bounds what it can ever ask.
Positive roll is right wing down (FRD), which accelerates toward +cross-plane.
Turned off (``out_of_plane_hold: false``), the bridge leaves the roll channel to the
radio, for a pilot who holds that axis.

Pure: numbers in, numbers out.
"""

from dataclasses import dataclass
import math

GRAVITY = 9.80665


@dataclass(frozen=True)
class CrossAxisConfig:
    """Gains and bound of the out-of-plane hold."""

    enabled: bool = True
    kp: float = 0.6                       #: [1/s^2]
    kd: float = 1.2                       #: [1/s]
    max_angle: float = math.radians(5.0)  #: [rad]

    def __post_init__(self):
        """Refuse settings that cannot work, with the reason."""
        for name in ('kp', 'kd', 'max_angle'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f'out-of-plane hold: {name} must be positive, got {value!r}')
        if self.max_angle > math.radians(20.0):
            raise ValueError('out-of-plane hold: max_angle above 20 degrees is not "small"')


def cross_plane(north, east, yaw0):
    """Cross-plane coordinate of a NED (north, east) vector: along the body's right at yaw0."""
    return -north * math.sin(yaw0) + east * math.cos(yaw0)


class CrossAxisHold:
    """PD hold of the cross-plane position at the value it had at ``reset``."""

    def __init__(self, config=None):
        self.config = config or CrossAxisConfig()
        self.target = None
        self.angle = 0.0

    def reset(self, y):
        """Hold the cross-plane position ``y`` [m] from now on."""
        self.target = y if math.isfinite(y) else None
        self.angle = 0.0

    def step(self, y, vy):
        """Return the roll angle [rad, right wing down positive] that holds the axis."""
        cfg = self.config
        finite = math.isfinite(y) and math.isfinite(vy)
        if not cfg.enabled or self.target is None or not finite:
            self.angle = 0.0
            return 0.0
        accel = -(cfg.kp * (y - self.target) + cfg.kd * vy)
        angle = math.atan(accel / GRAVITY)
        self.angle = max(-cfg.max_angle, min(cfg.max_angle, angle))
        return self.angle
