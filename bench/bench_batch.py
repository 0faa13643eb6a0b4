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
Batch simulator throughput against the single runner and scipy's solve_ivp, same run.

All three fly the same closed loop (paper gains, 20 Hz zero-order hold, observer (66),
pose 50 Hz / imu 100 Hz) for 60 s runs with (eps, pitch0) drawn from eps in [-0.5, 0.5],
pitch0 in [-20, 20] deg:

- batch: ``pvtol_sim.batch.simulate`` on 2000 trajectories at once, RK4 at the
  single runner's physics step ('rotation' integrator; 'direct' is the plain numpy RK4
  loop, shown for reference);
- single: ``pvtol_sim.runner.simulate``, one trajectory after the other;
- solve_ivp: the runner's Controller, and model (2) integrated by scipy's RK45
  (rtol 1e-8, atol 1e-10) over each hold, restarted at every tick since the input jumps
  there, with t_eval at the pose sample a tick reads; on the ground the linear motion
  stops while the forces push down (the runner's contact rule, in continuous time); on
  the runner's cases that leave the ground at once.

The batch's largest deviation from the single runner (x and z in metres, every tick) is
measured on the single runner's trajectories.
"""

import dataclasses
import math
import time

import numpy as np
from pvtol_control.core import frames
from pvtol_control.core.controller import Controller
from pvtol_control.nodes.configfiles import find_config
from pvtol_control.nodes.paramspec import whole_ratio
from pvtol_sim import batch, model, runner

N_BATCH = 2000
N_DIRECT = 1000
N_SINGLE = 10
N_IVP = 3
DURATION = 60.0


def draw(n, seed=1):
    rng = np.random.default_rng(seed)
    return rng.uniform(-0.5, 0.5, n), np.radians(rng.uniform(-20.0, 20.0, n))


def best_of(fn, repeat):
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def with_case(scenario, eps, pitch0):
    sim = dataclasses.replace(scenario.sim, epsilon=float(eps), pitch0=float(pitch0))
    return dataclasses.replace(scenario, sim=sim)


def solve_ivp_run(scenario, duration):
    """Fly the closed loop with solve_ivp for the plant; return the x, z rows per tick."""
    from scipy.integrate import solve_ivp
    ccfg, scfg = scenario.controller, scenario.sim
    rate = scfg.physics_rate_hz
    h = 1.0 / rate
    n_ctrl = whole_ratio(rate, ccfg.rate_hz, 'rate_hz')
    n_pose = whole_ratio(rate, scfg.pose_rate_hz, 'pose_rate_hz')
    eps = scfg.epsilon
    contact = scfg.ground_contact
    controller = Controller(ccfg, scenario.setpoint)
    state = np.array(frames.ros_state_to_paper(scfg.x0, scfg.vx0, scfg.z0, scfg.vz0,
                                               scfg.pitch0, scfg.pitch_rate0))
    pose = state.copy()
    xs, zs = [], []
    for i in range(0, int(round(duration * rate)) + 1, n_ctrl):
        t = i * h
        x, _, z, _, pitch, _ = frames.paper_state_to_ros(*pose)
        out = controller.step(t, x, z, pitch, state[5])
        xs.append(-state[0] * frames.GRAVITY)
        zs.append(state[2] * frames.GRAVITY)
        u1, u2 = out.u1, out.u2

        def rhs(_, s, u1=u1, u2=u2):
            d = model.paper_rhs(s, u1, u2, eps)
            if contact and s[2] <= 0.0 and s[3] <= 0.0 and d[3] <= 0.0:
                return (0.0, 0.0, 0.0, 0.0, d[4], d[5])     # resting on the ground
            return d

        i1 = i + n_ctrl
        j = i1 // n_pose * n_pose
        t_eval = [j * h, i1 * h] if i < j < i1 else [i1 * h]
        sol = solve_ivp(rhs, (t, i1 * h), state, method='RK45', t_eval=t_eval,
                        rtol=1e-8, atol=1e-10)
        samples = [tuple(sol.y[:, k]) for k in range(sol.y.shape[1])]
        if contact:
            samples = [model.ground_contact(s) for s in samples]
        if i < j < i1:
            pose = np.array(samples[0])
        state = np.array(samples[-1])
        if j == i1:
            pose = state.copy()
    return xs, zs


def run():
    path = find_config()
    scenario = runner.Scenario.from_file(path)
    settings = batch.BatchSettings.from_file(path)
    eps, pitch0 = draw(N_BATCH)
    batch.simulate(settings, eps[:100], pitch0[:100], 1.0)            # warm-up
    t_batch = best_of(lambda: batch.simulate(settings, eps, pitch0, DURATION), 3)
    t_direct = best_of(lambda: batch.simulate(settings, eps[:N_DIRECT], pitch0[:N_DIRECT],
                                              DURATION, method='direct'), 1)
    singles = []

    def single_runs():
        singles.clear()
        for e, p in zip(eps[:N_SINGLE], pitch0[:N_SINGLE]):
            singles.append(runner.simulate(with_case(scenario, e, p), DURATION))
    t_single = best_of(single_runs, 1)
    rec = batch.simulate(settings, eps[:N_SINGLE], pitch0[:N_SINGLE], DURATION,
                         record=True).records
    deviation = 0.0
    for j, rows in enumerate(singles):
        for key in ('x', 'z'):
            ok = np.isfinite(rec[key][:, j])
            deviation = max(deviation, float(np.max(np.abs(rec[key][ok, j]
                                                           - np.array(rows[key])[ok]))))
    ivp_dev = 0.0

    # solve_ivp flies the single runner's cases that leave the ground at once: resting on
    # the ground, the runner's contact rule acts per physics step and a continuous-time
    # integrator cannot follow it exactly (their x then differ by centimetres).
    lifted = [j for j, rows in enumerate(singles) if rows['z'][1] > 0.0][:N_IVP]

    def ivp_runs():
        nonlocal ivp_dev
        for j in lifted:
            xs, zs = solve_ivp_run(with_case(scenario, eps[j], pitch0[j]), DURATION)
            ivp_dev = max(ivp_dev, max(abs(a - b) for a, b in zip(xs, singles[j]['x'])),
                          max(abs(a - b) for a, b in zip(zs, singles[j]['z'])))
    t_ivp = best_of(ivp_runs, 1)

    batch_tps = N_BATCH / t_batch
    direct_tps = N_DIRECT / t_direct
    single_tps = N_SINGLE / t_single
    ivp_tps = len(lifted) / t_ivp
    rate = settings.sim['physics_rate_hz']
    print(f'batch simulator, {DURATION:g} s runs, RK4 at {rate:g} Hz: {batch_tps:.0f} '
          f'trajectories/s ({N_BATCH} at once; target >= 2000/s); plain numpy RK4 loop '
          f'{direct_tps:.0f}/s; speed-up {batch_tps / direct_tps:.1f}x')
    print(f'single runner: {single_tps:.1f} trajectories/s; batch speed-up '
          f'{batch_tps / single_tps:.0f}x')
    print(f'solve_ivp (RK45, rtol 1e-8): {ivp_tps:.2f} trajectories/s; batch speed-up '
          f'{batch_tps / ivp_tps:.0f}x (target >= 1000x); its deviation from the single '
          f'runner {ivp_dev:.1e} m')
    print(f'batch vs single runner, {N_SINGLE} trajectories, x and z at every tick: largest '
          f'deviation {deviation:.1e} m (target <= 1e-9 m)')
    return {'batch_traj_per_s': batch_tps, 'batch_direct_traj_per_s': direct_tps,
            'single_traj_per_s': single_tps, 'solve_ivp_traj_per_s': ivp_tps,
            'batch_vs_single_ratio': batch_tps / single_tps,
            'batch_vs_solve_ivp_ratio': batch_tps / ivp_tps,
            'batch_vs_direct_ratio': batch_tps / direct_tps,
            'max_batch_deviation_m': deviation, 'solve_ivp_deviation_m': ivp_dev}


if __name__ == '__main__':
    run()
