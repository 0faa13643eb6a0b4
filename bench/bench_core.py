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
Control step and embedded runner, each against a naive baseline in the same run.

- control step: ``Controller.step`` (observer (66) + laws (4)-(5), (65), plain floats)
  against the same equations written the obvious way with numpy arrays.
- control step with a jittery period (a ROS timer's dt, or the samples' stamps, is never
  the same twice, so the observer's transition is computed every tick): the closed form
  (``observer.transition``) against the 6 x 6 matrix exponential it replaced.
- runner: simulated seconds per wall second of ``runner.simulate`` on the paper's
  60 s experiment, against the same loop with a numpy-array generic RK4 plant; and the
  trajectory error against a fine-step (20x smaller physics step) reference run.
"""

import dataclasses
import math
import time

import numpy as np
from pvtol_control.core import frames, observer
from pvtol_control.core.controller import Controller
from pvtol_control.core.observer import axis_transition
from pvtol_control.nodes.configfiles import find_config
from pvtol_sim import runner
from pvtol_sim.runner import Scenario, simulate


class NaiveController:
    """The controller written the obvious way: numpy arrays and np.clip everywhere."""

    def __init__(self, cfg, setpoint):
        self.cfg = cfg
        self.xd = np.array(frames.position_to_paper(*setpoint))
        tx = axis_transition(cfg.k11, cfg.k12, 1.0 / cfg.rate_hz)
        ty = axis_transition(cfg.k21, cfg.k22, 1.0 / cfg.rate_hz)
        self.m = [[np.array(a).reshape(2, 2) for a in t] for t in (tx, ty)]
        self.est = None
        self.held = None

    def step(self, t, x, z, pitch, rate):
        cfg = self.cfg
        meas = np.array([-x / frames.GRAVITY, z / frames.GRAVITY])
        if self.est is None:
            self.est = [np.array([meas[0], 0.0]), np.array([meas[1], 0.0])]
        else:
            m0, th0, u1 = self.held
            w0 = np.array([-np.sin(th0) * u1, np.cos(th0) * u1 - 1.0])
            w1 = np.array([-np.sin(pitch) * u1, np.cos(pitch) * u1 - 1.0])
            for i in range(2):
                phi, g0, g1 = self.m[i]
                v0 = np.array([m0[i], w0[i]])
                v1 = np.array([meas[i], w1[i]])
                self.est[i] = phi @ self.est[i] + g0 @ v0 + g1 @ (v1 - v0)
        vx, vy = self.est[0][1], self.est[1][1]
        r = -cfg.a1 * vy - cfg.a2 * (meas[1] - self.xd[1])
        c = max(np.cos(pitch), np.cos(cfg.max_tilt))
        u1 = float(np.clip((r + 1.0) / c, cfg.u1_min, cfg.u1_max))
        e = meas[0] - self.xd[0]
        s5 = np.clip(3 * pitch + rate - 3 * vx - e, -cfg.d, cfg.d)
        s3 = np.clip(2 * pitch + rate - vx + s5, -cfg.c, cfg.c)
        s1 = np.clip(pitch + rate + s3, -cfg.b, cfg.b)
        u2 = float(-np.clip(rate + s1, -cfg.a, cfg.a))
        self.held = (meas, pitch, u1)
        return u1, u2


def time_per_call(fn, n):
    t0 = time.perf_counter()
    for k in range(n):
        fn(k)
    return (time.perf_counter() - t0) / n


def bench_control_step(scenario, n=50000):
    ctrl = Controller(scenario.controller, scenario.setpoint)
    naive = NaiveController(scenario.controller, scenario.setpoint)
    dt = 1.0 / scenario.controller.rate_hz

    def inputs(k):
        return (k * dt, 0.3 * math.sin(0.01 * k), 0.1 + 0.05 * math.cos(0.02 * k),
                0.1 * math.sin(0.03 * k), 0.05 * math.cos(0.03 * k))
    worst = max(abs(ctrl.step(*inputs(k)).u2 - naive.step(*inputs(k))[1]) for k in range(200))
    assert worst < 1e-12, f'the naive baseline disagrees with the controller by {worst}'
    ctrl.reset()
    naive.est = None
    precomputed = [inputs(k) for k in range(n)]
    fast = time_per_call(lambda k: ctrl.step(*precomputed[k]), n)
    slow = time_per_call(lambda k: naive.step(*precomputed[k]), n // 10)
    return fast, slow


def numpy_rk4_plant_advance(plant, h):
    """Replace Plant.advance by a generic numpy RK4 (the naive baseline)."""
    cfg = plant.config

    def rhs(s, u1, u2, dx, dy):
        return np.array([s[1], -np.sin(s[4]) * u1 + cfg.epsilon * np.cos(s[4]) * u2 + dx,
                         s[3], np.cos(s[4]) * u1 + cfg.epsilon * np.sin(s[4]) * u2 - 1 + dy,
                         s[5], u2])

    u1, u2 = plant._command if plant.motors_on(plant.t) else (0.0, 0.0)
    ax, az = cfg.disturbance(plant.t + 0.5 * h)
    args = (u1, u2, -ax / frames.GRAVITY, az / frames.GRAVITY)
    s = np.array(plant.state)
    k1 = rhs(s, *args)
    k2 = rhs(s + 0.5 * h * k1, *args)
    k3 = rhs(s + 0.5 * h * k2, *args)
    k4 = rhs(s + h * k3, *args)
    state = tuple(float(v) for v in s + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4))
    if cfg.ground_contact and state[2] <= 0.0 and state[3] <= 0.0:
        state = (state[0], 0.0, 0.0, 0.0, state[4], state[5])
    plant.state = state
    plant.t += h


def bench_runner(scenario, duration=60.0):
    best = math.inf
    for _ in range(3):
        t0 = time.perf_counter()
        rows = simulate(scenario, duration)
        best = min(best, time.perf_counter() - t0)
    fine = dataclasses.replace(scenario, sim=dataclasses.replace(
        scenario.sim, physics_rate_hz=scenario.sim.physics_rate_hz * 20))
    ref = simulate(fine, duration)
    error = max(max(abs(a - b) for a, b in zip(rows[c], ref[c])) for c in ('x', 'z'))
    original = runner.Plant.advance
    runner.Plant.advance = numpy_rk4_plant_advance
    try:
        t0 = time.perf_counter()
        base_rows = simulate(scenario, duration)
        base = time.perf_counter() - t0
    finally:
        runner.Plant.advance = original
    base_error = max(abs(a - b) for a, b in zip(base_rows['x'], rows['x']))
    assert base_error < 1e-9, f'the baseline run differs from the runner by {base_error} m'
    return duration / best, duration / base, error


def bench_jittery_step(scenario, n=5000):
    """Control step with dt varying by +-1 ms: closed-form transition against the expm."""
    dt = 1.0 / scenario.controller.rate_hz

    def timed(transition):
        saved = observer.transition
        observer.transition = transition
        try:
            ctrl = Controller(scenario.controller, scenario.setpoint)
            t = [0.0]

            def step(k):
                t[0] += dt + 1e-3 * math.sin(1.7 * k)
                ctrl.step(t[0], 0.3 * math.sin(0.01 * k), 0.1, 0.01, 0.0)
            return time_per_call(step, n)
        finally:
            observer.transition = saved
    return timed(observer.transition), timed(axis_transition)


def run():
    scenario = Scenario.from_file(find_config())
    fast, slow = bench_control_step(scenario)
    print(f'control step: {fast * 1e6:.2f} us; naive numpy baseline {slow * 1e6:.2f} us; '
          f'speed-up {slow / fast:.1f}x (target <= 5 us)')
    jitter, jitter_expm = bench_jittery_step(scenario)
    print(f'control step, jittery dt: {jitter * 1e6:.1f} us with the closed-form transition; '
          f'{jitter_expm * 1e6:.1f} us with the matrix exponential; speed-up '
          f'{jitter_expm / jitter:.1f}x')
    rtf, base_rtf, error = bench_runner(scenario)
    print(f'runner, 60 s paper run at {scenario.sim.physics_rate_hz:g} Hz physics: '
          f'{rtf:.0f}x real time; numpy-RK4 baseline {base_rtf:.0f}x; '
          f'speed-up {rtf / base_rtf:.1f}x (target >= 1000x)')
    print(f'runner trajectory error against a 20x finer physics step: {error:.2e} m '
          f'(target <= 1e-6 m)')
    return {'control_step_us': fast * 1e6, 'baseline_control_step_us': slow * 1e6,
            'jittery_step_us': jitter * 1e6, 'jittery_step_expm_us': jitter_expm * 1e6,
            'jittery_step_speedup': jitter_expm / jitter,
            'control_step_speedup': slow / fast, 'realtime_factor': rtf,
            'baseline_realtime_factor': base_rtf, 'runner_speedup': rtf / base_rtf,
            'max_error_m': error}
