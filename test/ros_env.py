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
What the topic-level tests need, and why they skip where it is missing.

Imported by the test_ros_*.py launch tests.  On a machine without ROS 2 Jazzy (or
without this workspace built and sourced) ``UNAVAILABLE`` says why, and each test file
turns that into one skipped test.  Where it is there, the tests run in a ROS domain of
their own with logs in a temporary directory, so they neither disturb nor hear a graph
the user has running.
"""

import os
import tempfile
import time


def _reason():
    try:
        import launch_ros  # noqa: F401
        import launch_testing  # noqa: F401
        import rclpy  # noqa: F401
    except ImportError as error:
        if os.environ.get('ROS_DISTRO'):
            return (f'this Python cannot import {error.name} although ROS 2 '
                    f'{os.environ["ROS_DISTRO"]} is sourced (make test keeps its venv '
                    "hermetic): run python3 -m pytest with ROS's Python (see the README)")
        return (f'ROS 2 Jazzy is not sourced ({error.name} missing): the topic-level '
                'launch tests run where it is (see the README)')
    from ament_index_python.packages import get_package_share_directory, PackageNotFoundError
    try:
        for package in ('pvtol_control', 'pvtol_sim', 'pvtol_bridge'):
            get_package_share_directory(package)
    except PackageNotFoundError as error:
        return f'{error}: run colcon build and source install/setup.bash first'
    return None


UNAVAILABLE = _reason()

if UNAVAILABLE is None:
    os.environ.setdefault('ROS_LOG_DIR', tempfile.mkdtemp(prefix='pvtol_test_logs_'))
    os.environ['ROS_DOMAIN_ID'] = os.environ.get('PVTOL_TEST_DOMAIN_ID', '77')


def private_mavlink_file(folder, share, vehicle=None, **bridge):
    """
    Write the mavlink params file of ``share`` with a free loopback UDP port; return it.

    Never the default 14550, which a real ground station on this machine may be using
    (the ROS domain does not isolate it).  ``bridge`` overrides the bridge's parameters,
    ``vehicle`` (a dict) the vehicle simulator's.
    """
    import socket

    import yaml
    with open(os.path.join(share, 'config', 'mavlink_ardupilot.yaml')) as stream:
        doc = yaml.safe_load(stream)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(('127.0.0.1', 0))
        port = sock.getsockname()[1]
    doc['/**/pvtol_bridge']['ros__parameters']['url'] = f'udpin:127.0.0.1:{port}'
    doc['/**/pvtol_bridge']['ros__parameters'].update(bridge)
    doc['/**/pvtol_mavlink_vehicle']['ros__parameters']['url'] = f'udpout:127.0.0.1:{port}'
    doc['/**/pvtol_mavlink_vehicle']['ros__parameters'].update(vehicle or {})
    path = os.path.join(folder, 'mavlink.yaml')
    with open(path, 'w') as stream:
        yaml.safe_dump(doc, stream)
    return path


def spin_until(node, condition, timeout):
    """Spin ``node`` until ``condition()`` holds or ``timeout`` wall seconds pass."""
    import rclpy
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        rclpy.spin_once(node, timeout_sec=0.05)
    return condition()


def on_bridge_diagnostics(node, sink, qos):
    """Subscribe ``node`` to /diagnostics; append the bridge's key/values to ``sink``."""
    from diagnostic_msgs.msg import DiagnosticArray

    def on_diag(msg):
        for status in msg.status:
            if status.name.endswith('pvtol_bridge: MAVLink'):
                sink.append({kv.key: kv.value for kv in status.values})
    return node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, qos)


def stamp_s(msg):
    """Return a message header's stamp in seconds."""
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def start_controller(params_file, namespace='pvtol'):
    """Start the controller node as a process of its own (to kill -9); return the Popen."""
    import subprocess

    from ament_index_python.packages import get_package_prefix
    exe = os.path.join(get_package_prefix('pvtol_control'), 'lib', 'pvtol_control',
                       'controller')
    return subprocess.Popen(
        [exe, '--ros-args', '-r', f'__ns:=/{namespace}', '-r', '__node:=pvtol_controller',
         '--params-file', params_file],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)


def kill9(process):
    """
    SIGKILL ``process`` (a Popen, or a pid); return the monotonic time of the kill.

    No shutdown hook runs.  A Popen is waited for, so it leaves no zombie.
    """
    import signal
    killed = time.monotonic()
    os.kill(getattr(process, 'pid', process), signal.SIGKILL)
    if hasattr(process, 'wait'):
        process.wait(timeout=5.0)
    return killed


def events_since(path, since, kinds=None):
    """Return the vehicle simulator's --event-log entries at or after ``since``, in order."""
    import json
    out = []
    try:
        with open(path) as stream:
            for line in stream:
                entry = json.loads(line)
                if entry['t'] >= since and (kinds is None or entry['event'] in kinds):
                    out.append(entry)
    except FileNotFoundError:
        pass
    return out
