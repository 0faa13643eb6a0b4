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
Batch closed-loop simulation: many trajectories of model (2) at once, numpy over the batch.

The same loop as the embedded runner (``pvtol_sim.runner.simulate``), one trajectory per
column: the controller ticks every T = 1/rate_hz and holds (u1, u2) in between
(zero-order hold); at a tick the observer (66) is advanced with the same exact
discretization (``observer.axis_transition``) and inputs as ``Observer.propagate``, then
the altitude law (4)-(5) with the guards of ``law.altitude_law`` gives u1 and either the
nested saturations (65) or the LQR baseline (``lqr``) gives u2.  The plant is model (2)
stepped by RK4 at physics_rate_hz with ground contact as ``pvtol_sim.model.ground_contact``;
the controller reads the newest pose and imu samples, taken at their rates without noise
or delay (so a 50 Hz pose seen by a 20 Hz tick may be one physics step old).  Positions
go through the same metres round trip as the runner's messages.
``test/test_batch_vs_single.py`` holds both to 1e-9 m, trajectory for trajectory.

Two integrators of the same RK4 step:

- ``'direct'``: ``pvtol_control.core.rk4.rk4_step``, the step the embedded plant takes, called
  on the (6, N) state with numpy's sine and cosine, one of each per stage (8 per step): a
  straightforward numpy loop.
- ``'rotation'`` (default): the same RK4 stages, rearranged.  Over a hold theta'' = u2 is
  constant, so the four stage angles of a step are theta_k, theta_k + beta_k - e,
  theta_k + beta_k and theta_k + 2 beta_k = theta_k+1, with e = h^2 u2 / 4 and
  beta_k+1 = beta_k + 2 e.  With z = cos(theta) + i sin(theta) the stages are products
  of unit complex numbers, and (2) reads x'' + i y'' = W z - i, W = eps u2 + i u1 held
  over the hold; the RK4 sums collapse to x + i y += h (x' + i y') + (h^2/6) W (z1 + z2
  + z3) - i h^2/2 and x' + i y' += (h/6) W (z1 + 2 z2 + 2 z3 + z4) - i h.  Sines and
  cosines are taken once per tick (to re-anchor), none per physics step; the results
  differ from ``'direct'`` by rounding only.

Outcome of a trajectory (``BatchResult``), from the true state at the ticks:

- diverged: the state is not finite or |pitch| exceeds ``pitch_limit`` (default: the
  controller's max_tilt, beyond which (4) is guarded and no longer the paper's law).
  A diverged trajectory is frozen at that tick (taken out of the batch).
- settle time: the first tick after which |x - x_d| <= 1 cm, |z - z_d| <= 5 mm and
  |pitch| <= 0.5 deg hold at every tick to the end (the bands of
  ``pvtol_control.studies.settling.SETTLE_BANDS``; 0 if they always hold).
