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
The simulator's parameters, re-exported from their one place, pvtol_control.nodes.params.

Shared by the sim node and the embedded runner.  Defaults are the paper's scenario:
the vehicle starts at rest at the origin with pitch -6 degrees and no coupling.
"""

from pvtol_control.nodes.params import SIM_NODE_NAME as NODE_NAME, SIM_PARAMS

__all__ = ['NODE_NAME', 'SIM_PARAMS']
