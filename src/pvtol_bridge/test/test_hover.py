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

"""The hover-thrust estimate against a vertical plant with delay, drag, noise and ground."""

import math
import random

from pvtol_bridge.hover import HoverConfig, HoverEstimator
import pytest

G = 9.80665


class Vertical:
    """vz' = g (k(t - delay) / hover - 1) - drag vz above the ground; z >= 0."""

    def __init__(self, hover, drag=0.25, delay=0.04, z=0.0, vz=0.0, noise=0.005, seed=3):
        self.hover, self.drag, self.delay = hover, drag, delay
        self.z, self.vz, self.t = z, vz, 0.0
        self.sent = [(-1.0, 0.0)]
        self.noise = noise
        self.rng = random.Random(seed)

    def command(self, t, k):
        self.sent.append((t, k))

    def k_at(self, t):
        k = self.sent[0][1]
        for ts, value in self.sent:
            if ts <= t - self.delay:
                k = value
        return k

    def advance(self, until, h=0.0025):
        while self.t + h <= until + 1e-12:
            a = G * (self.k_at(self.t) / self.hover - 1.0) - self.drag * self.vz
            self.vz += a * h
            self.z += self.vz * h
            if self.z <= 0.0 and self.vz < 0.0:
                self.z, self.vz = 0.0, 0.0
            self.t += h

    def measured(self):
        return self.z + self.rng.gauss(0, 0.002), self.vz + self.rng.gauss(0, self.noise)


def fly(est, plant, duration, hold=None, t0=0.0, tilt=0.0, ranged=False):
    """
    Tick at 20 Hz (thrust = est.thrust(u1) * hover), measure at 40 Hz; return times.

    ``ranged``: a range sensor's height above the ground (the true one) goes with it.
    """
    t = t0
    trace = []
    while t < t0 + duration - 1e-9:
        t = round(t + 0.025, 6)
        plant.advance(t)
        z, vz = plant.measured()
        est.measure(t, z, vz, tilt, plant.z if ranged else None)
        if round(t / 0.05) * 0.05 == pytest.approx(t):
            u1 = 1.0 if hold is None else hold(plant)
            k = est.thrust(t, u1, vz) * est.hover(t)
            est.command(t, k)
            plant.command(t, k)
        trace.append((t, est.hover(t), plant.z, plant.vz))
    return trace


def altitude_hold(target):
    # the paper's soft law (4)-(5) in metres: r = -0.4 vz / g - 0.04 (z - zd) / g
    return lambda p: 1.0 - 0.4 * p.vz / G - 0.04 * (p.z - target) / G


@pytest.mark.parametrize('error', [-0.15, 0.15])
def test_in_the_air_it_converges_from_a_wrong_seed_within_seconds(error):
    true = 0.361
    est = HoverEstimator(HoverConfig(), true * (1.0 + error))
    plant = Vertical(true, z=1.5)
    est.start(0.0, true * (1.0 + error), False, 1.5, 0.0)
    std0 = est.std()
    trace = fly(est, plant, 40.0, altitude_hold(1.5))
    at = {round(t): h for t, h, _, _ in trace}
    assert abs(at[6] / true - 1.0) < 0.01
    assert abs(at[20] / true - 1.0) < 0.002
    # its confidence, reported: the random walk (hover_drift 0.05, fast enough to take
    # the turbulence's slow part) keeps it near 3 % however long it hovers
    assert est.std() < 0.4 * std0 and est.std() < 0.015
    # the error it leaves the altitude law is what a2 turns into metres: 1 % ~ 2.5 m
    assert abs(plant.z - 1.5) < 0.05


def test_it_follows_a_slowly_sagging_battery():
    true = 0.361
    est = HoverEstimator(HoverConfig(), true)
    plant = Vertical(true, z=1.5)
    est.start(0.0, true, False, 1.5, 0.0)
    t = 0.0
    for _ in range(60):
        plant.hover *= 1.0 + 0.02 / 60          # +2 % over a minute
        fly(est, plant, 1.0, altitude_hold(1.5), t0=t)
        t += 1.0
    assert est.hover(t) == pytest.approx(plant.hover, rel=0.003)


@pytest.mark.parametrize('seed', [0.361 * 0.85, 0.361, 0.361 * 1.15])
def test_from_the_ground_the_search_lifts_off_gently_and_hands_over(seed):
    true = 0.361
    est = HoverEstimator(HoverConfig(), seed)
    plant = Vertical(true)
    est.start(0.0, seed, True, 0.0, 0.0)
    assert est.phase == 'search' and not est.airborne
    assert est.hover(0.0) == pytest.approx(0.75 * seed)
    trace = fly(est, plant, 40.0, altitude_hold(1.5))
    lifted = next(t for t, _, z, _ in trace if z > 0.01)
    # it lifts off when the search passes the true hover, not before
    assert est.airborne and est.phase == 'air' and not est.arresting
    searched = 0.75 * seed + 0.04 * seed * lifted     # a centimetre up: just past hover
    assert true <= searched <= 1.035 * true
    assert max(z for _, _, z, _ in trace) < 2.0            # the arrest stops the climb
    assert est.hover(40.0) == pytest.approx(true, rel=0.003)