- failed: diverged, or not settled by the end (still outside a band at the last tick).
"""

from dataclasses import dataclass
import math

import numpy as np

from pvtol_control.core import frames
from pvtol_control.core.observer import axis_transition
from pvtol_control.core.rk4 import rk4_step
from pvtol_control.nodes.params import CONTROLLER_PARAMS, NODE_NAME
from pvtol_control.nodes.paramspec import defaults, load_params_file, ParamError, validate
from pvtol_control.nodes.paramspec import whole_ratio
from pvtol_control.studies.settling import SETTLE_BANDS
from pvtol_sim.params import NODE_NAME as SIM_NODE, SIM_PARAMS

_G = frames.GRAVITY

#: The pvtol_sim parameters the batch uses; their defaults come from SIM_PARAMS.
SIM_USED = ('epsilon', 'x0', 'z0', 'vx0', 'vz0', 'pitch0', 'pitch_rate0', 'physics_rate_hz',
            'pose_rate_hz', 'imu_rate_hz', 'ground_contact', 'disturbance_ax',
            'disturbance_az')
SIM_DEFAULTS = {name: value for name, value in defaults(SIM_PARAMS).items()
                if name in SIM_USED}

#: pvtol_sim parameters the batch does not model: they must be zero (or absent).
_UNMODELLED = ('pose_noise_m', 'pitch_noise_rad', 'gyro_noise_rad_s', 'sensor_delay_s',
               'gust_ax')


@dataclass(frozen=True)
class BatchSettings:
    """Gains (the controller's validated parameters), target and sim settings of a file."""

    gains: dict
    sim: dict

    @property
    def setpoint(self):
        """Return the hover target (x, z) in world [m]."""
        return self.gains['setpoint_x'], self.gains['setpoint_z']

    @classmethod
    def from_file(cls, path):
        """Read the pvtol_controller and pvtol_sim sections of a ROS 2 params file."""
        gains = load_params_file(path, NODE_NAME, CONTROLLER_PARAMS)
        if gains['u1_min'] >= gains['u1_max']:     # as ControllerConfig.from_params
            raise ParamError(f'{path}: u1_min ({gains["u1_min"]}) must be below u1_max '
                             f'({gains["u1_max"]})')
        raw = load_params_file(path, SIM_NODE)
        return cls(gains, sim_settings(raw, str(path)))

    @classmethod
    def defaults(cls):
        """Return the paper's gains and scenario (the parameter defaults)."""
        return cls(validate(CONTROLLER_PARAMS, {}), dict(SIM_DEFAULTS))


def sim_settings(raw, where='pvtol_sim'):
    """Return the sim settings the batch uses from a pvtol_sim section, checked as the sim does."""
    try:
        values = validate(SIM_PARAMS, raw)
    except ParamError as error:
        raise ParamError(f'{where} [{SIM_NODE}]: {error}') from None
    for name in _UNMODELLED:
        if values[name] != 0.0:
            raise ParamError(f'{where} [{SIM_NODE}]: {name} = {values[name]!r}: the batch '
                             'simulator has no sensor noise, delay or gust; use pvtol_sim')
    return {name: values[name] for name in SIM_USED}


@dataclass
class BatchResult:
    """Outcome of each trajectory (arrays of length N; times in s, angles in rad)."""

    epsilon: np.ndarray
    pitch0: np.ndarray
    settle_time: np.ndarray     #: NaN when failed
    failed: np.ndarray          #: diverged or not settled by the end
    diverged: np.ndarray        #: non-finite or |pitch| > pitch_limit at a tick
    fail_time: np.ndarray       #: tick at which it diverged, NaN if it did not
    max_abs_pitch: np.ndarray   #: largest |pitch| at the ticks (until divergence)
    final: np.ndarray           #: (6, N) true ROS state (x, vx, z, vz, pitch, rate) at the end
    t: np.ndarray               #: tick times
    records: dict = None        #: with record=True: 'x', 'z', 'pitch', 'u1', 'u2' (ticks, N)


class _DirectKernel:
    """RK4 of model (2): ``rk4.rk4_step``, the plant's, over arrays (8 sin/cos per step)."""

    def __init__(self, x, vx, y, vy, th, w, h, eps, dx, dy, ground):
        self.s = np.array([x, vx, y, vy, th, w], dtype=float)
        self.h, self.eps, self.dx, self.dy, self.ground = h, eps, dx, dy, ground

    def state(self):
        return tuple(self.s)

    def checksum(self):
        return self.s.sum()

    def compress(self, keep):
        self.s = self.s[:, keep]
        self.eps = self.eps[keep]

    def hold(self, u1, u2, n_steps, snaps):
        h, eps, dx, dy = self.h, self.eps, self.dx, self.dy
        sin, cos = np.sin, np.cos
        for k in range(n_steps):
            for take in snaps.get(k, ()):
                take(self.state())
            new = np.array(rk4_step(self.s, u1, u2, eps, h, dx, dy, sin, cos))
            if self.ground:
                down = (new[2] <= 0.0) & (new[3] <= 0.0)
                if down.any():
                    new[1:4, down] = 0.0
            self.s = new


class _RotationKernel:
    """
    The same RK4 step with the stage angles as complex rotations (see the module doc).

    Per physics step: 16 in-place complex array operations and no sine or cosine.  The
    rotation z = exp(i theta) is carried from hold to hold and recomputed from theta every
    ``REANCHOR`` holds, so that rounding in the products cannot build up (it stays near
    1e-15); beta, which depends on the new u2, is computed at every hold.
    """

    REANCHOR = 20

    def __init__(self, x, vx, y, vy, th, w, h, eps, dx, dy, ground):
        n = np.shape(th)[0]
        self.p = np.empty(n, complex)
        self.p.real, self.p.imag = x, y
        self.v = np.empty(n, complex)
        self.v.real, self.v.imag = vx, vy
        self.th = np.array(th, dtype=float)
        self.w = np.array(w, dtype=float)
        self.h, self.eps, self.ground = h, eps, ground
        d = complex(dx, dy) - 1j
        self.c_p = 0.5 * h * h * d     # the constant of the position sum, (h^2/2)(D - i)
        self.c_v = h * d               # the constant of the velocity sum, h (D - i)
        self._alloc(n)

    def _alloc(self, n):
        self.buf = np.empty((11, n), complex)
        self.z = np.empty(n, complex)
        self._since_anchor = self.REANCHOR

    def state(self):
        return self.p.real, self.v.real, self.p.imag, self.v.imag, self.th, self.w

    def checksum(self):
        return self.p.sum() + self.v.sum() + self.w.sum()

    def compress(self, keep):
        self.p, self.v = self.p[keep], self.v[keep]
        self.th, self.w, self.eps = self.th[keep], self.w[keep], self.eps[keep]
        self._alloc(self.th.shape[0])

    def hold(self, u1, u2, n_steps, snaps):
        h = self.h
        p, v = self.p, self.v
        z1, z2, z3, z4, rb, cq, q2, wp, wv, tmp, t23 = self.buf
        z = z4
        th0, w0 = self.th, self.w
        # z1 = exp(i theta), rb = exp(i beta_0), cq = exp(-i e), q2 = exp(2 i e).
        if self._since_anchor >= self.REANCHOR:
            np.cos(th0, out=self.z.real)
            np.sin(th0, out=self.z.imag)
            self._since_anchor = 0
        self._since_anchor += 1
        z1[:] = self.z
        e = (0.25 * h * h) * u2
        beta = 0.5 * h * w0 + e
        np.cos(beta, out=rb.real)
        np.sin(beta, out=rb.imag)
        if np.max(np.abs(e), initial=0.0) < 1e-4:
            e2 = e * e
            cq.real = 1.0 - e2 * (0.5 - e2 / 24.0)
            cq.imag = e * (e2 * (1.0 / 6.0 - e2 / 120.0) - 1.0)
        else:
            np.cos(e, out=cq.real)
            np.sin(-e, out=cq.imag)
        np.multiply(cq, cq, out=q2)
        np.conjugate(q2, out=q2)
        # W = eps u2 + i u1, scaled for the two sums.
        wp.real = self.eps * u2
        wp.imag = u1
        np.multiply(wp, h / 6.0, out=wv)
        np.multiply(wp, h * h / 6.0, out=wp)
        c_p, c_v = self.c_p, self.c_v
        ground = self.ground
        multiply, add = np.multiply, np.add
        for k in range(n_steps):
            for take in snaps.get(k, ()):
                take(self._state_at(k, u2))
            multiply(rb, z1, out=z3)
            multiply(rb, z3, out=z)
            multiply(cq, z3, out=z2)
            add(z2, z3, out=t23)
            add(z1, t23, out=z3)            # z3 := z1 + z2 + z3
            add(z3, t23, out=t23)
            add(t23, z, out=t23)            # t23 := z1 + 2 z2 + 2 z3 + z4
            multiply(v, h, out=tmp)
            p += tmp
            multiply(wp, z3, out=tmp)
            p += tmp
            p += c_p
            multiply(wv, t23, out=tmp)
            v += tmp
            v += c_v
            rb *= q2
            z1, z = z, z1
            if ground and p.imag.min(initial=1.0) <= 0.0:
                down = (p.imag <= 0.0) & (v.imag <= 0.0)
                if down.any():
                    p.imag[down] = 0.0
                    v[down] = 0.0
        self.z[:] = z1
        t = n_steps * h
        self.th = th0 + t * w0 + (0.5 * t * t) * u2
        self.w = w0 + t * u2

    def _state_at(self, k, u2):
        t = k * self.h
        th = self.th + t * self.w + (0.5 * t * t) * u2
        return self.p.real, self.v.real, self.p.imag, self.v.imag, th, self.w + t * u2


_KERNELS = {'direct': _DirectKernel, 'rotation': _RotationKernel}


def _sat(x, eta):
    # sigma_eta of (17); np.minimum/np.maximum: the same values as np.clip, less overhead.
    return np.minimum(np.maximum(x, -eta), eta)


def nested_u2(ex, vx, th, w, a, b, c, d):
    """Nested saturations (65) over arrays, the operations of ``law.nested_saturations``."""
    s5 = 3.0 * th + w - 3.0 * vx - ex
    s3 = 2.0 * th + w - vx + _sat(s5, d)
    s1 = th + w + _sat(s3, c)
    s0 = w + _sat(s1, b)
    return -_sat(s0, a)


def lqr_u2(ex, vx, th, w, k, a):
    """LQR baseline u2 = -sat_a(K (x - x_d, x', theta, theta')) over arrays (see ``lqr``)."""
    return -_sat(k[0] * ex + k[1] * vx + k[2] * th + k[3] * w, a)


def simulate(settings, epsilon, pitch0, duration, controller='nested', lqr_gain=None,
             pitch_limit=None, method='rotation', record=False, progress=None):
    """
    Fly N closed-loop trajectories of (2), (4)-(5), (65) or LQR, (66) at once.

    ``epsilon`` and ``pitch0`` [rad] are broadcast to N trajectories; every other initial
    condition and rate comes from ``settings`` (a ``BatchSettings``).  ``controller`` is
    'nested' (65) or 'lqr' (``lqr_gain``: K of ``lqr.lateral_gain``).  ``progress``, if
    given, is called with the fraction done.  Returns a ``BatchResult``.
    """
    if not (math.isfinite(duration) and duration > 0.0):
        raise ValueError(f'duration must be positive and finite, got {duration!r}')
    if controller not in ('nested', 'lqr'):
        raise ValueError(f"controller must be 'nested' or 'lqr', got {controller!r}")
    if controller == 'lqr' and lqr_gain is None:
        raise ValueError("controller 'lqr' needs lqr_gain (see lqr.lateral_gain)")
    eps, th_init = np.broadcast_arrays(np.asarray(epsilon, dtype=float),
                                       np.asarray(pitch0, dtype=float))
    eps = np.array(eps, dtype=float).ravel()
    th_init = np.array(th_init, dtype=float).ravel()
    n_all = eps.shape[0]
    g, sim = settings.gains, settings.sim
    rate = sim['physics_rate_hz']
    h = 1.0 / rate
    n_ctrl = whole_ratio(rate, g['rate_hz'], 'the controller rate_hz')
    n_pose = whole_ratio(rate, sim['pose_rate_hz'], 'pose_rate_hz')
    n_imu = whole_ratio(rate, sim['imu_rate_hz'], 'imu_rate_hz')
    steps = int(round(duration * rate))
    n_ticks = steps // n_ctrl + 1
    limit = g['max_tilt'] if pitch_limit is None else pitch_limit
    # The observer's matrices for the interval between the first two ticks, as cached by
    # Observer._transitions (later intervals differ from it by rounding only).
    dt = n_ctrl * h - 0.0
    (px, ax, bx) = axis_transition(g['k11'], g['k12'], dt)
    (py, ay, by) = axis_transition(g['k21'], g['k22'], dt)
    sx, sz = settings.setpoint
    xd, yd = frames.position_to_paper(sx, sz)
    a1, a2, a, b, c, d = (g[k] for k in ('a1', 'a2', 'a', 'b', 'c', 'd'))
    cos_min = math.cos(g['max_tilt'])
    u1_min, u1_max = g['u1_min'], g['u1_max']
    lqr_k = [float(v) for v in lqr_gain] if controller == 'lqr' else None

    x_p, y_p = frames.position_to_paper(sim['x0'], sim['z0'])
    vx_p, vy_p = frames.velocity_to_paper(sim['vx0'], sim['vz0'])
    ones = np.ones(n_all)
    kernel = _KERNELS[method](x_p * ones, vx_p * ones, y_p * ones, vy_p * ones, th_init,
                              sim['pitch_rate0'] * ones, h, eps.copy(),
                              -sim['disturbance_ax'] / _G, sim['disturbance_az'] / _G,
                              sim['ground_contact'])
    idx = np.arange(n_all)              # original index of each active trajectory
    last_out = np.full(n_all, -1)       # last tick outside a settle band; -1: never
    max_pitch = np.zeros(n_all)
    fail_time = np.full(n_all, np.nan)
    final = np.full((6, n_all), np.nan)
    t_ticks = (np.arange(n_ticks) * n_ctrl) * h     # t = i h, as the runner's clock
    records = None
    if record:
        names = ('x', 'z', 'pitch', 'u1', 'u2')
        records = {k: np.full((n_ticks, n_all), np.nan) for k in names}
    # Per active trajectory: observer, held measurement and command, newest samples, and
    # the outcome so far (scattered to the original indices when it leaves the batch).
    act = {}
    snap = {}
    track = {'last': last_out.copy(), 'maxp': max_pitch.copy()}

    def leave(sel):
        gone = idx[sel]
        last_out[gone] = track['last'][sel]
        max_pitch[gone] = track['maxp'][sel]
        final[:, gone] = ros(state)[:, sel]

    def take_pose(state):
        snap['x'], snap['y'], snap['th'] = state[0].copy(), state[2].copy(), state[4].copy()

    def take_imu(state):
        snap['w'] = state[5].copy()

    def ros(state):
        x, vx, y, vy, th, w = state
        return np.array([x * -_G, vx * -_G, y * _G, vy * _G, th, w])

    def snaps_for(i0):
        """Return the samples to take in the hold [i0, i0 + n_ctrl): the newest before i1."""
        i1 = i0 + n_ctrl
        out = {}
        for step, take in ((i1 // n_pose * n_pose, take_pose), (i1 // n_imu * n_imu, take_imu)):
            if i0 <= step < i1:
                out.setdefault(step - i0, []).append(take)
        return out

    report_every = max(1, n_ticks // 100)
    with np.errstate(all='ignore'):
        for m in range(n_ticks):
            i = m * n_ctrl
            t = i * h
            state = kernel.state()
            if i % n_pose == 0:
                take_pose(state)
            if i % n_imu == 0:
                take_imu(state)
            x_t, vx_t, y_t, vy_t, th_t, w_t = state
            # Divergence: freeze (take out) what is not finite or tipped over.
            ok = np.abs(th_t) <= limit
            if not np.isfinite(kernel.checksum()):
                ok &= np.isfinite(x_t + vx_t + y_t + vy_t + w_t)
            if not ok.all():
                bad = ~ok
                fail_time[idx[bad]] = t
                leave(bad)
                idx = idx[ok]
                kernel.compress(ok)
                for group in (act, snap, track):
                    for key in group:
                        group[key] = group[key][ok]
                state = kernel.state()
                x_t, vx_t, y_t, vy_t, th_t, w_t = state
                if idx.size == 0:
                    break
            # Settle bands and largest pitch, from the true state in ROS units.
            out = ((np.abs(x_t * -_G - sx) > SETTLE_BANDS['x'])
                   | (np.abs(y_t * _G - sz) > SETTLE_BANDS['z'])
                   | (np.abs(th_t) > SETTLE_BANDS['pitch']))
            np.putmask(track['last'], out, m)
            np.maximum(track['maxp'], np.abs(th_t), out=track['maxp'])
            # Controller tick: the measurements go through metres as in the messages.
            xm = (snap['x'] * _G) / _G
            ym = (snap['y'] * _G) / _G
            thm, wm = snap['th'], snap['w']
            sin_m, cos_m = np.sin(thm), np.cos(thm)
            if m == 0:
                h1, h2, h3, h4 = xm.copy(), np.zeros_like(xm), ym.copy(), np.zeros_like(xm)
            else:
                u1_held = act['u1']
                wx0 = -act['sin'] * u1_held
                wx1 = -sin_m * u1_held
                wy0 = act['cos'] * u1_held - 1.0
                wy1 = cos_m * u1_held - 1.0
                x0, y0 = act['xm'], act['ym']
                dxm, dwx, dym, dwy = xm - x0, wx1 - wx0, ym - y0, wy1 - wy0
                h1, h2, h3, h4 = act['h1'], act['h2'], act['h3'], act['h4']
                h1, h2, h3, h4 = (
                    px[0] * h1 + px[1] * h2 + ax[0] * x0 + ax[1] * wx0 + bx[0] * dxm
                    + bx[1] * dwx,
                    px[2] * h1 + px[3] * h2 + ax[2] * x0 + ax[3] * wx0 + bx[2] * dxm
                    + bx[3] * dwx,
                    py[0] * h3 + py[1] * h4 + ay[0] * y0 + ay[1] * wy0 + by[0] * dym
                    + by[1] * dwy,
                    py[2] * h3 + py[3] * h4 + ay[2] * y0 + ay[3] * wy0 + by[2] * dym
                    + by[3] * dwy)
            # Altitude law (4)-(5) with the guards of law.altitude_law.
            r = -a1 * h4 - a2 * (ym - yd)
            u1 = (r + 1.0) / np.maximum(cos_m, cos_min)
            u1 = np.maximum(np.minimum(u1, u1_max), u1_min)
            if lqr_k is None:
                u2 = nested_u2(xm - xd, h2, thm, wm, a, b, c, d)
            else:
                u2 = lqr_u2(xm - xd, h2, thm, wm, lqr_k, a)
            act.update(h1=h1, h2=h2, h3=h3, h4=h4, xm=xm, ym=ym, sin=sin_m, cos=cos_m, u1=u1)
            if record:
                rs = ros(state)
                records['x'][m, idx] = rs[0]
                records['z'][m, idx] = rs[2]
                records['pitch'][m, idx] = rs[4]
                records['u1'][m, idx] = u1
                records['u2'][m, idx] = u2
            if m == n_ticks - 1:
                leave(np.ones(idx.shape, bool))
                break
            kernel.hold(u1, u2, n_ctrl, snaps_for(i))
            if progress is not None and m % report_every == 0:
                progress((m + 1) / n_ticks)
    if progress is not None:
        progress(1.0)
    diverged = np.isfinite(fail_time)
    unsettled = last_out >= n_ticks - 1
    settle = np.append(t_ticks, np.nan)[last_out + 1]     # last_out = -1: t_ticks[0] = 0
    failed = diverged | unsettled
    settle[failed] = np.nan
    return BatchResult(eps, th_init, settle, failed, diverged, fail_time, max_pitch, final,
                       t_ticks, records)
