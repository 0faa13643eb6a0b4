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
The paper's PVTOL controller: law (4)-(5), nested saturations (65), observer (66).

One subpackage per role: ``core`` (what the controller is: law, observer, frames,
controller, gains, the RK4 of model (2)), ``nodes`` (what serves the nodes: parameters,
supervisor, node) and ``studies`` (what studies it: the LQR baseline, the settle bands).
"""