def test_back_on_the_ground_the_take_off_search_runs_again():
    # lift-off was judged on a noisy velocity, the estimate is 5 % low and the vehicle
    # sits on the ground asking for hover (u1 = 1): nothing there says the estimate is
    # wrong, so it is kept; after reland_time the take-off search runs again
    true = 0.361
    est = HoverEstimator(HoverConfig(), true)
    plant = Vertical(true)
    est.start(0.0, true, True, 0.0, 0.0)
    est.airborne = True
    est._begin_filter(0.95 * true, 0.0)
    trace = fly(est, plant, 1.9)
    assert max(z for _, _, z, _ in trace) == 0.0 and est.phase == 'air'
    # learning, but bounded below by its value at the band's entry: the velocity noise
    # moves it a little, the ground cannot pull it down
    assert 0.95 * true <= est.hover(1.9) < 0.96 * true
    trace = fly(est, plant, 4.1, altitude_hold(1.5), t0=1.9)
    assert est.relandings == 1
    # from the estimate at search_rate (4 % of the seed a second): past the 5 % in 1.3 s
    lifted = next(t for t, _, z, _ in trace if z > 0.01)
    assert 3.3 < lifted < 4.3
    trace = fly(est, plant, 40.0, altitude_hold(1.5), t0=6.0)
    assert est.airborne and est.phase == 'air' and est.relandings == 1
    assert est.hover(46.0) == pytest.approx(true, rel=0.003)
    assert abs(plant.z - 1.5) < 0.1


def test_near_the_ground_a_thrust_deficit_still_raises_the_estimate():
    """
    PX4 SIH: the vehicle sank into the ground band 0.5-0.7 % short and settled there.

    The paper's law asks 0.6 % above hover at 1.5 m below its setpoint, so only the
    estimate can lift it out: frozen in the band, it sits down until the search runs
    again; taught by the sink (the ground cannot cause one), it is up again at once.
    """
    true = 0.491
    results = {}
    for rise in (False, True):
        # config/mavlink_px4_sih.yaml's settings; PX4's vz is noisy
        est = HoverEstimator(HoverConfig(drift=0.01, search_start=0.9, search_rate=0.05),
                             true)
        plant = Vertical(true, z=0.2, vz=-0.05, noise=0.05)
        est.start(0.0, true, True, 0.0, 0.0)
        est.airborne = True
        est._begin_filter(0.993 * true, -0.05)
        if not rise:                    # the rule before: frozen in the band
            est._correct = (lambda correct: lambda vz, learn, rise_only=False: correct(
                vz, learn))(est._correct)
        trace = fly(est, plant, 30.0, altitude_hold(1.5))
        down = 0.025 * sum(1 for _, _, z, _ in trace if z < 0.01)      # [s] on the ground
        results[rise] = (down, est.relandings, plant.z, est.hover(30.0))
    (down_before, relandings_before, _, _), (down, relandings, z, hover) = (
        results[False], results[True])
    assert down_before > 1.0 and relandings_before >= 1     # it sat, then searched
    assert down < 0.3 and relandings == 0                   # a touch, and up again
    assert z > 0.5 and hover == pytest.approx(true, rel=0.006)


class HighHeight(Vertical):
    """PX4 SIH back on the ground after a bounce: EKF2's height reads ``offset`` too high."""

    def __init__(self, hover, offset, **kwargs):
        super().__init__(hover, **kwargs)
        self.offset = offset

    def measured(self):
        z, vz = super().measured()
        return z + self.offset, vz


def test_a_range_sensor_tells_the_ground_where_the_ekfs_height_does_not():
    """
    PX4 SIH: back on the ground, EKF2 read 0.16-0.38 m up for up to 15 s.

    In one flight the estimate sat 4-7 % low for 20 s meanwhile (z off by 0.79 m): out
    of the ground band by that height, nothing said the ground held the vehicle, and the
    paper's law asks only 0.6 % above hover at 1.5 m below its setpoint, so only the
    filter's slow learning (``hover_drift``) lifts it.  A range sensor's height puts the
    vehicle in the band, and the take-off search runs again after ``reland_time``.
    """
    true = 0.491
    results = {}
    for ranged in (False, True):
        est = HoverEstimator(HoverConfig(drift=0.01, search_start=0.9, search_rate=0.05),
                             true)
        plant = HighHeight(true, offset=0.35, noise=0.02)
        est.start(0.0, true, True, 0.0, 0.0)
        est.airborne = True
        est._begin_filter(0.95 * true, 0.0)
        trace = fly(est, plant, 30.0, altitude_hold(1.5), ranged=ranged)
        down = 0.025 * sum(1 for _, _, z, _ in trace if z < 0.01)
        results[ranged] = (down, est.relandings, plant.z)
    (down_before, relandings_before, _), (down, relandings, z) = (
        results[False], results[True])
    assert down_before > 5.0 and relandings_before == 0     # the filter's slow learning
    assert down < 4.0 and relandings == 1 and z > 1.0       # the band, then the search


