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
SITL's wind, as ArduPilot's simulator makes it, for the MAVLink vehicle simulator.

Written from ArduPilot's source (Copter 4.7.0-dev): ``SITL_State::_fdm_input_step``
(libraries/AP_HAL_SITL/SITL_State.cpp) and ``Aircraft::update_wind``
(libraries/SITL/SIM_Aircraft.cpp), with the SIM_WIND_* parameters' names and meaning
(libraries/SITL/SITL.cpp):

- ``speed`` (SIM_WIND_SPD) [m/s] and ``direction`` (SIM_WIND_DIR) [deg, true, where it
  blows *from*]; ``dir_z`` (SIM_WIND_DIR_Z) [deg, 90 = pure updraft].  The air moves at
  -speed (cos d cos dz, sin d cos dz, sin dz) in NED.
- No wind for the first 5 s after boot; then the speed, direction and dir_z in force
  follow the parameters through a low-pass of cutoff 1/``tc`` Hz (SIM_WIND_TC, 5 s):
  ``calc_lowpass_alpha_dt(dt, 1/tc)``, i.e. a first-order lag of time constant
  tc / 2 pi (0.8 s for 5 s), so a PARAM_SET in flight is a gust with that rise.
- The height profile (SIM_WIND_T): 0 (SQRT, the default) scales the speed by
  sqrt(height / SIM_WIND_T_ALT) below SIM_WIND_T_ALT (60 m: at 2 m only 18 % blows);
  1 (NO_LIMIT) keeps it; 2 (COEF) adds (height - T_ALT) * SIM_WIND_T_COEF; never
  negative.
- Turbulence (SIM_WIND_TURB) [m/s], in the air only: per physics step a horizontal
  speed h <- 0.98 h + 10 T n (1 - 0.98) and a vertical one likewise (n standard
  normal), the horizontal one along an azimuth that jumps by 2 rand() degrees every
  step (C's rand(): a new direction each step).  Each is about T m/s rms; the vertical
  one is correlated over 50 steps, the horizontal one's direction over none.  SITL
  steps at 1200 Hz (``Aircraft::rate_hz``); this module steps at the simulator's rate,
  so it draws the same statistics where they matter to a vehicle, whose drag filters
  them: the vertical part as the same first-order process (correlation time 50 / 1200
  s), the horizontal part as white noise of the same low-frequency power.

Pure: time and the random stream are arguments.
"""

from dataclasses import dataclass
import math

SITL_RATE_HZ = 1200.0       #: ArduPilot SITL's physics rate (Aircraft::rate_hz)
IIR_COEF = 0.98             #: update_wind's turbulence filter, per physics step
START_DELAY = 5.0           #: [s] SITL blows no wind for its first 5 s
WIND_TYPE_SQRT, WIND_TYPE_NO_LIMIT, WIND_TYPE_COEF = 0, 1, 2


@dataclass(frozen=True)
class WindConfig:
    """The SIM_WIND_* parameters (SITL's defaults)."""

    speed: float = 0.0          #: SIM_WIND_SPD [m/s]
    direction: float = 180.0    #: SIM_WIND_DIR [deg], where it blows from
    turbulence: float = 0.0     #: SIM_WIND_TURB [m/s]
    tc: float = 5.0             #: SIM_WIND_TC [s]
    dir_z: float = 0.0          #: SIM_WIND_DIR_Z [deg]
    wind_type: int = WIND_TYPE_SQRT   #: SIM_WIND_T
    type_alt: float = 60.0      #: SIM_WIND_T_ALT [m]
    type_coef: float = 0.01     #: SIM_WIND_T_COEF [1/s]


class SitlWind:
    """The air's velocity over the vehicle, stepped as SITL steps it (see the docstring)."""

    def __init__(self, config=None):
        self.config = config or WindConfig()
        self.speed = 0.0            #: wind_speed_active [m/s]
        self.direction = 0.0        #: wind_direction_active [deg]
        self.dir_z = 0.0            #: wind_dir_z_active [deg]
        self._turb_h = 0.0          #: turbulence_horizontal_speed [m/s]
        self._turb_v = 0.0          #: turbulence_vertical_speed [m/s]
        self.air = (0.0, 0.0, 0.0)  #: the air's velocity, NED [m/s]

    def step(self, now, dt, height, on_ground, rng):
        """
        Advance ``dt`` s to ``now`` (time since boot) at ``height`` [m] above home.

        Returns the air's velocity (north, east, down) [m/s].
        """
        cfg = self.config
        speed = direction = dir_z = 0.0
        if now > START_DELAY:
            tc = max(cfg.tc, 0.1)
            alpha = dt / (dt + tc / (2.0 * math.pi))     # calc_lowpass_alpha_dt(dt, 1/tc)
            self.speed += (cfg.speed - self.speed) * alpha
            self.direction += _wrap_180(cfg.direction - self.direction) * alpha
            self.dir_z += (cfg.dir_z - self.dir_z) * alpha
            self.direction = _wrap_180(self.direction)
            speed, direction, dir_z = self.speed, self.direction, self.dir_z
            if cfg.wind_type == WIND_TYPE_SQRT:
                if height < cfg.type_alt:
                    speed *= math.sqrt(max(height / cfg.type_alt, 0.0))
            elif cfg.wind_type == WIND_TYPE_COEF:
                speed += (height - cfg.type_alt) * cfg.type_coef
            speed = max(speed, 0.0)
        d, dz = math.radians(direction), math.radians(dir_z)
        wind = [math.cos(d) * math.cos(dz) * speed, math.sin(d) * math.cos(dz) * speed,
                math.sin(dz) * speed]
        turb = cfg.turbulence * 10.0
        if turb > 0.0 and not on_ground:
            wind = [w + t for w, t in zip(wind, self._turbulence(dt, turb, rng))]
        self.air = (-wind[0], -wind[1], -wind[2])    # "the AHRS wants wind with opposite sense"
        return self.air

    def _turbulence(self, dt, turb, rng):
        """Return the turbulence of ``dt`` s of SITL steps, drawn at once (see the docstring)."""
        steps = max(dt * SITL_RATE_HZ, 1e-9)
        decay = IIR_COEF ** steps
        # the vertical speed: the same first-order process, sampled every dt
        stationary = turb * (1.0 - IIR_COEF) / math.sqrt(1.0 - IIR_COEF ** 2)
        self._turb_v = (self._turb_v * decay
                        + stationary * math.sqrt(1.0 - decay * decay) * rng.gauss(0.0, 1.0))
        # the horizontal speed keeps its process, but its direction is new every SITL step:
        # over dt its mean is white noise of the same power (variance / steps per axis)
        self._turb_h = (self._turb_h * decay
                        + stationary * math.sqrt(1.0 - decay * decay) * rng.gauss(0.0, 1.0))
        per_axis = abs(self._turb_h) / math.sqrt(2.0 * steps)
        return (per_axis * rng.gauss(0.0, 1.0), per_axis * rng.gauss(0.0, 1.0),
                self._turb_v)


def _wrap_180(angle):
    """Return ``angle`` [deg] wrapped to [-180, 180) (ArduPilot's wrap_180)."""
    return (angle + 180.0) % 360.0 - 180.0
