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
The real-autopilot flight through ``ros2 launch`` (run by test_sitl.py, inside the namespace).

    python3 sitl_ros_flight.py SCENARIO.yaml MAVLINK.yaml OUT.json [--engage | --px4]
        [--tracker]

launches ``pvtol.launch.py backend:=mavlink vehicle_url:=tcp:127.0.0.1:5760`` (the
controller and the bridge node against the SITL started beside it), waits for the
bridge's link, the autopilot's parameters and telemetry, arms through ``~/arm``
(retrying while ArduCopter's pre-arm checks still refuse), enables through
``~/enable``, steps the setpoint to x = 1 m at 65 s on ``setpoint``, and records the
bridge's ``pose`` and ``~/mavlink_out`` until 95 s.  It writes the rows and the flight
figures (``pvtol_sim.figures``) as JSON, and says on stderr what it waits for.

With ``--engage`` a safety pilot flies (``sitl_pilot.py pilot`` beside it): nothing is
armed, ``~/enable`` is called once the bridge's /diagnostics shows the vehicle armed in
STABILIZE and ``pose`` is above 1.5 m, and the flight ends when the pilot's switch to
LOITER ends the bridge's control.  The JSON then holds the height at engagement, the
lowest and highest point while the bridge drove, the mean |z - 2| over its last 15 s,
the failsafe that ended it and how many frames asked for a mode after the enable.

With ``--px4`` the autopilot is PX4 SITL (run by test_px4_sitl.py): the bridge listens on
``udpin:127.0.0.1:14550``; a ground station on PX4's second link (UDP 14540) asks for
STABILIZED before ``~/arm``, as a pilot would with QGroundControl; and the setpoints
and the recorded x, z are relative to where the vehicle stood when armed (PX4's local
origin is not its take-off point).

With ``--tracker`` (ArduCopter SITL without GPS: test_sitl_indoors.py) the launch line is
the lab's with a motion-capture driver, ``pose_source:=tracker
tracker_topic:=/vrpn_mocap/pvtol/pose``, and ``tracker_sim:=true`` stands in for the
driver: the tracker simulator publishes there from SIM_STATE on SITL's second port
(100 Hz, 15 ms, 2 mm).  The bridge's ``pose`` is then the tracker's: SIM_STATE's truth
with 2 mm of noise.
"""

import json
import math
import os
import signal
import subprocess
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Point, PointStamped, PoseStamped
from pvtol_bridge import modes
from pvtol_bridge.link import MavlinkLink
from pvtol_control.core import frames
from pvtol_sim.figures import wind_figures
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
import ros_env
from std_msgs.msg import Int32MultiArray
from std_srvs.srv import SetBool

NS = 'pvtol'
STEP = (65.0, 1.0, 1.5)


def say(text):
    print(f'[sitl_ros_flight] {text}', file=sys.stderr, flush=True)


def px4_stabilized(timeout=60.0):
    """As a ground station on PX4's second link: ask for STABILIZED until it shows."""
    link = MavlinkLink('udpin:127.0.0.1:14540', 250, 190)
    try:
        deadline = time.monotonic() + timeout
        asked = -math.inf
        while time.monotonic() < deadline:
            now = time.monotonic()
            if now - asked > 1.0:
                asked = now
                mav = link.mav
                link.send(mav.heartbeat_encode(6, 8, 0, 0, 0))
                link.send(mav.command_long_encode(1, 1, 176, 0, 1, modes.PX4_STABILIZED >> 16,
                                                  0, 0, 0, 0, 0))
            link.wait(0.05)
            for msg, _ in link.receive():
                if msg.get_type() == 'HEARTBEAT' and msg.get_srcSystem() == 1 \
                        and msg.custom_mode == modes.PX4_STABILIZED:
                    return
        raise RuntimeError('PX4 never showed STABILIZED')
    finally:
        link.close()


TRACKER = ['pose_source:=tracker', 'tracker_topic:=/vrpn_mocap/pvtol/pose',
           'tracker_sim:=true', 'truth_url:=tcp:127.0.0.1:5762']


def main(scenario, mavlink, out_path, engage=False, px4=False, tracker=False):
    url = 'udpin:127.0.0.1:14550' if px4 else 'tcp:127.0.0.1:5760'
    launch = subprocess.Popen(
        ['ros2', 'launch', 'pvtol_control', 'pvtol.launch.py', 'backend:=mavlink',
         f'namespace:={NS}', f'params_file:={scenario}', f'mavlink_params_file:={mavlink}',
         f'vehicle_url:={url}', *(TRACKER if tracker else [])], start_new_session=True)
    rclpy.init()
    node = rclpy.create_node('pvtol_sitl_probe')
    reliable = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    state = {'pose': None, 'diag': {}, 'rows': [], 'modes_asked': 0, 'heights': [],
             'rest': (0.0, 0.0)}
    t0 = [None]

    def on_pose(msg):
        state['pose'] = msg
        if t0[0] is not None:
            state['heights'].append((time.monotonic() - t0[0], msg.pose.position.z))

    def on_out(msg):
        pose = state['pose']
        if t0[0] is None or pose is None:
            return
        if len(msg.data) == 1:          # a custom mode the bridge asks for
            state['modes_asked'] += 1
        q = pose.pose.orientation
        p = pose.pose.position
        pwm = msg.data[1] if len(msg.data) == 18 else 0
        x0, z0 = state['rest']
        state['rows'].append((time.monotonic() - t0[0], p.x - x0, p.y, p.z - z0,
                              frames.pitch_from_quaternion(q.x, q.y, q.z, q.w),
                              float(pwm) if pwm not in (0, 65535) else math.nan,
                              float(state['diag'].get('hover_estimate', 'nan'))))

    def on_diag(msg):
        for s in msg.status:
            if s.name.endswith('pvtol_bridge: MAVLink'):
                state['diag'] = {kv.key: kv.value for kv in s.values}
    node.create_subscription(PoseStamped, f'/{NS}/pose', on_pose, reliable)
    node.create_subscription(Int32MultiArray, f'/{NS}/pvtol_bridge/mavlink_out', on_out,
                             reliable)
    node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, reliable)
    setpoint = node.create_publisher(PointStamped, f'/{NS}/setpoint', 10)

    def spin_until(condition, timeout):
        return ros_env.spin_until(node, condition, timeout)

    def call(service, value):
        client = node.create_client(SetBool, f'/{NS}/pvtol_bridge/{service}')
        if not client.wait_for_service(timeout_sec=30.0):
            raise RuntimeError(f'no {service} service')
        future = client.call_async(SetBool.Request(data=value))
        rclpy.spin_until_future_complete(node, future, timeout_sec=10.0)
        return future.result()

    try:
        if engage:
            return _engaged(node, state, t0, call, spin_until, out_path)
        say('waiting for the link, the autopilot parameters and telemetry')
        if not spin_until(lambda: state['diag'].get('autopilot_params') == 'in force'
                          and state['pose'] is not None, 150.0):
            raise RuntimeError(f'no telemetry or parameters: {state["diag"]}')
        if px4:
            say('a ground station asks PX4 for STABILIZED')
            px4_stabilized()
        say('arming')
        deadline = time.monotonic() + 90.0
        while state['diag'].get('armed') != 'True':
            if time.monotonic() > deadline:
                raise RuntimeError(f'not armed: {state["diag"].get("statustext")}')
            call('arm', True)
            spin_until(lambda: state['diag'].get('armed') == 'True', 7.0)

        def aim(x, z):
            x0, z0 = state['rest']
            target = PointStamped(point=Point(x=x0 + x, y=0.0, z=z0 + z))
            target.header.frame_id = 'world'
            target.header.stamp = node.get_clock().now().to_msg()
            setpoint.publish(target)
        if px4:                         # the setpoint above where it stands, first
            p = state['pose'].pose.position
            state['rest'] = (p.x, p.z)
            aim(0.0, 1.5)
            spin_until(lambda: False, 0.5)
        res = None
        for _ in range(20):
            res = call('enable', True)
            if res.success:
                break
            spin_until(lambda: False, 0.5)
        if not res.success:
            raise RuntimeError(f'enable refused: {res.message}')
        say(res.message)
        t0[0] = time.monotonic()
        spin_until(lambda: time.monotonic() - t0[0] >= STEP[0], 200.0)
        aim(STEP[1], STEP[2])
        say('setpoint step to x = 1 m')
        spin_until(lambda: time.monotonic() - t0[0] >= 95.0, 100.0)
        call('enable', False)
        spin_until(lambda: False, 2.0)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        os.killpg(launch.pid, signal.SIGINT)
        try:
            launch.wait(20.0)
        except subprocess.TimeoutExpired:
            os.killpg(launch.pid, signal.SIGKILL)
    names = ('t', 'x', 'y', 'z', 'pitch', 'pitch_pwm', 'hover')
    rows = {n: [r[i] for r in state['rows']] for i, n in enumerate(names)}
    figures = wind_figures(rows, (0.0, 1.5), (STEP,))     # flight_figures', and x_error
    with open(out_path, 'w') as stream:
        json.dump({'figures': figures, 'rows': len(state['rows'])}, stream)
    return 0


