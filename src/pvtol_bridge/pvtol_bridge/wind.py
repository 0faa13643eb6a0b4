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
The wind estimate: the steady horizontal force that is not the controller's.

Model (2) flies in still air with no drag, so the paper's x law (65) has no integral and
its outer saturation (d = 0.03) lets a position error ask for only about d g = 0.3 m/s^2.
A real vehicle in wind feels the drag of the air moving past it, c (w - v), with
c = ``horizontal_drag`` (SITL's quad: 0.3 /s; 3 m/s of wind is about 1 m/s^2, three times
what the law can ask), and any trim error adds its own steady force.  So for each
horizontal axis, along the flight plane (x) and across it (y), the bridge estimates

    v' = g tan(tilt) - c v + f

the force ``f`` [m/s^2] that the measured tilt (of the thrust, trim removed) and the
drag of the ground speed do not explain: c w for a wind w, plus trim.  A two-state
Kalman filter on [v, f] per axis, like the hover estimate on the vertical motion
(``hover``): predicted with the measured tilt, corrected with each measured velocity,
``f`` a random walk (``drift``), so a gust is followed within seconds.  It starts from
what it sees (``start``): a vehicle flown steadily, v' = 0, so f = c v - g tan(tilt).
``learn`` False keeps f (the bridge learns on the ground too: there the vehicle stands
still and level, which teaches f = 0, and in the ground zone of a take-off it drifts
free and teaches the wind before lift-off).

