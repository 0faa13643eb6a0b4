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
The embedded runner: controller and plant in one process, timed as the ROS graph is.

The controller ticks at its rate (20 Hz) and holds its output between ticks
(zero-order hold); the plant steps by RK4 at the physics rate; the sensors sample at
their rates, with noise and delay, and the controller sees the newest sample that has
arrived.  Fixed step, as fast as possible.  The params files of config/ describe a
scenario for this runner and for the ROS nodes alike.
"""

from dataclasses import dataclass
import math

from pvtol_control.core.controller import Controller, ControllerConfig
from pvtol_control.nodes.params import CONTROLLER_PARAMS, NODE_NAME as CONTROLLER_NODE
from pvtol_control.nodes.paramspec import load_params_file, whole_ratio
from pvtol_control.studies.settling import SETTLE_BANDS, settle_time
from pvtol_sim.params import NODE_NAME as SIM_NODE, SIM_PARAMS
from pvtol_sim.plant import Plant, Sensors, SimConfig

#: CSV columns, in order: SI units, ROS frames; u1 is thrust/weight as in the paper.
COLUMNS = ('t', 'x', 'z', 'pitch', 'pitch_rate', 'u1', 'u2', 'vx_est', 'vz_est', 'vx', 'vz')


@dataclass(frozen=True)
class Scenario:
    """Everything a run needs: controller, plant and target."""

    controller: ControllerConfig
    sim: SimConfig
    setpoint: tuple

    @classmethod
    def from_file(cls, path):
        """Read a ROS 2 params file: the pvtol_controller and pvtol_sim sections."""
        ctrl = load_params_file(path, CONTROLLER_NODE, CONTROLLER_PARAMS)
        sim = load_params_file(path, SIM_NODE, SIM_PARAMS)
        return cls(ControllerConfig.from_params(ctrl), SimConfig.from_params(sim),
                   (ctrl['setpoint_x'], ctrl['setpoint_z']))


def simulate(scenario, duration):
    """Run the closed loop for ``duration`` seconds; returns a dict of column lists."""
    if not (math.isfinite(duration) and duration > 0.0):
        raise ValueError(f'duration must be positive and finite, got {duration!r}')
    ccfg, scfg = scenario.controller, scenario.sim
    rate = scfg.physics_rate_hz
    h = 1.0 / rate
    n_ctrl = whole_ratio(rate, ccfg.rate_hz, 'the controller rate_hz')
    n_pose = whole_ratio(rate, scfg.pose_rate_hz, 'pose_rate_hz')
    n_imu = whole_ratio(rate, scfg.imu_rate_hz, 'imu_rate_hz')
    controller = Controller(ccfg, scenario.setpoint)
    plant = Plant(scfg)
    sensors = Sensors(scfg)
    rows = {name: [] for name in COLUMNS}
    pose = imu = None
    u1 = u2 = vx_est = vz_est = math.nan
    steps = int(round(duration * rate))
    for i in range(steps + 1):
        t = i * h
        if i % n_pose == 0 or i % n_imu == 0:
            truth = plant.ros_state()
            if i % n_pose == 0:
                sensors.measure_pose(t, truth)
            if i % n_imu == 0:
                sensors.measure_imu(t, truth)
        if i % n_ctrl == 0:
            arrived = sensors.ready_pose(t)
            if arrived:
                pose = arrived[-1]
            arrived = sensors.ready_imu(t)
            if arrived:
                imu = arrived[-1]
            if pose is not None and imu is not None:
                out = controller.step(t, pose[1], pose[2], pose[3], imu[1])
                u1, u2, vx_est, vz_est = out.u1, out.u2, out.vx_est, out.vz_est
                plant.command(t, u1, u2)
            x, vx, z, vz, pitch, rate_ = plant.ros_state()
            for name, value in zip(COLUMNS, (t, x, z, pitch, rate_, u1, u2, vx_est, vz_est,
                                             vx, vz)):
                rows[name].append(value)
        if i < steps:
            plant.advance(h)
    return rows


def summarize(rows, setpoint):
    """Summarize a run: final state, largest |pitch| and settling times, as a dict."""
    xd, zd = setpoint
    t = rows['t']
    ex = [x - xd for x in rows['x']]
    ez = [z - zd for z in rows['z']]
    return {
        'final_x': rows['x'][-1],
        'final_z': rows['z'][-1],
        'final_pitch_deg': math.degrees(rows['pitch'][-1]),
        'max_abs_pitch_deg': math.degrees(max(abs(p) for p in rows['pitch'])),
        'settle_time_x': settle_time(t, ex, SETTLE_BANDS['x']),
        'settle_time_z': settle_time(t, ez, SETTLE_BANDS['z']),
        'settle_time_pitch': settle_time(t, rows['pitch'], SETTLE_BANDS['pitch']),
        'duration': t[-1],
    }
