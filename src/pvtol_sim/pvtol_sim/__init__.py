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
The PVTOL plant of the paper, model (1)-(2), and what flies it in simulation.

- the plant: model, plant (with its sensors), params (the pvtol_sim node's table);
- the embedded runner (runner, ``python -m pvtol_sim``), its stepper and the sim node;
- the batch simulator (batch) and the robustness sweeps (``python -m pvtol_sim.analysis``);
- the MAVLink vehicle simulator: mavlink_vehicle (the wiring: parameters, link, dispatch,
  telemetry, event log, command line), the firmwares ardupilot and px4 (in the shape of
  firmware), airframe (the SITL quad's constants and physics); mavlink_runner (the
  bridge and the vehicle in lockstep) and figures.
"""
