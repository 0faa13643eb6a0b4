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
The hover-thrust estimate: what throttle output holds the real vehicle up.

The paper's altitude law (4)-(5) assumes u1 = thrust / weight, so u1 = 1 must mean hover.
It has no integral action (a2 = 0.04: a thrust error of 1 % leaves z off by about
2.5 m), and observer (66) turns the same error into a velocity bias.  A real autopilot
in a manual-throttle mode does not know its hover throttle (ArduCopter learns
MOT_THST_HOVER only in modes with automatic throttle; SITL hovers near 0.34 against
copter.parm's 0.39) and the battery moves it during a flight.  So the bridge estimates
it online, in the spirit of PX4's mc_hover_thrust_estimator, and commands
``throttle output = u1 * hover``.

Model.  With the vertical thrust command ``k`` (the throttle output, times cos(tilt)
where the autopilot does not compensate the tilt itself) the vertical acceleration is
``vz' = g (k b - 1) - vertical_drag vz`` with ``b = 1 / hover``; the drag term is the
rotors' momentum drag (SITL's quad: about 0.36 /s, so a climb at 1 m/s costs as much
as 3.7 % of thrust).  A two-state Kalman filter on ``[vz, b]`` (linear, since k is
known) predicts with the command in force ``thrust_delay`` ago and corrects with each
measured vz; ``b`` is a random walk, so the estimate follows slow changes (battery) and
converges within seconds.  An innovation beyond ``gate`` sigma (an estimator reset, a
bump) resets vz and teaches b nothing.

Rules:

- seeded from the autopilot's own parameter (MOT_THST_HOVER / MPC_THR_HOVER), bounded
  to ``seed * (1 -+ bound)``;
- on the ground it learns nothing (the vehicle cannot move), so from the ground it runs
  a take-off search instead: the estimate starts at ``search_start * seed`` (below any
  plausible hover, so the vehicle cannot leap) and rises by ``search_rate * seed`` per
  second.  Lift-off is ``liftoff_height``
  above the ground with a climb: 0.25 m, above the 0.13 m in which SITL's quad creeps
  before it flies free (measured: at 5 % above hover it rose at 2 to 7 cm/s to
  0.13 m, then leapt to 1.3 m/s).  The filter starts from the search value then, and
  the climb the search leaves is stopped before the controller's u1 is passed on
  (``thrust``);
- started in the air (a safety pilot flew the vehicle up and the bridge is enabled
  there), the filter starts at once from the seed and the motion the pilot left (a
  climb, a sink) is stopped the same way before u1 is passed on;
- frozen (vz still tracked, b kept) when the command is saturated or beyond
  ``freeze_tilt``; within ``ground_band`` of the ground it may only rise, for at most
  ``reland_time``: the ground holds a vehicle up (which the filter would take for a
  lower hover), but a vehicle that sinks there is short of thrust, and the filter is the
  altitude law's only integral action (0.4 % of hover is a metre of z).  PX4 SIH: the
  search lifted off 7.5 % above hover, the filter undershot to 2.5 % below it in the
  first second (EKF2's height lags SIH's by 0.1-0.15 m at lift-off), recovered while
  the vehicle sank, and froze 0.5-0.7 % low as it entered the band, so the vehicle
  settled back down: twice in five flights, two or three take-offs and 25 s;
- lift-off and the ground band are judged by the height a downward range sensor
  measures, where the autopilot streams one (``ground``): PX4 SIH's EKF2 read 0.16-0.38 m
  above the ground for up to 15 s with the vehicle back on it after a low bounce, so
  the filter, outside the band by the position, took the ground's support for a lower
  hover (4-7 % low for 20 s in one flight) and the vehicle sat there;
- back on the ground (after a start there: within ``ground_band`` of it for
  ``reland_time``), the vehicle did not fly on the estimate: the take-off search runs
  again from it (PX4 SIH: with its velocity off by 0.09 m/s rms, an estimate learnt in
  the first seconds after lift-off was once 1 % low and set the vehicle back down);