The bridge cancels the estimate: it adds the tilt atan(-f / g) to what it asks the
autopilot, and takes it off the pitch the controller sees, so the controller sees
model (2) in still air (``telemetry``, ``adapter``); the out-of-plane hold adds the
across axis's.  That tilt is bounded (``tilt_limit``, half of ANGLE_MAX by default);
at the bound ``limited`` says the wind is beyond what the bridge can hold, and the
remainder is the controller's to fight, as a disturbance of model (2).  ``wind`` is the
wind [m/s] along +x (blowing along the heading) and +y (toward the right) that pushes a
still vehicle with f, when the trim is right: f = c w + q w |w| solved for w
(``quadratic`` q: the body's drag, 0 for linear drag alone), shown as its mean and
standard deviation over the last ``SHOWN_TIME`` seconds: the filter follows gusts
within a second, so its own value moves with every gust of turbulence.  Pure: time
is an argument.
"""

from dataclasses import dataclass
import math

from pvtol_bridge import kalman
from pvtol_bridge.hover import GRAVITY

AXES = ('along', 'across')
SHOWN_TIME = 5.0        #: [s] the shown wind is the mean (and std) over about this long


@dataclass(frozen=True)
class WindConfig:
    """Settings of the estimate (bridge parameters ``wind_*``, ``horizontal_drag``)."""

    enabled: bool = True
    drag: float = 0.3                       #: [1/s] c of v' = g tan(tilt) - c v + f
    quadratic: float = 0.0                  #: [1/m] q: a wind w pushes c w + q w |w|
    tilt_limit: float = math.radians(15.0)  #: [rad] the largest compensating tilt
    drift: float = 2.0                      #: [m/s^2/sqrt(s)] random walk of f
    accel_noise: float = 0.15               #: [m/s^2/sqrt(Hz)] unmodelled acceleration
    velocity_noise: float = 0.03            #: [m/s] of the measured velocity
    initial_std: float = 0.3                #: [m/s^2] of f at the start
    gate: float = 5.0                       #: innovations beyond this many sigma teach nothing

    def __post_init__(self):
        """Refuse settings that cannot work, with the reason."""
        for name in ('tilt_limit', 'drift', 'accel_noise', 'velocity_noise', 'initial_std',
                     'gate'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f'wind estimate: {name} must be positive, got {value!r}')
        for name in ('drag', 'quadratic'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f'wind estimate: {name} must not be negative, got {value!r}')
        if self.tilt_limit >= 1.2:
            raise ValueError(f'wind estimate: tilt_limit {math.degrees(self.tilt_limit):.0f} '
                             'degrees must be below 69 (wind_tilt_limit times angle_max)')


class AxisFilter:
    """Kalman filter on [v, f] of one axis (``kalman``): v' = a - c v + f, a the tilt's."""

    def __init__(self, config):
        self.config = config
        self.x = [0.0, 0.0]
        self.p = [[config.velocity_noise ** 2, 0.0], [0.0, config.initial_std ** 2]]
        self.outliers = 0

    def start(self, v, force):
        """Start at velocity ``v`` [m/s] and force ``force`` [m/s^2]."""
        cfg = self.config
        self.x = [v, force]
        self.p = [[cfg.velocity_noise ** 2, 0.0], [0.0, cfg.initial_std ** 2]]

    def predict(self, dt, accel):
        """Advance ``dt`` s with the tilt's acceleration ``accel`` [m/s^2] held."""
        if dt <= 0.0:
            return
        cfg = self.config
        # v+ = (1 - c dt) v + dt f + accel dt
        self.x, self.p = kalman.predict(self.x, self.p, 1.0 - cfg.drag * dt, dt, accel * dt,
                                        cfg.accel_noise ** 2 * dt, cfg.drift ** 2 * dt)

    def correct(self, v_measured, learn):
        """Take a measured velocity; ``learn`` False keeps f (the ground holds the vehicle)."""
        cfg = self.config
        self.x, self.p, outlier = kalman.correct(self.x, self.p, v_measured,
                                                 cfg.velocity_noise ** 2, cfg.gate, learn)
        self.outliers += outlier

    @property
    def force(self):
        """Return the estimated force [m/s^2]."""
        return self.x[1]

    @property
    def force_std(self):
        """Return the standard deviation of the force [m/s^2]."""
        return math.sqrt(max(self.p[1][1], 0.0))


class WindEstimator:
    """The estimate along and across the plane; see the module docstring."""

    def __init__(self, config=None):
        self.config = config or WindConfig()
        self.filters = (AxisFilter(self.config), AxisFilter(self.config))
        self.running = False
        self._t = None
        self.samples = 0
        self._shown = [[0.0, 0.0], [0.0, 0.0]]   #: per axis: mean of w, mean of w^2

    def configure(self, config):
        """Take new settings; the estimate so far is kept."""
        self.config = config
        for axis in self.filters:
            axis.config = config

    def start(self, now, velocity, tilt):
        """
        Start at ``now`` from what the vehicle shows: ``velocity`` (along, across) [m/s].

        ``tilt`` (along, across) [rad]: the thrust's tilt that accelerates toward +x, +y.
        The vehicle is taken to be flown steadily, so each force starts at c v - g tan(tilt).
        """
        self._t = now
        self.samples = 0
        self.running = self.config.enabled
        c = self.config.drag
        for axis, v, angle in zip(self.filters, velocity, tilt):
            steady = c * v - GRAVITY * math.tan(angle) if self.running else 0.0
            axis.start(v, steady if math.isfinite(steady) else 0.0)
        self._shown = [[w, w * w] for w in (self.instant(0), self.instant(1))]

    def stop(self):
        """Stop estimating (the bridge stopped driving); the compensation goes to 0."""
        self.running = False

    def measure(self, now, velocity, tilt, learn=True):
        """
        Take the velocities (along, across) [m/s] and tilts [rad] of a sample at ``now``.

        ``learn`` False (near the ground) tracks the velocities and keeps the forces.
        Non-finite samples and samples out of time order are ignored.
        """
        if not self.running or not all(map(math.isfinite, (now, *velocity, *tilt))):
            return
        if self._t is not None and now <= self._t:
            return
        if any(abs(angle) >= 1.2 for angle in tilt):
            return                      # beyond 70 degrees tan() explains nothing
        dt = now - self._t if self._t is not None else 0.0
        self._t = now
        for axis, v, angle in zip(self.filters, velocity, tilt):
            axis.predict(dt, GRAVITY * math.tan(angle))
            axis.correct(v, learn)
        k = min(1.0, dt / SHOWN_TIME)
        for i, shown in enumerate(self._shown):
            w = self.instant(i)
            if math.isfinite(w):
                shown[0] += (w - shown[0]) * k
                shown[1] += (w * w - shown[1]) * k
        self.samples += 1

    def force(self, i):
        """Return the estimated force [m/s^2] of axis ``i`` (0 along, 1 across); 0 if off."""
        return self.filters[i].force if self.running else 0.0

    def tilt(self, i):
        """Return the tilt [rad] that cancels axis ``i``'s force, within ``tilt_limit``."""
        limit = self.config.tilt_limit
        return max(-limit, min(limit, math.atan(-self.force(i) / GRAVITY)))

    def compensated(self, i):
        """Return the force [m/s^2] the bounded tilt cancels: -g tan(``tilt``)."""
        return -GRAVITY * math.tan(self.tilt(i))

    @property
    def limited(self):
        """Whether an axis needs more tilt than ``tilt_limit`` (the wind is beyond it)."""
        limit = self.config.tilt_limit
        return self.running and any(abs(math.atan(self.force(i) / GRAVITY)) > limit
                                    for i in (0, 1))

    def instant(self, i):
        """Return the wind [m/s] of axis ``i`` now: c w + q w |w| = f solved (nan: no drag)."""
        c, q = self.config.drag, self.config.quadratic
        if not c:
            return math.nan
        f = self.force(i)
        return f / c if not q else math.copysign(
            (math.sqrt(c * c + 4.0 * q * abs(f)) - c) / (2.0 * q), f)

    def wind(self, i):
        """Return (wind, std) [m/s] of axis ``i`` over the last ``SHOWN_TIME`` s (nan: no drag)."""
        if not self.config.drag:
            return math.nan, math.nan
        if not self.running:
            return 0.0, 0.0
        mean, square = self._shown[i]
        return mean, math.sqrt(max(square - mean * mean, 0.0))

    def status(self):
        """Return the estimate's state for /diagnostics."""
        out = {'wind_estimation': 'on' if self.running else 'off'}
        for i, name in enumerate(AXES):
            w, std = self.wind(i)
            out[f'wind_{name}'] = w
            out[f'wind_{name}_std'] = std
            out[f'wind_tilt_{name}'] = self.tilt(i)
        out['wind_limited'] = self.limited
        return out
