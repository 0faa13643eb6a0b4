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
One controller tick: observer (66), altitude law (4)-(5), nested saturations (65).

``Controller.step`` takes the measured x, z [m], pitch [rad], pitch rate [rad/s] in
ROS units and the time [s], and returns the commands in both the paper's variables
(u1, u2) and the ``cmd_accel`` units, plus what a diagnostic needs.  Time is an
argument; no clock is read.
"""

from dataclasses import dataclass
import math
from typing import NamedTuple

from pvtol_control.core import frames
from pvtol_control.core.law import altitude_law, nested_saturations
from pvtol_control.core.observer import Observer
from pvtol_control.nodes.params import CONTROLLER_PARAMS
from pvtol_control.nodes.paramspec import build, defaults, ParamError

_isfinite = math.isfinite
_G = frames.GRAVITY


class NonFiniteInput(ValueError):
    """A measurement or time given to the controller was NaN or infinite."""


#: Field defaults come from the parameter table, their one place.
_DEFAULT = defaults(CONTROLLER_PARAMS)


@dataclass(frozen=True)
class ControllerConfig:
    """The controller's gains and guards (defaults: the paper's table)."""

    rate_hz: float = _DEFAULT['rate_hz']
    a1: float = _DEFAULT['a1']
    a2: float = _DEFAULT['a2']
    a: float = _DEFAULT['a']
    b: float = _DEFAULT['b']
    c: float = _DEFAULT['c']
    d: float = _DEFAULT['d']
    k11: float = _DEFAULT['k11']
    k12: float = _DEFAULT['k12']
    k21: float = _DEFAULT['k21']
    k22: float = _DEFAULT['k22']
    max_tilt: float = _DEFAULT['max_tilt']
    u1_min: float = _DEFAULT['u1_min']
    u1_max: float = _DEFAULT['u1_max']

    @classmethod
    def from_params(cls, params):
        """Build from a (possibly partial) controller parameter dict, validated."""
        config = build(cls, CONTROLLER_PARAMS, params)
        if config.u1_min >= config.u1_max:
            raise ParamError(f'u1_min ({config.u1_min}) must be below u1_max ({config.u1_max})')
        return config


class ControlOutput(NamedTuple):
    """The result of one tick; ROS units unless the name says paper."""

    u1: float               #: paper: thrust / weight, (4)
    u2: float               #: paper: pitch angular acceleration [rad/s^2], (65)
    accel_z: float          #: cmd_accel.linear.z = u1 g [m/s^2]
    pitch_accel: float      #: cmd_accel.angular.y = u2 [rad/s^2]
    vx_est: float           #: observer (66) estimate of vx [m/s]
    vz_est: float           #: observer (66) estimate of vz [m/s]
    saturated: tuple        #: which of sigma_a, sigma_b, sigma_c, sigma_d clipped
    thrust_guarded: bool    #: the cos guard or the u1 clamp changed u1


class Controller:
    """The paper's controller with its observer, stepped by the caller's clock."""

    def __init__(self, config=None, setpoint=(0.0, 0.15)):
        self.config = config or ControllerConfig()
        cfg = self.config
        self.observer = Observer(cfg.k11, cfg.k12, cfg.k21, cfg.k22)
        self._cos_min = math.cos(cfg.max_tilt)
        self.set_setpoint(*setpoint)
        self.reset()

    def set_setpoint(self, x, z):
        """Set the hover target (x, z) in world [m]; refuses non-finite values."""
        if not (_isfinite(x) and _isfinite(z)):
            raise NonFiniteInput(f'setpoint ({x!r}, {z!r}) is not finite')
        self.setpoint = (x, z)
        self._xd, self._yd = frames.position_to_paper(x, z)

    def reset(self):
        """Forget the observer state and the held command; the next step restarts."""
        self._t = None
        self._held = None

    def step(self, t, x, z, pitch, pitch_rate):
        """Advance the observer to ``t`` and compute the commands for the next hold."""
        if not (_isfinite(t) and _isfinite(x) and _isfinite(z) and _isfinite(pitch)
                and _isfinite(pitch_rate)):
            raise NonFiniteInput(
                f'non-finite input refused: t={t!r} x={x!r} z={z!r} pitch={pitch!r} '
                f'pitch_rate={pitch_rate!r}')
        cfg = self.config
        xp = -x / _G
        yp = z / _G
        obs = self.observer
        if self._t is None:
            obs.reset(xp, yp)
        else:
            dt = t - self._t
            if not dt > 0.0:
                raise ValueError(f'time must increase: step at t={t!r} after t={self._t!r}')
            x0, y0, th0, u1_applied = self._held
            obs.propagate(dt, x0, y0, th0, xp, yp, pitch, u1_applied)
        self._t = t
        _, vxp, _, vyp = obs.state
        u1, _, guarded = altitude_law(yp, vyp, pitch, self._yd, cfg.a1, cfg.a2,
                                      self._cos_min, cfg.u1_min, cfg.u1_max)
        u2, active = nested_saturations(xp - self._xd, vxp, pitch, pitch_rate,
                                        cfg.a, cfg.b, cfg.c, cfg.d)
        self._held = (xp, yp, pitch, u1)
        return ControlOutput(u1, u2, u1 * _G, u2, -vxp * _G, vyp * _G, active, guarded)
