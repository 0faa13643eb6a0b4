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
What serves the nodes: parameters, their specs and files, the supervisor and the node.

params (one table per node); paramspec (declaring, checking and loading them);
configfiles (finding config/); supervisor (the controller node's behaviour without ROS);
tickinputs (inputs queued for a node's tick: their order, depth and losses, without ROS);
ticker (a steady-clock tick thread); cdr (the streamed messages' serialized form);
rosnode (the rclpy helpers the nodes share); controller_node (the controller node).
"""
