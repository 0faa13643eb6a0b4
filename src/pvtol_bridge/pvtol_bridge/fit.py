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
Fitting the vehicle adapter's models to a flight's samples (``calibrate``'s arithmetic).

Pure: lists of numbers in, fitted constants and their residual out.  Each fit takes
the inputs as the bridge sent them (held from one sample time to the next) and the
measurements as they arrived, so the delay it finds is the whole loop's: link,
firmware, airframe and telemetry.

- ``fit_angle_loop``: the STABILIZE attitude loop, lean-angle setpoint to measured
  angle, as gain / ((tau1 s + 1)(tau2 s + 1)) behind a delay; ``leads`` turns it into
  the inversion's lead1, lead2 (``attitude``).
- ``fit_rate_loop``: ACRO, stick rate to measured angle: the target angle integrates
  gain * rate - k_level * target (the trainer), the vehicle follows it with a lag tau
  behind a delay; the rate mapping's lead is tau + delay.
- ``fit_vertical``: the vertical dynamics vz' = g (k / hover - 1) - drag vz, linear in
  1 / hover and drag, for each candidate thrust delay.
- ``fit_tilt``: one horizontal axis, a = g tan(angle - trim) - drag v (sign per axis):
  the attitude the autopilot reports while its thrust points straight up (its trim),
  separated from the drag of the motion, so a slow drift does not pass for a trim.
"""

from dataclasses import dataclass
import math

GRAVITY = 9.80665
STEP = 0.0025          #: integration step of the simulated responses [s]


@dataclass(frozen=True)
class AngleFit:
    """A fitted attitude loop: gain / ((tau1 s + 1)(tau2 s + 1)) e^(-delay s)."""

    gain: float
    tau1: float
    tau2: float
    delay: float
    rms: float            #: residual [rad]

    @property
    def leads(self):
        """Return (lead1 [s], lead2 [s^2]) of the inversion, delay included."""
        return leads(self.tau1, self.tau2, self.delay)


@dataclass(frozen=True)
class RateFit:
    """A fitted ACRO axis: target' = gain rate - k_level target; lag tau; delay."""

    gain: float
    k_level: float
    tau: float
    delay: float
    rms: float            #: residual [rad]

    @property
    def lead(self):
        """Return the rate mapping's lead [s]: the lag and the delay."""
        return self.tau + self.delay


@dataclass(frozen=True)
class TiltFit:
    """A fitted horizontal axis: the trim angle [rad] and the drag [1/s]."""

    trim: float
    drag: float
    rms: float            #: residual of the acceleration [m/s^2]
    samples: int


@dataclass(frozen=True)
class VerticalFit:
    """Fitted vertical dynamics: the throttle output that hovers, drag and delay."""

    hover: float
    drag: float
    delay: float
    rms: float            #: residual of the acceleration [m/s^2]
    samples: int


def leads(tau1, tau2, delay):
    """
    Return (lead1, lead2) that invert (tau1 s + 1)(tau2 s + 1) e^(-delay s) to second order.

    e^(delay s) (tau1 s + 1)(tau2 s + 1) = 1 + lead1 s + lead2 s^2 + ...
    """
    lead1 = tau1 + tau2 + delay
    lead2 = tau1 * tau2 + delay * (tau1 + tau2) + 0.5 * delay * delay
    return lead1, lead2


def _check(t, *series):
    n = len(t)
    if n < 10:
        raise ValueError(f'too few samples to fit ({n})')
    for s in series:
        if len(s) != n:
            raise ValueError('the series must have the same length')
    for a, b in zip(t, t[1:]):
        if not b > a:
            raise ValueError('sample times must increase')
    for s in (t,) + series:
        if not all(math.isfinite(v) for v in s):
            raise ValueError('non-finite sample')


def _held(t, u, delay):
    """Return u(s) for s on the STEP grid: u[i] held from t[i] (+ delay) to t[i + 1]."""
    grid, values = [], []
    j = 0
    s = t[0]
    while s <= t[-1] + 1e-12:
        while j + 1 < len(t) and t[j + 1] + delay <= s:
            j += 1
        values.append(u[j] if t[j] + delay <= s else u[0])
        grid.append(s)
        s += STEP
    return grid, values


def _sample(grid, y, t):
    """Return y (on the grid) at the times t (the grid point at or before each)."""
    out = []
    k = 0
    for ti in t:
        while k + 1 < len(grid) and grid[k + 1] <= ti:
            k += 1
        out.append(y[k])
    return out


def simulate_angle_loop(t, setpoint, tau1, tau2, delay, y0=0.0):
    """Return the response of 1 / ((tau1 s + 1)(tau2 s + 1)) e^(-delay s) at the times t."""
    grid, u = _held(t, setpoint, delay)
    a1 = 1.0 - math.exp(-STEP / tau1) if tau1 > 0.0 else 1.0
    a2 = 1.0 - math.exp(-STEP / tau2) if tau2 > 0.0 else 1.0
    x1 = x2 = y0
    y = []
    for v in u:
        x1 += (v - x1) * a1
        x2 += (x1 - x2) * a2
        y.append(x2)
    return _sample(grid, y, t)


def simulate_rate_loop(t, rate, k_level, tau, delay, y0=0.0):
    """Return the angle of target' = rate - k_level target, lagged by tau, delayed, at t."""
    grid, u = _held(t, rate, delay)
    lag = 1.0 - math.exp(-STEP / tau) if tau > 0.0 else 1.0
    target = y = y0
    out = []
    for v in u:
        target += (v - k_level * target) * STEP
        y += (target - y) * lag
        out.append(y)
    return _sample(grid, out, t)


def _gain_fit(model, measured):
    """Best gain g for measured ~ g model (least squares) and the rms residual."""
    mm = sum(m * m for m in model)
    g = sum(m * y for m, y in zip(model, measured)) / mm if mm > 0.0 else 0.0
    rms = math.sqrt(sum((y - g * m) ** 2 for m, y in zip(model, measured)) / len(measured))
    return g, rms


def _refine(cost, start, bounds, rounds=3):
    """Coordinate-wise golden-section refinement of ``cost`` from ``start`` within bounds."""
    x = list(start)
    for _ in range(rounds):
        for i, (low, high) in enumerate(bounds):
            a, b = max(low, x[i] - (high - low) / 8.0), min(high, x[i] + (high - low) / 8.0)
            golden = (math.sqrt(5.0) - 1.0) / 2.0
            c, d = b - golden * (b - a), a + golden * (b - a)

            def at(v):
                trial = list(x)
                trial[i] = v
                return cost(trial)
            fc, fd = at(c), at(d)
            for _ in range(14):
                if fc < fd:
                    b, d, fd = d, c, fc
                    c = b - golden * (b - a)
                    fc = at(c)
                else:
                    a, c, fc = c, d, fd
                    d = a + golden * (b - a)
                    fd = at(d)
            x[i] = c if fc < fd else d
    return x


def _fit_response(simulate, measured, grid, bounds):
    """
    Fit a response's parameters: the best of ``grid``, refined within ``bounds``.

    ``simulate(params)`` gives the unit-gain response at the sample times; the gain is
    linear and fitted by least squares for each.  Returns (params, gain, rms).
    """
    def cost(p):
        return _gain_fit(simulate(p), measured)[1]
    best = min(grid, key=cost)
    params = _refine(cost, best, bounds)
    gain, rms = _gain_fit(simulate(params), measured)
    return params, gain, rms


def fit_angle_loop(t, setpoint, measured):
    """
    Fit the STABILIZE loop to (times [s], angle setpoints, measured angles) [rad].

    The setpoint and the measurement are taken relative to their first values (the
    trim).  Returns an AngleFit; ValueError on bad input.
    """
    _check(t, setpoint, measured)
    u = [v - setpoint[0] for v in setpoint]
    y = [v - measured[0] for v in measured]
    if max(abs(v) for v in u) <= 0.0:
        raise ValueError('the setpoint never moved: nothing to fit')

    grid = [(a, b, d) for a in (0.05, 0.1, 0.15, 0.25, 0.4) for b in (0.0, 0.03, 0.08)
            for d in (0.0, 0.04, 0.08)]
    (tau1, tau2, delay), gain, rms = _fit_response(
        lambda p: simulate_angle_loop(t, u, p[0], max(p[1], 1e-4), p[2]), y, grid,
        ((0.01, 1.0), (0.0, 0.3), (0.0, 0.3)))
    tau1, tau2 = max(tau1, tau2), min(tau1, tau2)
    return AngleFit(gain, tau1, tau2, delay, rms)


def fit_rate_loop(t, rate, measured):
    """
    Fit the ACRO axis to (times [s], stick rates [rad/s], measured angles [rad]).

    Angles are taken relative to the first one (the trim).  Returns a RateFit.
    """
    _check(t, rate, measured)
    y = [v - measured[0] for v in measured]
    if max(abs(v) for v in rate) <= 0.0:
        raise ValueError('the rate never moved: nothing to fit')

    grid = [(k, a, d) for k in (0.0, 0.5, 1.0, 2.0) for a in (0.02, 0.05, 0.12)
            for d in (0.0, 0.04, 0.08)]
    (k, tau, delay), gain, rms = _fit_response(
        lambda p: simulate_rate_loop(t, rate, p[0], max(p[1], 1e-3), p[2]), y, grid,
        ((0.0, 5.0), (0.001, 0.5), (0.0, 0.3)))
    return RateFit(gain, k, max(tau, 1e-3), delay, rms)


def _accelerations(t, vz, span=0.1):
    """Central differences of vz over about ``span`` s: (time, vz, acceleration) triples."""
    out = []
    j = k = 0
    for i, ti in enumerate(t):
        while j < i and t[j] < ti - span / 2.0:
            j += 1
        k = max(k, i)
        while k + 1 < len(t) and t[k] < ti + span / 2.0:
            k += 1
        if k > j and t[k] - t[j] > 0.5 * span:
            out.append((ti, vz[i], (vz[k] - vz[j]) / (t[k] - t[j])))
    return out


def _least_squares(rows, second=None):
    """
    Solve y ~ a x1 + b x2 over rows (x1, x2, y); return (a, b, rms).

    With ``second`` given, b is that and only a is fitted; with no spread in x2 (it
    cannot be told apart), b is 0.
    """
    s11 = sum(r[0] * r[0] for r in rows)
    s12 = sum(r[0] * r[1] for r in rows)
    s22 = sum(r[1] * r[1] for r in rows)
    r1 = sum(r[0] * r[2] for r in rows)
    r2 = sum(r[1] * r[2] for r in rows)
    det = s11 * s22 - s12 * s12
    if second is not None:
        a, b = (r1 - second * s12) / s11, second
    elif abs(det) < 1e-12 * max(s11 * s22, 1e-300):
        a, b = r1 / s11, 0.0
    else:
        a = (r1 * s22 - r2 * s12) / det
        b = (s11 * r2 - s12 * r1) / det
    rms = math.sqrt(sum((r[2] - a * r[0] - b * r[1]) ** 2 for r in rows) / len(rows))
    return a, b, rms


def fit_vertical(t, k, vz, delays=(0.0, 0.02, 0.04, 0.06, 0.08, 0.1, 0.12)):
    """
    Fit vz' = g (k(t - delay) / hover - 1) - drag vz to the samples.

    ``k``: the vertical thrust command in throttle-output units (what the bridge sent,
    held until the next sample), ``vz`` the measured climb rate [m/s].  For each
    candidate delay, 1 / hover and drag come from linear least squares; the delay
    with the smallest residual wins.  Returns a VerticalFit.
    """
    _check(t, k, vz)
    acc = _accelerations(t, vz)
    best = None
    for delay in delays:
        rows = []
        j = 0
        for ti, v, a in acc:
            while j + 1 < len(t) and t[j + 1] <= ti - delay:
                j += 1
            if t[j] > ti - delay:
                continue
            rows.append((GRAVITY * k[j], -v, a + GRAVITY))
        if len(rows) < 10:
            continue
        b, drag, rms = _least_squares(rows)   # no climb-rate excitation: drag 0
        if b > 0.0 and (best is None or rms < best.rms * (1.0 - 5e-3)):   # ties: shorter
            best = VerticalFit(1.0 / b, drag, delay, rms, len(rows))
    if best is None:
        raise ValueError('the vertical samples could not be fitted')
    return best


def fit_tilt(t, angle, v, sign=1.0, span=0.2, drag=None):
    """
    Fit a = sign g tan(angle - trim) - drag v on one horizontal axis.

    ``angle``: the attitude the autopilot reports [rad] (roll: ``sign`` +1, the body's
    right; pitch: ``sign`` -1, forward, since nose up accelerates backward), ``v``
    the velocity along that axis [m/s].  Linear least squares in (trim, drag) with
    tan(angle - trim) ~ tan(angle) - trim; with ``drag`` given (the other axis's, when
    this one was held still and so cannot tell drag from wind), only the trim.
    Returns a TiltFit.
    """
    _check(t, angle, v)
    acc = _accelerations(t, v, span)
    index = {ti: i for i, ti in enumerate(t)}
    rows = []
    for ti, vi, a in acc:
        y = a - sign * GRAVITY * math.tan(angle[index[ti]])
        rows.append((-sign * GRAVITY, -vi, y))   # y = -sign g trim - drag v
    n = len(rows)
    if n < 10:
        raise ValueError('too few samples to fit the tilt')
    trim, drag, rms = _least_squares(rows, drag)
    return TiltFit(trim, drag, rms, n)
