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
Gain designer: gains the paper's proof covers for a given coupling, that fly fastest.

Run as ``python -m pvtol_control.core.design --out FILE [options]`` (``--help``).  Given
the coupling |eps| to tolerate, the largest pitch, the thrust range, the room (the
largest excursion allowed from a given initial tilt and setpoint step, and the largest
climb) and the delta of (56), it searches a1, a2 of (4)-(5), a, b, c, d of (65) and the
observer gains of (66) for the set that satisfies every constraint of the gain checker
(``gains.check_gains``: (10), (56), (31), (64), (70)) at that |eps| with every margin at
least delta, and settles fastest, measured with the batch simulator
(``pvtol_sim.batch``) and the settle bands of ``studies.settling``; it keeps only a set
that settles on the robustness map's grid (``pvtol_sim.analysis.MAP_GRID``) wherever
the paper's gains do.  It writes a params file in the format of config/paper.yaml whose
header says what it was designed for and what it achieved, and prints the paper's gains
and the designed ones side by side.

How it searches (deterministic: a fixed grid, no random numbers, no clock in the file):

1. Altitude, (4)-(5): a double root s^2 + a1 s + a2 = (s + p)^2, so c1 = c2 = p of (10).
   For a given a2 (what a climb asks of the thrust) the double root has the fastest slow
   pole, and it gives the smallest c_theta_bar of (15), c_theta_bar = 5 theta_bar, which
   the bound (64) and M of (43) grow with: distinct roots lose on both.  p is the largest
   of ``Search.poles`` for which u1 stays inside the thrust range on the climb and on
   the room's step (the batch simulator's u1; it grows with p).
