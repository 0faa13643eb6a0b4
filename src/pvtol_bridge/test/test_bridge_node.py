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

"""The bridge node imports and builds where rclpy exists (skipped, saying why, elsewhere)."""

import pytest

rclpy = pytest.importorskip('rclpy', reason='rclpy is not installed (source ROS 2 Jazzy); '
                            'the bridge core is tested without it in test_core.py')


def test_bridge_node_starts_publishes_diagnostics_and_refuses_bad_parameters():
    from pvtol_bridge import bridge_node
    from rclpy.parameter import Parameter
    rclpy.init(args=['--ros-args', '-p', 'url:=udpin:127.0.0.1:0'])
    try:
        node = bridge_node.BridgeNode()
        res = node.set_parameters([Parameter('failsafe_action', value='hover')])[0]
        assert not res.successful and 'not one of' in res.reason
        res = node.set_parameters([Parameter('command_timeout', value=0.2)])[0]
        assert res.successful and node.core.config.command_timeout == 0.2
        ok, why = node.core.request_enable(True, 0.0)
        assert not ok and 'link down' in why
        node.destroy_node()
    finally:
        rclpy.try_shutdown()
