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
The airframe of the MAVLink vehicle simulator: what no firmware fixes, and the physics.

Whatever firmware flies it (``autopilot``: ardupilot or px4), the vehicle is the same
SITL quad (ArduCopter SITL, ``--model quad``, copter.parm;
libraries/SITL/SIM_Multicopter.cpp, SIM_Frame.cpp), measured on SITL:

- ``Airframe``: the constants the firmware's models need and its source does not give
  (the throttle that hovers, the rate loop's and the motors' lags);
- ``Body``: the vehicle in the world.  The plane motion is model (2) of the paper
  (``pvtol_sim.plant.Plant``, the pvtol_sim section: initial state, coupling), and
  around it what SITL's quad showed: on the ground it stands on its legs, the attitude
  held level and the vehicle in place; taking off it creeps through a ``ground_zone``
  before it flies free, held in place there as SITL's quad is (in 3 m/s of wind it
  moved 2 cm while it crept, then 0.3 m as it leapt out); in the air the drag acts on
  its velocity through the air; roll moves it across the plane, pushed by a small
  constant ``cross_disturbance`` and a random walk ``cross_gust``; and the attitude the
  autopilot believes (its AHRS) is off the true one by a small bias, and its pitch by a
  slow random error around it (``ahrs_pitch_wander_deg``, none on SITL, PX4 SIH's EKF2).

Drag and wind are SITL's (libraries/SITL/SIM_Frame.cpp ``Frame::calculate_forces``,
SIM_Motor.cpp, SIM_Aircraft.cpp): the air's velocity over the vehicle (``wind``,
SIM_WIND_*) is taken off its own, the difference turned into the body frame, and on
each body axis the rotors' momentum drag ``drag`` (``vertical_drag`` on z) times
sqrt(thrust / weight) (SITL's is proportional to the square root of each motor's
thrust) and the body's quadratic drag ``quadratic_drag`` |v| v act against it.  So a
wind pushes the vehicle, a vehicle leaning into it feels air through its rotors (less
thrust), and the drag of a still vehicle in 3 m/s of wind is 0.241 * 3 + 0.0336 * 9 =
1.03 m/s^2, a lean of 6.0 degrees, as SITL's default quad.  Nothing here knows a
firmware or a MAVLink message.
"""

from dataclasses import dataclass
import math

from pvtol_control.core import frames
from pvtol_sim.plant import Plant
from pvtol_sim.wind import SitlWind, WindConfig


@dataclass(frozen=True)
class Airframe:
    """
    What the firmware does not fix: the SITL quad's physics, measured on SITL.

    Measured on ArduCopter SITL 4.7.0-dev (--model quad, copter.parm), 2026-12-14:

    - hover: 1470 us on RC3 (1000-2000, dz 30) in STABILIZE and in ACRO, steady over
      70 s of flight; through the firmware's curve (control_in 453, mid stick 484,
      MOT_THST_HOVER 0.39) that is a throttle output of 0.361, not 0.39;
    - pitch steps in STABILIZE of 3.75 and 7.5 degrees: first-order-like, 90 % in
      0.35 s, no overshoot; best fit 1/((0.12 s + 1)(0.05 s + 1)) with 0.02 s delay;
      the model below (input shaping 0.15 s + angle P 4.5 + this rate lag) gives the
      same to 0.1 degree rms;
    - ACRO rate pulses (0.3 s at 21.5 and 44 deg/s): the rate arrives within about
      0.05 s; the angle then levels at 1.0 /s (the trainer), as the source says;
    - telemetry at a requested 50 Hz arrives at about 40 Hz (18-60 ms apart); the
      EKF's vertical velocity is smooth (0.004 m/s std in hover).
    """

    hover_throttle: float = 0.361        #: throttle output that hovers
    rate_tau: float = 0.03               #: closed rate loop, first order [s]
    accel_limit: float = math.radians(1100.0)   #: angular acceleration bound [rad/s^2]
    thrust_tau: float = 0.05             #: thrust behind the throttle output [s]
    hte_valid_after: float = 4.0         #: PX4: its hover-thrust estimate valid after [s]

    @classmethod
    def from_values(cls, values):
        """Return the airframe of validated vehicle parameter ``values``."""
        return cls(hover_throttle=values['hover_throttle'], rate_tau=values['rate_tau'],
                   thrust_tau=values['thrust_tau'], hte_valid_after=values['hte_valid_after'])


def markov_step(value, h, tc, std, draw):
    """
    Return a first-order Gauss-Markov process ``h`` s after ``value``.

    Its standard deviation ``std``, its correlation time ``tc`` [s]; ``draw(s)`` gives a
    normal draw of standard deviation s (the caller's seeded stream).
    """
    decay = math.exp(-max(h, 0.0) / tc)
    return value * decay + draw(std * math.sqrt(1.0 - decay * decay))


class Body:
    """
    The vehicle in the world, stepped by the caller with the motors' thrust and torques.

    ``config`` carries the vehicle parameters of the airframe (drag, vertical_drag,
    quadratic_drag, drag_through_rotors, wind_*, yaw, ground_zone, ground_spring, ground_damping,
    cross_disturbance, cross_gust, ahrs_pitch_bias_deg, ahrs_roll_bias_deg,
    ahrs_pitch_wander_deg, ahrs_wander_tc);
    ``sim_config`` the plant's (``pvtol_sim.plant.SimConfig``); ``rng`` the seeded random
    stream of the gust and the turbulence (the vehicle's telemetry noise draws from the
    same stream, so a run repeats exactly).
    """

    def __init__(self, config, sim_config, rng):
        self.config = config
        self.plant = Plant(sim_config)
        self._rng = rng
        self.wind = SitlWind(wind_config(config))
        self.time = 0.0              #: since boot [s] (SITL's wind starts 5 s after it)
        self._cross = [0.0, 0.0]     #: cross-plane position, velocity [m, m/s]
        self._roll = [0.0, 0.0]      #: roll, roll rate [rad, rad/s] (FRD)
        self._gust = 0.0
        self._wander = None          #: the AHRS pitch's slow error [rad] (first: at rest)
        self._drift = 0.0            #: the gyro's error integrated, leaking [rad]
        self._creeping = True
        self.u = (0.0, 0.0)          #: the plant's last (u1, u2)

    def ahrs_attitude(self):
        """Return the (roll, pitch) [rad, FRD] the autopilot believes: true plus its bias."""
        cfg = self.config
        pitch = self.plant.state[4]
        return (self._roll[0] + math.radians(cfg.ahrs_roll_bias_deg),
                -pitch + math.radians(cfg.ahrs_pitch_bias_deg) + (self._wander or 0.0)
                + self._drift)

    def gyro_error(self, error, dt):
        """
        Take the pitch gyro's error [rad/s, FRD] the autopilot reports now, held ``dt`` s.

        The AHRS integrates it into its pitch and corrects it with ``ahrs_wander_tc``: an
        estimator whose attitude is its gyro's integral (PX4's EKF2: 0.035 rad/s of gyro
        error integrated over 10 s wanders 0.6 degrees, SIH measured 0.46-0.82), so the
        rate the autopilot sends and the change of its pitch agree.
        """
        decay = math.exp(-max(dt, 0.0) / self.config.ahrs_wander_tc)
        self._drift = self._drift * decay + error * dt

    def _wander_step(self, h):
        """Advance the AHRS pitch's slow error (``ahrs_pitch_wander_deg``): Gauss-Markov."""
        std = math.radians(self.config.ahrs_pitch_wander_deg)
        if std <= 0.0:
            return
        if self._wander is None:
            self._wander = self._rng.gauss(0.0, std)
            return
        self._wander = markov_step(self._wander, h, self.config.ahrs_wander_tc, std,
                                   lambda s: self._rng.gauss(0.0, s))

    def rates(self):
        """Return the body (roll, pitch) rates [rad/s, FRD]."""
        return self._roll[1], -self.plant.ros_state()[5]

    def climb_rate(self):
        """Return the climb rate [m/s, up]."""
        return self.plant.ros_state()[3]

    def cross_state(self):
        """Return the cross-plane (position, velocity, roll) [m, m/s, rad]."""
        return self._cross[0], self._cross[1], self._roll[0]

    def on_ground(self):
        """Whether the vehicle stands on the ground (low and still)."""
        _, _, z, vz, _, _ = self.plant.ros_state()
        return z <= 0.02 and abs(vz) < 0.1

    def advance(self, h, thrust, pitch_acc, roll_acc):
        """
        Advance ``h`` s with ``thrust`` / weight and the angular accelerations [rad/s^2, FRD].

        The plane motion by model (2); then the ground, the drag through the air and the
        ground zone's creep; then the cross-plane axis.
        """
        _, _, z, _, pitch, _ = self.plant.ros_state()
        roll = self._roll[0]
        self.time += h
        self._wander_step(h)
        drag = self._drag(h, thrust, z)
        u1 = thrust * math.cos(roll)
        self.u = (u1, -pitch_acc)
        self.plant.command(self.plant.t, u1, -pitch_acc)
        self.plant.advance(h)
        cfg = self.config
        airborne = z > 0.0 or thrust * math.cos(pitch) * math.cos(roll) > 1.0
        xp, vxp, yp, vyp, th, w = self.plant.state
        if not airborne and yp <= 0.0:
            # on its legs: the ground holds the attitude level and the vehicle in place
            th, w, vxp = 0.0, 0.0, 0.0
            self._roll = [0.0, 0.0]
            self._creeping = True
        else:
            vxp -= drag[0] * h / frames.GRAVITY          # x_p = -x / g, y_p = z / g
            vyp -= drag[2] * h / frames.GRAVITY          # drag[2] is down, y_p up
            height = yp * frames.GRAVITY
            creeping = self._creeping and height < cfg.ground_zone
            if creeping:
                # SITL's quad creeps off the ground before it flies free (measured), held
                # in place meanwhile: in 3 m/s of wind it moved 2 cm while it crept
                vyp -= (cfg.ground_spring * height + cfg.ground_damping * vyp
                        * frames.GRAVITY) * h / frames.GRAVITY
                vxp = 0.0
            else:
                self._creeping = False
        self.plant.state = (xp, vxp, yp, vyp, th, w)
        # the cross-plane axis: roll tilts the thrust across the plane
        self._gust_step(h)
        if airborne and not (self._creeping and yp * frames.GRAVITY < cfg.ground_zone):
            accel = (frames.GRAVITY * thrust * math.sin(roll) * math.cos(pitch)
                     + cfg.cross_disturbance + self._gust + drag[1])
            self._roll[1] += roll_acc * h
            self._roll[0] += self._roll[1] * h
            self._cross[1] += accel * h
            self._cross[0] += self._cross[1] * h
        else:
            self._cross[1] = 0.0

    def _drag(self, h, thrust, z):
        """
        Return the drag's acceleration (forward, right, down) [m/s^2] in the plane's frame.

        SITL's: on the velocity through the air, per body axis (see the module docstring).
        """
        cfg = self.config
        _, vx, _, vz, pitch, _ = self.plant.ros_state()
        north, east, down = self.wind.step(self.time, h, max(z, 0.0), self.on_ground(),
                                           self._rng)
        c, s = math.cos(cfg.yaw), math.sin(cfg.yaw)
        air = (vx - (north * c + east * s), self._cross[1] - (-north * s + east * c),
               -vz - down)                   # the vehicle through the air: fwd, right, down
        # body axes (FRD) in the plane's frame, yaw 0: R = Ry(theta) Rx(phi), theta nose up
        theta, phi = -pitch, self._roll[0]
        ct, st, cp, sp = math.cos(theta), math.sin(theta), math.cos(phi), math.sin(phi)
        rot = ((ct, st * sp, st * cp), (0.0, cp, -sp), (-st, ct * sp, ct * cp))
        if not cfg.drag_through_rotors:
            # PX4's SIH: -SIH_KDV v in the world frame, whatever the thrust and attitude
            return tuple(-cfg.drag * v if i < 2 else -cfg.vertical_drag * v
                         for i, v in enumerate(air))
        body = [sum(rot[i][j] * air[i] for i in range(3)) for j in range(3)]   # R^T air
        momentum = math.sqrt(max(thrust, 0.0))
        coef = (cfg.drag * momentum, cfg.drag * momentum, cfg.vertical_drag * momentum)
        force = [-(k * v + cfg.quadratic_drag * abs(v) * v) for k, v in zip(coef, body)]
        return tuple(sum(rot[i][j] * force[j] for j in range(3)) for i in range(3))

    def _gust_step(self, h):
        """Advance the cross-plane gust, a random walk that fades over 20 s (no SITL wind)."""
        self._gust += self.config.cross_gust * math.sqrt(h) * self._rng.gauss(0.0, 1.0)
        self._gust *= math.exp(-h / 20.0)


def wind_config(config):
    """Return the wind.WindConfig of the vehicle parameters ``wind_*`` (SIM_WIND_*)."""
    return WindConfig(speed=config.wind_speed, direction=config.wind_direction,
                      turbulence=config.wind_turbulence, tc=config.wind_tc,
                      wind_type=config.wind_type, type_alt=config.wind_type_alt)
