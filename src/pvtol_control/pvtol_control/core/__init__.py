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
What the controller is: the paper's laws, observer and frames, and the controller itself.

law (17), (4)-(5), (65); observer (66); frames (the paper's variables against ROS's);
controller (the loop the node and the runners tick); gains (the checks of the paper's
conditions on them, ``python -m pvtol_control.core.gains``); rk4 (the one RK4 of
model (2), which the plant and the batch simulator step).
"""