2. Lateral, (65): for each c of a grid up to theta_bar = c + 2 delta <= min(pi/10, the
   largest pitch), b and a as small as (56) allows with margin delta (a larger a makes
   |eps| a, hence M and (64), worse, and buys no speed: the linear part of (65) does
   not depend on a, b, c, d), and d at the top of (or inside) the interval
   3M + 2 delta <= d <= (c - M - 2 delta) / 2 that (56) leaves; each set flown over the
   envelope (eps in {-|eps|, 0, |eps|} x initial pitch +-tilt, the room's setpoint step):
   the worst x settle time ranks it; it must settle, keep the excursion within the room,
   the pitch within the largest pitch and u1 within the thrust range.
3. The best few again with larger b and a and with the other observer gains of
   ``Search.observers`` (both axes alike), over the same envelope.
4. In rank order, the first set that settles on every cell of the robustness map where
   the paper's gains settle is the design.

The linear part of (65) (all saturations inactive) is
u2 = -(4 theta' + 6 theta - 4 x' - x) with x'' = -theta: four poles at -1 (in seconds:
only positions are normalized), whatever a, b, c, d.  So x cannot settle faster than that
chain does (about 11.6 s into the 1 cm band from the paper's -6 deg); a, b, c, d only
decide how much of the time the saturations slow it.  z has no such floor: p is limited
by the thrust range only.

Needs ``pvtol_sim`` (the batch simulator), imported when a search runs, as the launch
file needs its executables: install the three packages.
"""

import argparse
from dataclasses import dataclass, field, replace
import math
import sys

import numpy as np

from pvtol_control.core.gains import big_m, check_gains, format_report
from pvtol_control.nodes.configfiles import find_config
from pvtol_control.nodes.params import GAIN_NAMES
from pvtol_control.nodes.paramspec import ParamError
from pvtol_control.studies.settling import SETTLE_BANDS, settle_time

#: The coupling |eps| designed for when neither ``--epsilon`` nor the base file says.
DEFAULT_EPSILON = 0.02
#: Observer (66) gain pairs (k1, k2) the search tries, the paper's (4, 2) first.
OBSERVER_CHOICES = ((4.0, 2.0), (2.0, 1.0), (6.0, 9.0))
_NAMES = GAIN_NAMES


@dataclass(frozen=True)
class Spec:
    """What the gains are designed for: coupling, vehicle and room (SI units, radians)."""

    epsilon: float = DEFAULT_EPSILON    #: |eps| of (2) every constraint must hold at
    max_pitch: float = math.radians(15.0)   #: largest |pitch| allowed in the envelope
    thrust: tuple = (0.8, 1.2)          #: u1 = thrust / weight must stay within
    room: float = 1.5                   #: largest x excursion beyond the step's span [m]
    tilt: float = math.radians(6.0)     #: initial |pitch| of the envelope
    step: tuple = (0.0, 0.15)           #: setpoint relative to the start (x, z) [m]
    climb: float = 1.0                  #: largest climb the thrust range must cover [m]
    delta: float = 1e-3                 #: delta of (56); every margin must be >= delta
    vehicle: str = ''                   #: the calibration file the gains are flown with

    def lines(self):
        """Return the spec as readable lines, for the file's header."""
        start = (f'initial pitch +-{math.degrees(self.tilt):g} deg' if self.tilt > 0.0
                 else 'a level start')
        vehicle = ([f'vehicle: {self.vehicle} (fly with --mavlink-params {self.vehicle})']
                   if self.vehicle else [])
        return vehicle + [
            f'coupling |eps| <= {self.epsilon:g} (every constraint at this |eps|, '
            f'margins >= delta = {self.delta:g})',
            f'largest |pitch| {math.degrees(self.max_pitch):g} deg, thrust/weight in '
            f'[{self.thrust[0]:g}, {self.thrust[1]:g}] (also on a {self.climb:g} m climb)',
            f'room: |x| excursion <= {self.room:g} m from {start} and a setpoint step '
            f'of ({self.step[0]:g}, {self.step[1]:g}) m']


@dataclass(frozen=True)
class Search:
    """The search grid (``small`` for tests)."""

    poles: tuple = tuple(round(0.2 + 0.05 * i, 2) for i in range(57))   #: p of (s + p)^2
    c_step: float = 0.01        #: grid of c
    c_min: float = 0.05
    d_fractions: tuple = (1.0, 0.5)     #: where d sits in its interval (1: the top)
    ab_scales: tuple = (1.0, 1.25)      #: b = scale (2c + 2 delta), a = 2b + 2 delta
    observers: tuple = OBSERVER_CHOICES
    refine: int = 3             #: how many of the best lateral sets step 3 varies
    duration: float = 40.0      #: envelope runs [s]
    map_grid: tuple = None      #: (eps values, pitch0 [deg], duration); None: the map's

    @classmethod
    def small(cls):
        """Return a small search for tests: seconds, not a minute."""
        return cls(poles=(0.6, 1.0, 1.4, 1.8), c_step=0.04, c_min=0.1, d_fractions=(1.0,),
                   ab_scales=(1.0,), observers=OBSERVER_CHOICES[:2], refine=1,
                   duration=30.0,
                   map_grid=(np.linspace(-1.0, 1.0, 5), np.linspace(-30.0, 30.0, 5), 60.0))


@dataclass(frozen=True)
class Flown:
    """The worst over an envelope's trajectories (times in s, NaN: not settled)."""

    settle_x: float
    settle_z: float
    excursion: float            #: largest x beyond [min(x0, x_d), max(x0, x_d)] [m]
    max_pitch: float            #: [rad]
    u1_range: tuple             #: (lowest, highest) u1 commanded

    @property
    def settled(self):
        """Whether every trajectory settled in x and z."""
        return math.isfinite(self.settle_x) and math.isfinite(self.settle_z)


@dataclass
class Candidate:
    """A gain set and what it achieved."""

    gains: dict
    flown: Flown = None
    why_not: str = ''
    map_lost: int = None        #: map cells the paper settles and this does not
    map_settled: int = None

    def key(self, delta):
        """Return the sort key: worst x settle, worst z settle, then larger tolerance."""
        f = self.flown
        return (f.settle_x, f.settle_z, -tolerated_epsilon(self.gains, delta), f.excursion)


@dataclass
class Design:
    """The search's outcome: the design, the paper's gains flown alike, and the trail."""

    spec: Spec
    gains: dict
    flown: Flown
    nominal: Flown
    paper: dict
    paper_flown: Flown
    paper_nominal: Flown
    map_settled: int
    paper_map_settled: int
    map_cells: int
    linear: Flown = None        #: the nominal scenario with (65)'s saturations inactive
    evaluated: list = field(default_factory=list)


def _up(x):
    """Return x rounded up to 4 decimals, strictly above x."""
    return (math.floor(x * 1e4) + 1) / 1e4


def _down(x):
    """Return x rounded down to 4 decimals, strictly below x."""
    return (math.ceil(x * 1e4) - 1) / 1e4


def margins(gains, epsilon, delta):
    """Return {constraint: margin} of the gain checker at ``epsilon`` (the one place)."""
    return {c.name: c.margin for c in check_gains(gains, delta=delta, epsilon=epsilon).checks}


def covered(gains, epsilon, delta, margin=None):
    """Whether every constraint holds at ``epsilon`` with a margin >= ``margin`` (delta)."""
    floor = delta if margin is None else margin
    return all(m >= floor for m in margins(gains, epsilon, delta).values())


def tolerated_epsilon(gains, delta, margin=0.0, hi=1.0):
    """
    Return the largest |eps| at which every constraint holds (margin >= ``margin``).

    M of (43) and |eps| a of (64), (70) grow with |eps|, so the set that holds is an
    interval from 0; 0.0 when the constraints fail at eps = 0 already (the paper's gains).
    """
    if not covered(gains, 0.0, delta, margin):
        return 0.0
    lo = 0.0
    if covered(gains, hi, delta, margin):
        return hi
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if covered(gains, mid, delta, margin):
            lo = mid
        else:
            hi = mid
    return lo


def epsilon_64(gains, delta):
    """Return the |eps| the bound (64) alone allows: its right-hand side over a."""
    row = next(c for c in check_gains(gains, delta=delta).checks if c.equation == '(64)')
    return row.rhs / gains['a']


def altitude_gains(p):
    """Return (a1, a2) with s^2 + a1 s + a2 = (s + p)^2 (the double root of (10))."""
    return round(2.0 * p, 6), round(p * p, 6)


def lateral_gains(c, spec, a1, c1, d_fraction=1.0, ab_scale=1.0):
    """
    Return a, b, c, d with (56) holding with margin delta at |eps|, or None.

    b and a are the smallest (56) allows, times ``ab_scale`` for b; d sits at
    ``d_fraction`` of its interval 3M + 2 delta <= d <= (c - M - 2 delta) / 2.
    """
    dl = spec.delta
    b = _up(ab_scale * (2.0 * c + 2.0 * dl))
    a = _up(2.0 * b + 2.0 * dl)
    theta_bar = c + 2.0 * dl
    m = big_m(theta_bar, theta_bar, spec.epsilon * a, a1, c1)
    d_lo, d_hi = 3.0 * m + 2.0 * dl, (c - m - 2.0 * dl) / 2.0
    if d_hi <= d_lo:
        return None
    d = _down(d_lo + d_fraction * (d_hi - d_lo)) if d_fraction < 1.0 else _down(d_hi)
    return {'a': a, 'b': b, 'c': round(c, 6), 'd': max(d, _up(d_lo))}


class Flyer:
    """Flies gain sets with the batch simulator on the base file's timing and start."""

    def __init__(self, base_path, spec):
        from pvtol_sim import batch
        self._batch = batch
        self.base = batch.BatchSettings.from_file(base_path)
        self.spec = spec
        self.start = (self.base.sim['x0'], self.base.sim['z0'])

    def settings(self, gains, setpoint, sim=None):
        """Return BatchSettings: the base's, with ``gains`` and ``setpoint``."""
        g = dict(self.base.gains)
        g.update(gains)
        g['setpoint_x'], g['setpoint_z'] = setpoint
        return self._batch.BatchSettings(g, dict(self.base.sim if sim is None else sim))

    def fly(self, gains, eps_values, tilts, step=None, duration=40.0):
        """Fly every (eps, initial pitch) from the start to start + step; return the worst."""
        step = self.spec.step if step is None else step
        x0, z0 = self.start
        xd, zd = x0 + step[0], z0 + step[1]
        e, p = np.meshgrid(np.asarray(eps_values, float), np.asarray(tilts, float))
        r = self._batch.simulate(self.settings(gains, (xd, zd)), e.ravel(), p.ravel(),
                                 duration, record=True)
        t = [float(v) for v in r.t]
        sx, sz, exc = [], [], []
        lo, hi = min(x0, xd), max(x0, xd)
        for j in range(r.epsilon.size):
            xs = r.records['x'][:, j]
            zs = r.records['z'][:, j]
            tx = settle_time(t, [v - xd for v in xs.tolist()], SETTLE_BANDS['x'])
            tz = settle_time(t, [v - zd for v in zs.tolist()], SETTLE_BANDS['z'])
            sx.append(math.nan if tx is None or r.diverged[j] else tx)
            sz.append(math.nan if tz is None or r.diverged[j] else tz)
            beyond = np.maximum(lo - xs, xs - hi)
            exc.append(float(np.nanmax(np.maximum(beyond, 0.0))))
        u1 = r.records['u1']
        return Flown(_worst(sx), _worst(sz), max(exc), float(np.max(r.max_abs_pitch)),
                     (float(np.nanmin(u1)), float(np.nanmax(u1))))

    def envelope(self, gains, duration):
        """Fly the spec's envelope: eps in {-|eps|, 0, |eps|} x initial pitch +-tilt."""
        eps = self.spec.epsilon
        tilts = (-self.spec.tilt, self.spec.tilt) if self.spec.tilt > 0.0 else (0.0,)
        return self.fly(gains, (-eps, 0.0, eps) if eps > 0.0 else (0.0,), tilts,
                        duration=duration)

    def nominal(self, gains, duration=60.0):
        """Fly the nominal scenario: eps = 0, initial pitch -tilt (the paper's sign)."""
        return self.fly(gains, (0.0,), (-self.spec.tilt,), duration=duration)

    def linear(self, gains, duration=60.0):
        """Fly the nominal scenario with saturations that never act: (65)'s linear part."""
        return self.nominal(dict(gains, a=100.0, b=100.0, c=100.0, d=100.0), duration)

    def map_settled(self, gains, grid):
        """Return the robustness map's cells that settle (a bool array), the paper's run."""
        from pvtol_sim import analysis
        eps_values, pitch0_deg, duration = grid
        settings = self._batch.BatchSettings.from_file(find_config('paper.yaml'))
        g = dict(settings.gains)
        g.update(gains)
        run = analysis.run_grid(self._batch.BatchSettings(g, settings.sim), eps_values,
                                pitch0_deg, duration, controllers=('nested',))
        return ~run['nested'].failed


def _worst(values):
    return math.nan if any(not math.isfinite(v) for v in values) else max(values)


def _within(flown, spec):
    """Return why a flown envelope breaks the spec, or ''."""
    if not flown.settled:
        return 'does not settle'
    if flown.excursion > spec.room:
        return f'excursion {flown.excursion:.3f} m > room {spec.room:g} m'
    if flown.max_pitch > spec.max_pitch + 1e-9:
        return f'pitch {math.degrees(flown.max_pitch):.2f} deg > largest pitch'
    lo, hi = flown.u1_range
    if lo < spec.thrust[0] or hi > spec.thrust[1]:
        return f'u1 in [{lo:.3f}, {hi:.3f}] leaves the thrust range'
    return ''


def _map_grid(search):
    if search.map_grid is not None:
        return search.map_grid
    from pvtol_sim import analysis
    return analysis.map_grid()


def choose_altitude(flyer, spec, search, lateral):
    """Return (a1, a2): the fastest double root whose u1 stays in the thrust range."""
    x0, z0 = flyer.start

    def fits(p):
        a1, a2 = altitude_gains(p)
        g = dict(lateral, a1=a1, a2=a2)
        for step in ((0.0, spec.climb), spec.step):
            flown = flyer.fly(g, (0.0,), (0.0,), step=step, duration=search.duration)
            lo, hi = flown.u1_range
            if not (flown.settled and lo >= spec.thrust[0] and hi <= spec.thrust[1]):
                return False
        return True

    poles = sorted(search.poles)
    if not fits(poles[0]):
        raise ParamError(f'no altitude pole of the grid keeps u1 within '
                         f'{spec.thrust} on a {spec.climb:g} m climb')
    lo, hi = 0, len(poles) - 1          # u1's peak grows with p: bisect the grid
    if fits(poles[hi]):
        return altitude_gains(poles[hi])
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if fits(poles[mid]):
            lo = mid
        else:
            hi = mid
    return altitude_gains(poles[lo])


def design(spec, base_path=None, search=None, log=None):
    """Search the gains for ``spec`` (see the module doc); return a ``Design``."""
    search = search or Search()
    say = log or (lambda line: None)
    base_path = base_path or find_config('paper.yaml')
    flyer = Flyer(base_path, spec)
    paper = {k: flyer.base.gains[k] for k in _NAMES}
    a1, a2 = choose_altitude(flyer, spec, search, paper)
    c1 = 0.5 * a1
    say(f'altitude: a1 = {a1:g}, a2 = {a2:g} (double root at -{c1:g})')
    top = largest_c(spec, a1, c1)
    if top is None:
        raise ParamError(f'no c satisfies (56), (31) and (64) at |eps| = {spec.epsilon:g}: '
                         'the coupling is too large for the proof')
    cs = [round(top - i * search.c_step, 4)
          for i in range(int((top - search.c_min) / search.c_step) + 1)]
    evaluated = []

    def consider(lat, obs):
        gains = dict(lat, a1=a1, a2=a2, k11=obs[0], k12=obs[1], k21=obs[0], k22=obs[1])
        cand = Candidate(gains)
        evaluated.append(cand)
        if not covered(gains, spec.epsilon, spec.delta):
            cand.why_not = 'a constraint fails'
            return None
        cand.flown = flyer.envelope(gains, search.duration)
        cand.why_not = _within(cand.flown, spec)
        return None if cand.why_not else cand

    lateral = []
    for c in cs:
        for frac in search.d_fractions:
            lat = lateral_gains(c, spec, a1, c1, frac)
            if lat is not None:
                cand = consider(lat, search.observers[0])
                if cand is not None:
                    lateral.append(cand)
    if not lateral:
        raise ParamError('no gain set satisfies every constraint and the room: loosen '
                         '|eps|, the room or the largest pitch')
    lateral.sort(key=lambda cand: cand.key(spec.delta))
    say(f'lateral: {len(lateral)} sets fit, best c = {lateral[0].gains["c"]:g}, '
        f'd = {lateral[0].gains["d"]:g}: x settles in {lateral[0].flown.settle_x:.2f} s')
    pool = list(lateral)
    for best in lateral[:search.refine]:
        c = best.gains['c']
        frac = _fraction(best.gains, spec, a1, c1)
        for scale in search.ab_scales:
            for obs in search.observers:
                if scale == search.ab_scales[0] and obs == search.observers[0]:
                    continue
                lat = lateral_gains(c, spec, a1, c1, frac, scale)
                cand = None if lat is None else consider(lat, obs)
                if cand is not None:
                    pool.append(cand)
    pool.sort(key=lambda cand: cand.key(spec.delta))
    grid = _map_grid(search)
    paper_map = flyer.map_settled(paper, grid)
    chosen = None
    for cand in pool:
        ok = flyer.map_settled(cand.gains, grid)
        cand.map_lost = int(np.sum(paper_map & ~ok))
        cand.map_settled = int(np.sum(ok))
        say(f'map: c = {cand.gains["c"]:g}, d = {cand.gains["d"]:g}, k = '
            f'({cand.gains["k11"]:g}, {cand.gains["k12"]:g}): settles {cand.map_settled} '
            f'cells, loses {cand.map_lost} the paper settles')
        if cand.map_lost == 0:
            chosen = cand
            break
    if chosen is None:
        raise ParamError('every set that fits loses a cell of the robustness map the '
                         "paper's gains settle")
    return Design(spec, chosen.gains, chosen.flown, flyer.nominal(chosen.gains), paper,
                  flyer.envelope(paper, 60.0), flyer.nominal(paper), chosen.map_settled,
                  int(np.sum(paper_map)), int(paper_map.size), flyer.linear(chosen.gains),
                  evaluated)


def largest_c(spec, a1, c1):
    """
    Return the largest c (4 decimals) whose smallest a, b, d cover |eps| with margin delta.

    theta_bar = c + 2 delta <= min(pi/10, the largest pitch) with margin delta, and
    (56), (64), (70) as ``lateral_gains`` builds them (bisection: M grows with c).
    """
    def fits(c):
        lat = lateral_gains(c, spec, a1, c1)
        return lat is not None and covered(dict(lat, a1=a1, a2=0.25 * a1 * a1, k11=4.0,
                                                k12=2.0, k21=4.0, k22=2.0),
                                           spec.epsilon, spec.delta)

    hi = min(math.pi / 10.0, spec.max_pitch) - 3.0 * spec.delta
    if fits(hi):
        return math.floor(hi * 1e4) / 1e4
    lo = hi                     # feasible c form an interval: walk down into it
    while lo > 0.01 and not fits(lo):
        hi, lo = lo, lo - 0.01
    if not fits(lo):
        return None
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        if fits(mid):
            lo = mid
        else:
            hi = mid
    c = math.floor(lo * 1e4) / 1e4
    for _ in range(100):        # the 4-decimal rounding of a, b, d is not monotone in c
        if fits(c):
            return c
        c = round(c - 1e-4, 4)
    return None


def _fraction(lat, spec, a1, c1):
    """Return where d of ``lat`` sits in its interval (so a variant keeps it there)."""
    dl = spec.delta
    theta_bar = lat['c'] + 2.0 * dl
    m = big_m(theta_bar, theta_bar, spec.epsilon * lat['a'], a1, c1)
    d_lo, d_hi = 3.0 * m + 2.0 * dl, (lat['c'] - m - 2.0 * dl) / 2.0
    return min(1.0, max(0.0, (lat['d'] - d_lo) / (d_hi - d_lo)))


def trade(spec, base_path=None, a1a2=None, levels=None, search=None):
    """
    Return the trade: for each |eps| designed for, the fastest set's x settle and room.

    Rows of (|eps| level, gains, nominal Flown, tolerated |eps|) for the fastest set of
    step 2 at that level (no map check), over ``levels`` (default 0 to 0.032); a level
    no set covers is left out.
    """
    search = search or Search()
    flyer = Flyer(base_path or find_config('paper.yaml'), spec)
    a1, a2 = a1a2 or altitude_gains(1.0)
    c1 = 0.5 * a1
    levels = np.linspace(0.0, 0.032, 17) if levels is None else levels
    rows = []
    top = min(math.pi / 10.0, spec.max_pitch) - 3.0 * spec.delta
    for level in levels:
        s = replace(spec, epsilon=float(level))
        best = None
        c = top
        while c >= search.c_min:
            lat = lateral_gains(c, s, a1, c1)
            if lat is not None:
                gains = dict(lat, a1=a1, a2=a2, k11=4.0, k12=2.0, k21=4.0, k22=2.0)
                if covered(gains, s.epsilon, s.delta):
                    flown = flyer.nominal(gains)
                    if flown.settled and (best is None or flown.settle_x < best[1].settle_x):
                        best = (gains, flown)
                    elif best is not None:
                        break           # slower from here down: c only slows x
            c = round(c - search.c_step, 6)
        if best is not None:
            rows.append((float(level), best[0], best[1],
                         tolerated_epsilon(best[0], spec.delta)))
    return rows


def plot_trade(path, rows, result):
    """Draw settle time against tolerated |eps| and against the room, both points marked."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, (left, right) = plt.subplots(1, 2, figsize=(11.0, 4.4), constrained_layout=True)
    eps = [r[3] for r in rows]
    sx = [r[2].settle_x for r in rows]
    exc = [r[2].excursion for r in rows]
    left.plot(eps, sx, 'o-', color='tab:blue', label='fastest set the constraints allow')
    right.plot(exc, sx, 'o-', color='tab:blue', label='the same sets')
    floor = result.linear.settle_x
    for ax in (left, right):
        ax.axhline(floor, color='grey', ls=':', lw=1.2,
                   label=f"(65)'s linear part alone, poles at -1: {floor:.2f} s")
    spec = result.spec
    d_tol = tolerated_epsilon(result.gains, spec.delta)
    p64 = epsilon_64(result.paper, spec.delta)
    left.plot([d_tol], [result.nominal.settle_x], marker='*', ms=16, color='tab:green',
              ls='', label=f'designed (|eps| {spec.epsilon:g})')
    left.plot([p64], [result.paper_nominal.settle_x], marker='X', ms=12, color='tab:red',
              ls='', label="paper's gains, at (64)'s |eps| (break (31), (32), (53))")
    right.plot([result.nominal.excursion], [result.nominal.settle_x], marker='*', ms=16,
               color='tab:green', ls='', label='designed')
    right.plot([result.paper_nominal.excursion], [result.paper_nominal.settle_x],
               marker='X', ms=12, color='tab:red', ls='', label="paper's gains")
    left.set_xlabel('|eps| tolerated: every constraint holds (margins >= 0)')
    right.set_xlabel('largest |x| excursion [m]')
    for ax in (left, right):
        ax.set_ylabel('x settle time [s] (1 cm band)')
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(f'speed against coupling and room: initial pitch '
                 f'{-math.degrees(spec.tilt):g} deg, setpoint step '
                 f'({spec.step[0]:g}, {spec.step[1]:g}) m, model (2)')
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _num(v):
    """Return a YAML float with a decimal point (rclpy refuses 1 for a float)."""
    text = repr(float(v))
    if 'e' in text or 'E' in text:
        text = f'{float(v):.12f}'.rstrip('0')
    return text if '.' in text else text + '.0'


def _fmt_s(v):
    return 'not settled' if not math.isfinite(v) else f'{v:.2f} s'


def table(result):
    """Return the side-by-side table of the paper's gains and the designed ones."""
    spec = result.spec
    rows = [f'{"":<34}{"paper":>14}{"designed":>14}']
    for k in _NAMES:
        rows.append(f'{k:<34}{result.paper[k]:>14.4g}{result.gains[k]:>14.4g}')
    mp = margins(result.paper, spec.epsilon, spec.delta)
    md = margins(result.gains, spec.epsilon, spec.delta)
    rows.append(f'margins at |eps| = {spec.epsilon:g}, delta = {spec.delta:g} '
                '(>= delta wanted):')
    for name in md:
        rows.append(f'  {name[:32]:<32}{mp[name]:>14.4g}{md[name]:>14.4g}')
    pn, dn, pf, df = (result.paper_nominal, result.nominal, result.paper_flown, result.flown)
    rows += [
        f'{"settle x, nominal":<34}{_fmt_s(pn.settle_x):>14}{_fmt_s(dn.settle_x):>14}',
        f'{"settle z, nominal":<34}{_fmt_s(pn.settle_z):>14}{_fmt_s(dn.settle_z):>14}',
        f'{"settle x, worst of envelope":<34}{_fmt_s(pf.settle_x):>14}{_fmt_s(df.settle_x):>14}',
        f'{"settle z, worst of envelope":<34}{_fmt_s(pf.settle_z):>14}{_fmt_s(df.settle_z):>14}',
        f'{"|x| excursion, nominal [m]":<34}{pn.excursion:>14.3f}{dn.excursion:>14.3f}',
        f'{"|x| excursion, envelope [m]":<34}{pf.excursion:>14.3f}{df.excursion:>14.3f}',
        f'{"largest |pitch|, envelope [deg]":<34}{math.degrees(pf.max_pitch):>14.2f}'
        f'{math.degrees(df.max_pitch):>14.2f}',
        f'{"u1 range, envelope":<34}{_range(pf.u1_range):>14}{_range(df.u1_range):>14}',
        f'{"|eps| tolerated, all constraints":<34}'
        f'{tolerated_epsilon(result.paper, spec.delta):>14.4g}'
        f'{tolerated_epsilon(result.gains, spec.delta):>14.4g}',
        f'{"|eps| the bound (64) alone allows":<34}'
        f'{epsilon_64(result.paper, spec.delta):>14.4g}'
        f'{epsilon_64(result.gains, spec.delta):>14.4g}',
        f'{"robustness map cells settled":<34}{result.paper_map_settled:>14d}'
        f'{result.map_settled:>14d}',
        f"x floor: (65)'s linear part alone settles x in {_fmt_s(result.linear.settle_x)} "
        '(poles at -1, whatever a, b, c, d)',
    ]
    return '\n'.join(rows)


def _range(r):
    return f'{r[0]:.3f}-{r[1]:.3f}'


def write_params(path, result, base_path, command):
    """Write the designed gains as a params file in the format of config/paper.yaml."""
    import yaml
    with open(base_path, encoding='utf-8') as stream:
        doc = yaml.safe_load(stream)
    spec, dn, df = result.spec, result.nominal, result.flown
    x0 = doc.get('/**/pvtol_sim', {}).get('ros__parameters', {}).get('x0', 0.0)
    z0 = doc.get('/**/pvtol_sim', {}).get('ros__parameters', {}).get('z0', 0.0)
    head = ['# Designed by the gain designer (python -m pvtol_control.core.design); do not edit',
            '# by hand, rerun it:',
            f'#   {command}',
            '# Designed for:'] + [f'#   {line}' for line in spec.lines()] + [
        "# Achieved (batch simulator, model (2), the runner's settle bands):",
        f'#   nominal (eps 0, pitch0 {-math.degrees(spec.tilt) + 0.0:g} deg): settle x '
        f'{_fmt_s(dn.settle_x)}, z {_fmt_s(dn.settle_z)}, |x| excursion '
        f'{dn.excursion:.2f} m, largest |pitch| {math.degrees(dn.max_pitch):.1f} deg',
        f'#   worst over the envelope: settle x {_fmt_s(df.settle_x)}, z '
        f'{_fmt_s(df.settle_z)}, excursion {df.excursion:.2f} m, |pitch| '
        f'{math.degrees(df.max_pitch):.1f} deg, u1 {_range(df.u1_range)}',
        f'#   every constraint holds up to |eps| = '
        f'{tolerated_epsilon(result.gains, spec.delta):.4f} ((64) alone: '
        f'{epsilon_64(result.gains, spec.delta):.4f}); python -m pvtol_control.core.gains '
        'FILE --strict',
        f'#   robustness map: settles on {result.map_settled} of {result.map_cells} cells, '
        f"every cell the paper's gains settle ({result.paper_map_settled})",
        '# Floats keep their decimal point: rclpy refuses 1 for a float parameter.']
    ctrl = dict(doc['/**/pvtol_controller']['ros__parameters'])
    for k in _NAMES:
        ctrl[k] = result.gains[k]
    ctrl['setpoint_x'] = x0                 # hover above the start at the step's height
    ctrl['setpoint_z'] = z0 + spec.step[1]
    ctrl['strict_gains'] = True
    ctrl['gain_check_delta'] = spec.delta
    ctrl['gain_check_epsilon'] = spec.epsilon
    lines = head + ['/**/pvtol_controller:', '  ros__parameters:']
    lines += [f'    {k}: {_value(v)}' for k, v in ctrl.items()]
    sim = dict(doc.get('/**/pvtol_sim', {}).get('ros__parameters', {}))
    sim['pitch0'] = -spec.tilt if spec.tilt > 0.0 else 0.0
    lines += ['', '/**/pvtol_sim:', '  ros__parameters:']
    lines += [f'    {k}: {_value(v)}' for k, v in sim.items()]
    text = '\n'.join(lines) + '\n'
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write(text)
    return text


def _value(v):
    if isinstance(v, bool):
        return 'true' if v else 'false'
    if isinstance(v, float):
        return _num(v)
    return str(v)


def build_parser():
    """Build the argument parser (its --help documents every flag)."""
    p = argparse.ArgumentParser(
        prog='python -m pvtol_control.core.design',
        description='Design gains that satisfy every constraint of the gain checker at the '
                    'coupling given, with margin delta, and settle fastest in the batch '
                    'simulator over the room given; write them as a params file.')
    p.add_argument('--base', default='paper.yaml',
                   help='params file whose timing, guards, start and sim settings the '
                        'design keeps (default paper.yaml); a name in config/ or a path')
    p.add_argument('--epsilon', type=float, default=None,
                   help='|eps| to tolerate (default: gain_check_epsilon of --vehicle, else of '
                        f'--base, if nonzero; else {DEFAULT_EPSILON:g})')
    p.add_argument('--max-pitch-deg', type=float, default=15.0,
                   help='largest |pitch| allowed [deg] (default 15; at most the angle_max '
                        'of --vehicle)')
    p.add_argument('--vehicle', default=None,
                   help="the bridge's calibration file the gains will fly with (a name in "
                        'config/ or a path): its angle_max caps the largest pitch, its '
                        "controller section's gain_check_epsilon (if any) is the default "
                        '|eps|; named in the header')
    p.add_argument('--thrust', type=float, nargs=2, default=(0.8, 1.2), metavar=('MIN', 'MAX'),
                   help='thrust range, u1 = thrust/weight (default 0.8 1.2)')
    p.add_argument('--room', type=float, default=1.5,
                   help='largest x excursion beyond the setpoint step [m] (default 1.5)')
    p.add_argument('--tilt-deg', type=float, default=6.0,
                   help='initial |pitch| the room must hold [deg] (default 6)')
    p.add_argument('--step', type=float, nargs=2, default=(0.0, 0.15), metavar=('DX', 'DZ'),
                   help="setpoint relative to the start [m] (default 0 0.15, the paper's)")
    p.add_argument('--climb', type=float, default=1.0,
                   help='largest climb the thrust range must cover [m] (default 1)')
    p.add_argument('--delta', type=float, default=None,
                   help='delta of (56) and the least margin (default: gain_check_delta of '
                        '--base)')
    p.add_argument('--out', default=None, help='params file to write (default: none)')
    p.add_argument('--figure', default=None,
                   help='also draw the trade (settle time against |eps| and room) here')
    p.add_argument('--quiet', action='store_true', help='no progress lines')
    return p


def spec_from_args(args, base_gains, vehicle=None):
    """Return the Spec of the parsed arguments (defaults from the base and vehicle files)."""
    from pvtol_control.nodes.params import CONTROLLER_PARAMS, NODE_NAME
    from pvtol_control.nodes.paramspec import load_params_file
    eps = args.epsilon
    max_pitch = math.radians(args.max_pitch_deg)
    name = ''
    if vehicle is not None:
        name = args.vehicle
        bridge = load_params_file(vehicle, 'pvtol_bridge')
        if 'angle_max' in bridge:
            max_pitch = min(max_pitch, float(bridge['angle_max']))
        if eps is None:
            eps = load_params_file(vehicle, NODE_NAME, CONTROLLER_PARAMS)['gain_check_epsilon']
    if not eps:
        eps = base_gains['gain_check_epsilon'] or DEFAULT_EPSILON
    delta = base_gains['gain_check_delta'] if args.delta is None else args.delta
    spec = Spec(epsilon=eps, max_pitch=max_pitch, vehicle=name,
                thrust=tuple(args.thrust), room=args.room, tilt=math.radians(args.tilt_deg),
                step=tuple(args.step), climb=args.climb, delta=delta)
    bad = [name for name, v in (('--epsilon', eps), ('--room', args.room),
                                ('--climb', args.climb), ('--delta', delta),
                                ('--max-pitch-deg', args.max_pitch_deg))
           if not (math.isfinite(v) and v > 0.0)]
    if bad or not (0.0 <= args.tilt_deg < 90.0) or not (0.0 < args.thrust[0] < 1.0
                                                        < args.thrust[1]):
        raise ParamError('need positive finite --epsilon, --room, --climb, --delta, '
                         '--max-pitch-deg, 0 <= --tilt-deg < 90 and --thrust MIN < 1 < MAX'
                         + (f' ({", ".join(bad)})' if bad else ''))
    return spec


def main(argv=None):
    """Command line entry point; returns the exit status."""
    args = build_parser().parse_args(argv)
    from pvtol_control.nodes.params import CONTROLLER_PARAMS, NODE_NAME
    from pvtol_control.nodes.paramspec import load_params_file
    try:
        base = find_config(args.base)
        vehicle = None if args.vehicle is None else find_config(args.vehicle)
        spec = spec_from_args(args, load_params_file(base, NODE_NAME, CONTROLLER_PARAMS),
                              vehicle)
        say = (lambda line: None) if args.quiet else (
            lambda line: print(line, file=sys.stderr))
        result = design(spec, base, log=say)
    except (ParamError, FileNotFoundError, ValueError) as error:
        print(f'error: {error}', file=sys.stderr)
        return 2
    print(table(result))
    if args.out:
        write_params(args.out, result, base, _command(argv, args))
        print(f'wrote {args.out}')
        print(format_report(check_gains(result.gains, spec.delta, spec.epsilon)))
    if args.figure:
        rows = trade(spec, base, (result.gains['a1'], result.gains['a2']))
        plot_trade(args.figure, rows, result)
        print(f'wrote {args.figure}')
    return 0


def _command(argv, args):
    """Return the command that reproduces the file (without --figure and --quiet)."""
    words = list(sys.argv[1:] if argv is None else argv)
    out = []
    skip = False
    for w in words:
        if skip:
            skip = False
            continue
        if w == '--figure':
            skip = True
            continue
        if w.startswith('--figure=') or w == '--quiet':
            continue
        out.append(w)
    return 'python -m pvtol_control.core.design ' + ' '.join(out)


if __name__ == '__main__':
    sys.exit(main())