- ``enabled = False`` keeps the seed (the paper's assumption: the parameter is right).

Pure: time is an argument, no clock is read.
"""

from collections import deque
from dataclasses import dataclass
import math

from pvtol_bridge import kalman

GRAVITY = 9.80665
#: [m] a range sensor's height further than this from the position's is not believed (a
#: stuck sensor must not hold a climbing vehicle in the ground band; EKF2 was 0.7 m off)
RANGE_AGREEMENT = 1.0
#: The arrest hands over once the estimate moved less than this fraction of itself over
#: the last SETTLED_WINDOW [s] (with the climb stopped).
SETTLED = 0.002
SETTLED_WINDOW = 1.0


@dataclass(frozen=True)
class HoverConfig:
    """Settings of the estimate (bridge parameters ``hover_*``, ``thrust_delay``)."""

    enabled: bool = True
    bound: float = 0.4            #: the estimate stays in seed * (1 -+ bound)
    search_start: float = 0.75    #: take-off search starts at this fraction of the seed
    search_rate: float = 0.04     #: and rises by this fraction of the seed per second
    liftoff_height: float = 0.25  #: [m] above the ground (with a climb): airborne
    ground_band: float = 0.15     #: [m] above the ground: frozen
    thrust_delay: float = 0.05    #: [s] from the command to the thrust
    vertical_drag: float = 0.3    #: [1/s] vz' = g (k b - 1) - vertical_drag vz
    arrest_gain: float = 1.5      #: [1/s] after lift-off (or in the air) the climb is stopped
    drag_compensation: bool = True  #: add vertical_drag vz / g to u1 (model (2) has none)
    gate: float = 5.0             #: innovations beyond this many sigma teach nothing
    accel_noise: float = 0.2      #: [m/s^2/sqrt(Hz)] unmodelled vertical acceleration
    drift: float = 0.05           #: [1/sqrt(s)] random walk of b, relative
    velocity_noise: float = 0.02  #: [m/s] of the measured vz
    initial_std: float = 0.1      #: relative std of the seed (in the air) or of lift-off
    freeze_tilt: float = math.radians(35.0)
    reland_time: float = 2.0      #: [s] near the ground this long after lift-off: search again
    saturation: tuple = (0.05, 0.95)   #: throttle outputs beyond these are saturated

    def __post_init__(self):
        """Refuse settings that cannot work, with the reason."""
        for name in ('bound', 'search_start', 'search_rate', 'liftoff_height', 'ground_band',
                     'accel_noise', 'drift', 'velocity_noise', 'initial_std'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f'hover estimate: {name} must be positive, got {value!r}')
        if not self.bound < 1.0:
            raise ValueError(f'hover estimate: bound {self.bound} must be below 1')
        for name in ('thrust_delay', 'vertical_drag'):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0.0):
                raise ValueError(f'hover estimate: {name} must not be negative')
        if not self.ground_band < self.liftoff_height:
            raise ValueError('hover estimate: ground_band must be below liftoff_height')


class HoverEstimator:
    """
    Kalman filter on [vz, 1 / hover] with a take-off search; see the module docstring.

    Call ``start`` when the bridge starts driving, ``command`` with every throttle
    output it sends, and ``measure`` with every vertical velocity it receives.
    ``airborne`` tells whether the vehicle has left the ground (after a start on the
    ground; with the estimate off too), for the parts of the bridge that must not act
    on a vehicle the ground holds.
    """

    def __init__(self, config=None, seed=0.35):
        self.config = config or HoverConfig()
        self.seed = seed
        self.phase = 'idle'          #: idle, search, air, fixed
        self.arresting = False       #: lifted off or started in the air: stopping the climb
        self._arrest_since = None
        self._trace = deque()        #: (time, hover) during the arrest, the last window
        self.frozen = ''             #: why b is not being updated ('' when learning)
        self._x = [0.0, 1.0 / seed]
        self._p = [[1.0, 0.0], [0.0, 0.0]]
        self._t = None
        self._commands = deque(maxlen=200)   #: (time, vertical thrust command k)
        self._search = (0.0, 0.0)    #: (search value, time it was last advanced)
        self._z_ground = None
        self.airborne = True         #: False from a start on the ground until lift-off
        self.samples = 0
        self.outliers = 0
        self.relandings = 0          #: times the search ran again (back on the ground)
        self._low_since = None
        self._band_b = None          #: b when the vehicle entered the ground band

    # ----------------------------------------------------------------- state

    @property
    def low(self):
        """Return the lowest hover throttle the estimate may take."""
        return self.seed * (1.0 - self.config.bound)

    @property
    def high(self):
        """Return the highest hover throttle the estimate may take."""
        return min(0.95, self.seed * (1.0 + self.config.bound))

    def hover(self, now):
        """Return the throttle output that is taken to hover at ``now``."""
        if self.phase in ('idle', 'fixed'):
            return self.seed
        if self.phase == 'search':
            return self._advance_search(now)
        return 1.0 / self._x[1]

    def _advance_search(self, now):
        value, last = self._search
        if now > last:
            value = min(value + self.seed * self.config.search_rate * (now - last), self.high)
            self._search = (value, now)
        return value

    def thrust(self, now, u1, vz):
        """
        Return the thrust to command, as a multiple of hover, for the paper's ``u1``.

        In the take-off search: 1 (the search value is the command).  Just after
        lift-off or a start in the air, the climb the search (or the pilot) leaves
        (SITL leaps to over 1 m/s out of its ground zone; the paper's soft altitude
        law would overshoot metres) is stopped first, ``1 - arrest_gain vz / g``,
        until |vz| < 0.1 m/s with the estimate settled (it moved less than
        ``SETTLED`` of hover over the last ``SETTLED_WINDOW``; at least 1 s, at most 8 s;
        the filter's own std cannot tell: its steady state, set by the drift it assumes,
        is about 3 % of hover, and a rule that asked for 0.5 % held every arrest for the
        8 s, ArduCopter SITL's too); then
        the controller's u1, plus ``vertical_drag vz / g`` so that the rotors' drag on
        the climb does not reach model (2), which has none.
        """
        cfg = self.config
        if self.phase == 'search':
            return 1.0
        if self.phase != 'air' or not math.isfinite(vz):
            return u1
        if self.arresting:
            if self._arrest_since is None:
                self._arrest_since = now
            held = now - self._arrest_since
            self._trace.append((now, self.hover(now)))
            if (abs(vz) < 0.1 and held > 1.0 and self._steady(now)) or held > 8.0:
                self.arresting = False
            else:
                return min(1.1, max(0.7, 1.0 - cfg.arrest_gain * vz / GRAVITY))
        if cfg.drag_compensation:
            return u1 + cfg.vertical_drag * max(-3.0, min(3.0, vz)) / GRAVITY
        return u1

    def _steady(self, now):
        """Whether the estimate moved less than SETTLED of itself over the last window."""
        trace = self._trace
        while len(trace) > 1 and trace[1][0] <= now - SETTLED_WINDOW:
            trace.popleft()
        if not trace or trace[0][0] > now - SETTLED_WINDOW:
            return False                # not a window's worth of the arrest yet
        values = [h for _, h in trace]
        return max(values) - min(values) < SETTLED * values[-1]

    def std(self):
        """Return the standard deviation of the hover estimate (0 when not estimating)."""
        if self.phase != 'air':
            return 0.0
        b = self._x[1]
        return math.sqrt(max(self._p[1][1], 0.0)) / (b * b)

    # -------------------------------------------------------------- requests

    def start(self, now, seed, on_ground, z, vz):
        """
        Start estimating at ``now`` from the autopilot's hover parameter ``seed``.

        ``on_ground``: the vehicle sits on the ground (the bridge held the throttle at
        minimum), so a take-off search runs first; otherwise the filter starts at once.
        ``z`` [m, up] is taken as the ground height when on the ground.
        """
        if not (math.isfinite(seed) and 0.0 < seed < 1.0):
            raise ValueError(f'hover seed {seed!r} must be in (0, 1)')
        cfg = self.config
        self.seed = seed
        self._commands.clear()
        self._t = now
        self.samples = 0
        self.frozen = ''
        self.airborne = not on_ground
        self._z_ground = z if on_ground else None
        if not cfg.enabled:
            self.phase = 'fixed'
            return
        if on_ground:
            self.phase = 'search'
            self._search = (seed * cfg.search_start, now)
            self.frozen = 'on the ground: take-off search'
            return
        self._begin_filter(seed, vz)
        self.arresting, self._arrest_since = True, None    # the pilot's climb or sink
        self._trace.clear()

    def stop(self):
        """Stop estimating (the bridge stopped driving)."""
        self.phase = 'idle'
        self.arresting = False

    def _begin_filter(self, hover, vz):
        cfg = self.config
        b = 1.0 / hover
        self.phase = 'air'
        self._x = [vz, b]
        self._p = [[cfg.velocity_noise ** 2, 0.0], [0.0, (cfg.initial_std * b) ** 2]]
        self._band_b = None          # a new estimate: the band's bound is its own

    # ----------------------------------------------------------------- input

    def command(self, now, k):
        """Record the vertical thrust command ``k`` (throttle output units) sent at ``now``."""
        if math.isfinite(k):
            self._commands.append((now, k))

    @property
    def last_command(self):
        """Return the last vertical thrust command recorded, or None."""
        return self._commands[-1][1] if self._commands else None

    def _command_at(self, t):
        """Return the command in force at ``t`` (the first one before any was sent)."""
        # Newest first: the sample's time is near the end of the (time-ordered) history.
        for time_sent, value in reversed(self._commands):
            if time_sent <= t:
                return value
        return self._commands[0][1] if self._commands else None

    def measure(self, now, z, vz, tilt, height=None):
        """
        Take a vertical position ``z`` [m, up] and velocity ``vz`` [m/s, up] at ``now``.

        ``tilt`` [rad] is the vehicle's tilt from vertical (for the freeze rule).
        ``height`` [m]: the height above the ground a range sensor measured (``ground``),
        if any; it, not ``z``, then tells lift-off and the ground band, unless the two
        differ by more than ``RANGE_AGREEMENT``.
        Non-finite samples and samples out of time order are ignored.
        """
        if not (math.isfinite(now) and math.isfinite(z) and math.isfinite(vz)
                and math.isfinite(tilt)):
            return
        position = z - self._z_ground if self._z_ground is not None else None
        if height is None or not math.isfinite(height) \
                or position is not None and abs(height - position) > RANGE_AGREEMENT:
            height = position           # no range, or one the position says is wrong
        if not self.airborne:
            if not (height > self.config.liftoff_height and vz > 0.0):
                return
            self.airborne = True
            if self.phase == 'search':
                self._begin_filter(self.hover(now), vz)
                self.arresting, self._arrest_since = True, None
                self._trace.clear()
                self._t = now
                self.frozen = ''
                return
        if self.phase != 'air':
            return
        if self._t is not None and now <= self._t:
            return
        dt = now - self._t if self._t is not None else 0.0
        self._t = now
        k = self._command_at(now - self.config.thrust_delay)
        self.frozen = self._freeze_reason(height, tilt, k)
        in_band = self.frozen == 'near the ground'
        counting = in_band and not self.arresting
        if not counting:
            self._low_since = None
        elif self._low_since is None:
            self._low_since = now
        landed = counting and now - self._low_since >= self.config.reland_time
        if not in_band:
            self._band_b = None
        elif self._band_b is None:
            self._band_b = self._x[1]       # the estimate may rise from here, not fall
        self._predict(dt, k if k is not None else self.hover(now))
        self._correct(vz, learn=not self.frozen, rise_only=in_band and not landed)
        self.samples += 1
        if landed:
            self._search_again(now)

    def _search_again(self, now):
        """Back on the ground: run the take-off search again from the estimate."""
        self._search = (1.0 / self._x[1], now)
        self.phase = 'search'
        self.airborne = False
        self.frozen = 'back on the ground: take-off search'
        self.relandings += 1
        self._low_since = None

    def _freeze_reason(self, height, tilt, k):
        cfg = self.config
        if k is None:
            return 'no command yet'
        if height is not None and height < cfg.ground_band:
            return 'near the ground'
        if abs(tilt) > cfg.freeze_tilt:
            return 'tilted'
        if not cfg.saturation[0] < k < cfg.saturation[1]:
            return 'throttle saturated'
        return ''

    # ---------------------------------------------------------------- filter

    def _predict(self, dt, k):
        if dt <= 0.0:
            return
        cfg = self.config
        b = self._x[1]
        # vz+ = a vz + g (k b - 1) dt
        self._x, self._p = kalman.predict(self._x, self._p, 1.0 - cfg.vertical_drag * dt,
                                          GRAVITY * k * dt, -GRAVITY * dt,
                                          cfg.accel_noise ** 2 * dt, (cfg.drift * b) ** 2 * dt)

    def _correct(self, vz_measured, learn, rise_only=False):
        """
        Correct with a measured vz.

        ``rise_only``: learn, but never below the estimate at the band's entry (b never
        above it): the ground may be what holds the vehicle up.  The bound, not a choice
        of which innovations to learn from, so that noise does not ratchet it up.
        """
        cfg = self.config
        self._x, self._p, outlier = kalman.correct(self._x, self._p, vz_measured,
                                                   cfg.velocity_noise ** 2, cfg.gate,
                                                   learn or rise_only)
        if rise_only and self._band_b is not None:     # (its variance shrinks as if learnt)
            self._x[1] = min(self._x[1], self._band_b)
        self.outliers += outlier
        b_low, b_high = 1.0 / self.high, 1.0 / self.low
        self._x[1] = min(max(self._x[1], b_low), b_high)

    def status(self, now):
        """Return the estimate's state for /diagnostics."""
        return {
            'hover_phase': 'arrest' if self.arresting else self.phase,
            'hover_estimate': self.hover(now),
            'hover_std': self.std(),
            'hover_seed': self.seed,
            'hover_frozen': self.frozen,
        }