def test_a_range_the_position_contradicts_by_over_a_metre_is_not_believed():
    # a stuck sensor reading the ground while the vehicle climbs: lift-off all the same
    est = HoverEstimator(HoverConfig(), 0.4)
    est.start(0.0, 0.4, True, 0.0, 0.0)
    est.measure(0.05, 0.9, 0.5, 0.0, height=0.0)
    assert not est.airborne
    est.measure(0.1, 1.05, 0.5, 0.0, height=0.0)
    assert est.airborne and est.phase == 'air'
    est.command(0.1, 0.4)
    est.measure(0.15, 1.1, 0.0, 0.0, height=0.0)
    assert est.frozen == ''


def test_frozen_tilted_or_saturated_and_near_the_ground_only_rising():
    est = HoverEstimator(HoverConfig(), 0.4)
    est.start(0.0, 0.4, True, 0.0, 0.0)
    est.phase, est.airborne = 'air', True
    est._begin_filter(0.4, 0.0)
    # near the ground a climb beyond the command (a lower hover, if it learned) teaches
    # nothing: the ground may be what holds the vehicle up; tilted or saturated, a strong
    # climb deficit teaches nothing either
    for reason, z, vz, tilt, k in (('near the ground', 0.05, 0.5, 0.0, 0.4),
                                   ('tilted', 1.0, -0.5, math.radians(40.0), 0.4),
                                   ('throttle saturated', 1.0, -0.5, 0.0, 0.97)):
        before = est.hover(0.0)
        for i in range(40):
            t = est._t + 0.025
            est.command(t - 0.06, k)
            est.measure(t, z, vz, tilt)
        assert est.frozen == reason
        assert est.hover(0.0) == before
    # near the ground a sink is a thrust deficit: the estimate rises, for reland_time
    est._begin_filter(0.4, 0.0)
    start = est._t
    while est._t < start + 1.0:
        t = est._t + 0.025
        est.command(t - 0.06, 0.4)
        est.measure(t, 0.05, -0.2, 0.0)
    assert est.frozen == 'near the ground' and est.hover(0.0) > 1.01 * 0.4


def test_a_new_estimate_does_not_inherit_the_last_ones_ground_band_bound():
    est = HoverEstimator(HoverConfig(), 0.4)
    est.start(0.0, 0.4, True, 0.0, 0.0)
    est.phase, est.airborne = 'air', True
    est._begin_filter(0.44, 0.0)                   # 10 % high, then into the band
    est.command(0.0, 0.44)
    est.measure(0.025, 0.05, 0.0, 0.0)
    assert est._band_b == pytest.approx(1.0 / 0.44, rel=1e-3)
    est._begin_filter(0.4, 0.0)                    # a lift-off starts it afresh
    for i in range(40):                            # in the band, climbing past the command
        t = est._t + 0.025
        est.command(t - 0.06, 0.4)
        est.measure(t, 0.05, 0.5, 0.0)
    assert est.hover(0.0) == pytest.approx(0.4)    # bounded by its own entry, not 0.44


def test_an_estimator_jump_is_an_outlier_not_a_lesson():
    true = 0.361
    est = HoverEstimator(HoverConfig(), true)
    plant = Vertical(true, z=1.5)
    est.start(0.0, true, False, 1.5, 0.0)
    fly(est, plant, 5.0, altitude_hold(1.5))
    before, outliers = est.hover(5.0), est.outliers
    est.measure(5.01, 1.5, 1.5, 0.0)            # vz jumps by 1.5 m/s (an EKF reset)
    assert est.outliers == outliers + 1
    assert est.hover(5.01) == pytest.approx(before, rel=1e-9)


def test_the_estimate_stays_within_its_bounds():
    est = HoverEstimator(HoverConfig(bound=0.4), 0.3)
    plant = Vertical(0.6, z=100.0)               # twice the seed: the parameter is wrong
    est.start(0.0, 0.3, False, 100.0, 0.0)
    fly(est, plant, 3.0)
    assert est.hover(3.0) == pytest.approx(0.42)


