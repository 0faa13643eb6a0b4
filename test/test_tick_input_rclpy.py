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
rosnode.TickInput against a live rclpy (skipped where there is none).

A taken subscription wakes nobody and gives its messages to take(), oldest first; a
full history's losses are estimated; where the take call is missing the input falls
back to a callback per message by itself, and still delivers, with arrival times.
"""

import os
import time

from pvtol_control.nodes import cdr
import pytest

rclpy = pytest.importorskip('rclpy', reason='rclpy is not installed (source ROS 2 Jazzy); '
                            'the queue logic is tested without it in test_tickinputs.py')
PoseStamped = pytest.importorskip('geometry_msgs.msg').PoseStamped
TickInput = pytest.importorskip('pvtol_control.nodes.rosnode').TickInput
SingleThreadedExecutor = pytest.importorskip('rclpy.executors').SingleThreadedExecutor
_qos = pytest.importorskip('rclpy.qos')
QOS = _qos.QoSProfile(depth=5, reliability=_qos.ReliabilityPolicy.RELIABLE)


@pytest.fixture
def node():
    os.environ['ROS_DOMAIN_ID'] = os.environ.get('PVTOL_TEST_DOMAIN_ID', '77')
    context = rclpy.context.Context()
    rclpy.init(context=context)
    n = rclpy.create_node(f'tick_input_{os.getpid()}', context=context,
                          namespace=f'/tick_input_{os.getpid()}')
    yield n
    n.destroy_node()
    rclpy.shutdown(context=context)


def publish(node, pub, count, start=0, period=0.01):
    for i in range(start, start + count):
        msg = PoseStamped()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(i * period * 1e9), 10**9)
        msg.pose.position.x = float(i)
        pub.publish(msg)


def wait_until(condition, timeout=3.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and not condition():
        time.sleep(0.01)
    return condition()


def test_taken_messages_wake_no_one_and_come_oldest_first(node):
    calls = []
    tick_input = TickInput(node, PoseStamped, 'pose', QOS, 20, cdr.stamp_or_nan,
                           time.monotonic, raw=True)
    assert tick_input.path == 'take'
    tick_input.sub.callback = calls.append          # would show a callback that ran
    pub = node.create_publisher(PoseStamped, 'pose', QOS)
    assert wait_until(lambda: pub.get_subscription_count() == 1)
    publish(node, pub, 12)
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    started = time.monotonic()
    executor.spin_once(timeout_sec=0.3)            # nothing to wake it: the full timeout
    assert time.monotonic() - started >= 0.25 and calls == []
    taken = []
    assert wait_until(lambda: taken.extend(tick_input.take()) or len(taken) >= 12)
    xs = [cdr.decode_pose_stamped(data)[2][0] for data, received in taken]
    assert xs == [float(i) for i in range(12)]
    assert all(received is None for _, received in taken)
    assert tick_input.lost == 0 and tick_input.take() == []
    executor.shutdown()


def test_a_full_history_loses_its_oldest_and_the_loss_is_estimated(node):
    tick_input = TickInput(node, PoseStamped, 'pose', QOS, 20, cdr.stamp_or_nan,
                           time.monotonic, raw=True)
    pub = node.create_publisher(PoseStamped, 'pose', QOS)
    assert wait_until(lambda: pub.get_subscription_count() == 1)
    publish(node, pub, 10)
    first = []
    assert wait_until(lambda: first.extend(tick_input.take()) or len(first) >= 10)
    publish(node, pub, 30, start=10)               # 30 into a history of 20
    time.sleep(0.3)
    taken = tick_input.take()
    xs = [cdr.decode_pose_stamped(data)[2][0] for data, _ in taken]
    assert xs == [float(i) for i in range(20, 40)]
    assert tick_input.lost == 10 and tick_input.full_takes == 1


class _NoTake:
    """A subscription handle of an rclpy without take_message."""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


class _OldSubscription:
    handle = _NoTake()
    msg_type = PoseStamped
    raw = True


def test_without_a_take_it_falls_back_to_callbacks_and_still_delivers(node):
    tick_input = TickInput(node, PoseStamped, 'pose', QOS, 20, cdr.stamp_or_nan,
                           time.monotonic, raw=True)
    node.destroy_subscription(tick_input.sub)
    tick_input.sub = _OldSubscription()
    assert tick_input.take() == []                 # the first take finds no take_message
    assert tick_input.path == 'callbacks'
    assert 'AttributeError' in tick_input.fallback_reason
    pub = node.create_publisher(PoseStamped, 'pose', QOS)
    assert wait_until(lambda: pub.get_subscription_count() == 1)
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    before = time.monotonic()
    publish(node, pub, 5)
    deadline = time.monotonic() + 3.0
    while len(tick_input.queue) < 5 and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.1)
    taken = tick_input.take()
    assert [cdr.decode_pose_stamped(d)[2][0] for d, _ in taken] == [0.0, 1.0, 2.0, 3.0, 4.0]
    assert all(before <= received <= time.monotonic() for _, received in taken)
    executor.shutdown()