def _engaged(node, state, t0, call, spin_until, out_path):
    """Fly the safety pilot's start: enable only, in the air; the pilot's switch ends it."""
    say('waiting for the pilot: armed, STABILIZE, above 1.5 m')
    if not spin_until(lambda: state['diag'].get('armed') == 'True'
                      and state['diag'].get('mode') == 'STABILIZE'
                      and state['pose'] is not None and state['pose'].pose.position.z > 1.5,
                      300.0):
        raise RuntimeError(f'the pilot never handed over: {state["diag"]}')
    z0 = state['pose'].pose.position.z
    res = call('enable', True)
    if not res.success:
        raise RuntimeError(f'enable refused: {res.message}')
    say(res.message)
    t0[0] = time.monotonic()
    spin_until(lambda: state['diag'].get('failsafe', '').startswith('mode changed'), 200.0)
    ended = time.monotonic() - t0[0]
    spin_until(lambda: False, 2.0)
    heights = [z for t, z in state['heights'] if t <= ended]
    last = [z for t, z in state['heights'] if ended - 15.0 <= t <= ended]
    early = [(t, z) for t, z in state['heights'] if t <= 0.25]     # the climb at enable
    vz0 = ((early[-1][1] - early[0][1]) / (early[-1][0] - early[0][0])
           if len(early) > 2 and early[-1][0] > early[0][0] else 0.0)
    result = {'engaged_z': z0, 'engaged_vz': vz0, 'lowest': min(heights),
              'highest': max(heights),
              'z_error': sum(abs(z - 2.0) for z in last) / max(len(last), 1),
              'failsafe': state['diag'].get('failsafe', ''), 'driven_s': ended,
              'modes_asked': state['modes_asked'], 'mode': state['diag'].get('mode')}
    with open(out_path, 'w') as stream:
        json.dump(result, stream)
    return 0


if __name__ == '__main__':
    sys.exit(main(*sys.argv[1:4], engage='--engage' in sys.argv[4:],
                  px4='--px4' in sys.argv[4:], tracker='--tracker' in sys.argv[4:]))