def test_off_it_keeps_the_seed_and_still_tells_lift_off():
    est = HoverEstimator(HoverConfig(enabled=False), 0.35)
    est.start(0.0, 0.35, True, 0.0, 0.0)
    assert est.phase == 'fixed' and est.hover(3.0) == 0.35 and not est.airborne
    assert est.thrust(1.0, 1.02, 0.0) == 1.02
    est.measure(1.0, 0.3, 0.5, 0.0)
    assert est.airborne


def test_non_finite_samples_are_ignored():
    est = HoverEstimator(HoverConfig(), 0.36)
    est.start(0.0, 0.36, False, 1.0, 0.0)
    est.command(0.0, 0.36)
    for bad in (math.nan, math.inf):
        est.measure(0.1, bad, 0.0, 0.0)
        est.measure(0.1, 1.0, bad, 0.0)
        est.measure(bad, 1.0, 0.0, 0.0)
    assert est.samples == 0 and est.hover(0.1) == pytest.approx(0.36)
    with pytest.raises(ValueError):
        est.start(0.0, math.nan, False, 0.0, 0.0)


def test_thrust_compensates_the_climb_drag_after_the_arrest():
    est = HoverEstimator(HoverConfig(vertical_drag=0.25), 0.36)
    est.start(0.0, 0.36, False, 1.0, 0.0)
    est.arresting = False                   # after the arrest of a start in the air
    assert est.thrust(0.0, 1.0, 1.0) == pytest.approx(1.0 + 0.25 / G)
    assert est.thrust(0.0, 1.0, 10.0) == pytest.approx(1.0 + 0.75 / G)   # |vz| <= 3
    no_comp = HoverEstimator(HoverConfig(drag_compensation=False), 0.36)
    no_comp.start(0.0, 0.36, False, 1.0, 0.0)
    no_comp.arresting = False
    assert no_comp.thrust(0.0, 1.0, 1.0) == 1.0


def test_a_start_in_the_air_stops_the_pilots_climb_before_the_controller_flies():
    # A safety pilot left the vehicle climbing at 0.3 m/s; the seed is 5 % high.  The
    # controller asks for more climb all along (u1 = 1.02): it gets none until the climb
    # is stopped and the estimate has settled.
    true_hover, seed = 0.36, 0.378
    est = HoverEstimator(HoverConfig(vertical_drag=0.3), seed)
    est.start(0.0, seed, False, 2.0, 0.3)
    assert est.arresting and est.airborne
    handed, peak = _arrest(est, true_hover)
    assert handed is not None and handed[0] <= 8.05      # at most the arrest's 8 s
    assert abs(handed[2]) < 0.1 and peak - 2.0 < 0.3
    assert est.hover(handed[0]) == pytest.approx(true_hover, rel=0.01)


def _arrest(est, true_hover, z=2.0, vz=0.3, dt=0.02):
    """
    Climb at ``vz`` from ``z`` asking u1 = 1.02 until the arrest hands over (10 s at most).

    Return ((t, z, vz) at the hand-over or None, the highest z).
    """
    t, peak = 0.0, z
    while t < 10.0:
        k = est.hover(t) * est.thrust(t, 1.02, vz)
        est.command(t, k)
        vz += (G * (k / true_hover - 1.0) - 0.3 * vz) * dt
        z += vz * dt
        t += dt
        est.measure(t, z, vz, 0.0)
        peak = max(peak, z)
        if not est.arresting:
            return (t, z, vz), peak
    return None, peak


def test_bad_settings_are_refused_with_the_reason():
    with pytest.raises(ValueError, match='bound'):
        HoverConfig(bound=1.2)
    with pytest.raises(ValueError, match='ground_band'):
        HoverConfig(ground_band=0.3, liftoff_height=0.25)
    with pytest.raises(ValueError, match='thrust_delay'):
        HoverConfig(thrust_delay=-0.1)


@pytest.mark.parametrize('seed_error', [0.95, 1.0, 1.05])
def test_the_arrest_hands_over_once_the_estimate_is_steady_not_after_its_8_s(seed_error):
    # The filter's own std settles near 3 % of hover (its assumed drift), so a rule on it
    # held every arrest for the 8 s cap (ArduCopter SITL: 8.4 s at 0.9 m after each
    # lift-off): the hand-over goes by the estimate standing still instead.
    true_hover = 0.36
    seed = true_hover * seed_error
    est = HoverEstimator(HoverConfig(vertical_drag=0.3), seed)
    est.start(0.0, seed, False, 2.0, 0.3)
    assert est.std() > 0.02 * est.hover(0.0)
    handed, _ = _arrest(est, true_hover)
    assert handed is not None and 1.0 < handed[0] < 3.0
    assert abs(handed[2]) < 0.1
    assert est.hover(handed[0]) == pytest.approx(true_hover, rel=0.005)
    assert est.std() > 0.005 * handed[2]         # what the old rule waited for, in vain
