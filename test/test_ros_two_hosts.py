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
Two hosts: the controller on a 'ground' computer, the bridge and the vehicle on another.

The test builds its own two hosts: network namespaces ``pvtol_ground_<pid>`` and
``pvtol_vehicle_<pid>`` joined by a veth pair, 169.254.77.1/24 on the ground and
169.254.77.2/24 on the vehicle, and removes them at the end whatever happens.  Cyclone
DDS is set up for that link on each side as the README's "Across two machines" says
(unicast peers, no multicast, the link's interface; ``ROS_DOMAIN_ID`` 78 unless
``PVTOL_TWO_HOSTS_DOMAIN_ID`` says otherwise).  The controller runs on the ground; the
bridge and the MAVLink vehicle simulator (UDP on the vehicle's loopback, a radio
receiver with nobody on the sticks) run on the vehicle, the bridge with its defaults
(``command_timeout`` 0.15 s, ``failsafe_action: land``).  The operator's ``~/arm`` and
``~/enable`` calls are made from the ground, across the link; this test's own probe node
listens on the vehicle (it sees what the bridge sees).

Measured and asserted: how soon a new participant finds the other side (discovery), the
QoS of the suite's topics as seen across the link, the vehicle hovering at the 1 m
setpoint; then the ground end of the link goes down for 2 s: the vehicle must see LAND
asked (or the channels released) within 250 ms of the last command that reached the
vehicle computer, and once the link is back, with the controller's commands arriving
again, the bridge must not drive (no overrides at the vehicle, ``enabled`` False on
/diagnostics): only a new ``~/enable`` would.  Needs root (``ip netns``); skips saying
why where it cannot make namespaces or ROS is not there.
"""

import ctypes
import json
import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import time

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from ros_env import UNAVAILABLE  # noqa: E402

NS = 'pvtol'
DOMAIN = os.environ.get('PVTOL_TWO_HOSTS_DOMAIN_ID', '78')
GROUND_IP, VEHICLE_IP = '169.254.77.1', '169.254.77.2'
PID = os.getpid()
GROUND, VEHICLE = f'pvtol_ground_{PID}', f'pvtol_vehicle_{PID}'
GROUND_DEV, VEHICLE_DEV = f'pvg{PID}', f'pvv{PID}'     # interface names: 15 chars at most
CLONE_NEWNET = 0x40000000
DROP_S = 2.0
FAILSAFE_BOUND_S = 0.25
ROS_ENV_DROPPED = ('ROS_LOCALHOST_ONLY', 'ROS_STATIC_PEERS')


def cyclone_uri(own, other):
    """Return the CYCLONEDDS_URI of a host at ``own`` whose peer is at ``other``."""
    return ('<CycloneDDS><Domain><General><Interfaces>'
            f'<NetworkInterface address="{own}"/></Interfaces>'
            '<AllowMulticast>false</AllowMulticast></General>'
            '<Discovery><ParticipantIndex>auto</ParticipantIndex><Peers>'
            f'<Peer address="{other}"/><Peer address="{own}"/>'
            '</Peers></Discovery></Domain></CycloneDDS>')


URI = {GROUND: cyclone_uri(GROUND_IP, VEHICLE_IP), VEHICLE: cyclone_uri(VEHICLE_IP, GROUND_IP)}


def ros_env_for(host):
    """Return the environment of a ROS process on ``host`` (its DDS settings, the domain)."""
    env = {k: v for k, v in os.environ.items() if k not in ROS_ENV_DROPPED}
    env.update(ROS_DOMAIN_ID=DOMAIN, CYCLONEDDS_URI=URI[host],
               RMW_IMPLEMENTATION='rmw_cyclonedds_cpp',
               ROS_AUTOMATIC_DISCOVERY_RANGE='SUBNET',    # the Jazzy default; not LOCALHOST
               PYTHONUNBUFFERED='1')
    return env


def ip(*args, check=True):
    """Run ``ip args``; return the CompletedProcess."""
    return subprocess.run(['ip', *args], capture_output=True, text=True, timeout=10.0,
                          check=check)


def _cannot_make_namespaces():
    """Return why this test cannot build its two hosts here, or None."""
    if not sys.platform.startswith('linux'):
        return 'network namespaces are Linux only'
    if os.geteuid() != 0:
        return 'building two hosts from network namespaces (ip netns) needs root'
    if shutil.which('ip') is None:
        return 'ip (iproute2) not found: it builds the two hosts (network namespaces)'
    if not hasattr(ctypes.CDLL(None), 'setns'):
        return 'this libc has no setns(2)'
    return None


def setns(path):
    """Move this thread into the network namespace at ``path``."""
    libc = ctypes.CDLL(None, use_errno=True)
    fd = os.open(path, os.O_RDONLY)
    try:
        if libc.setns(fd, CLONE_NEWNET) != 0:
            err = ctypes.get_errno()
            raise OSError(err, f'setns {path}: {os.strerror(err)}')
    finally:
        os.close(fd)


class Hosts:
    """The two namespaces and the veth pair between them."""

    def __init__(self):
        self.made = []

    def build(self):
        """Make the hosts; raise RuntimeError with ip's words if that is not allowed."""
        for name in (GROUND, VEHICLE):
            done = ip('netns', 'add', name, check=False)
            if done.returncode != 0:
                raise RuntimeError(f'ip netns add {name}: {done.stderr.strip()}')
            self.made.append(name)
        done = ip('link', 'add', GROUND_DEV, 'netns', GROUND, 'type', 'veth',
                  'peer', 'name', VEHICLE_DEV, 'netns', VEHICLE, check=False)
        if done.returncode != 0:
            raise RuntimeError(f'ip link add ... type veth: {done.stderr.strip()}')
        for name, dev, address in ((GROUND, GROUND_DEV, GROUND_IP),
                                   (VEHICLE, VEHICLE_DEV, VEHICLE_IP)):
            ip('-n', name, 'link', 'set', 'lo', 'up')
            ip('-n', name, 'addr', 'add', f'{address}/24', 'dev', dev)
            ip('-n', name, 'link', 'set', dev, 'up')

    def link(self, up):
        """Set the ground end of the link up or down; return the monotonic time."""
        ip('-n', GROUND, 'link', 'set', GROUND_DEV, 'up' if up else 'down')
        return time.monotonic()

    def remove(self):
        """Remove the namespaces made (their veth ends go with them)."""
        for name in reversed(self.made):
            ip('netns', 'del', name, check=False)
        self.made = []


class Processes:
    """Processes started in a host, logged to files, stopped at the end."""

    def __init__(self, folder):
        self.folder = folder
        self.running = {}

    def start(self, host, name, cmd):
        """Start ``cmd`` in network namespace ``host``; return the Popen."""
        log = open(os.path.join(self.folder, f'{name}.log'), 'w')
        proc = subprocess.Popen(['ip', 'netns', 'exec', host, *cmd], env=ros_env_for(host),
                                stdout=log, stderr=subprocess.STDOUT,
                                start_new_session=True)
        log.close()
        self.running[name] = proc
        return proc

    def tail(self, lines=15):
        """Return the last lines of every process's log."""
        out = []
        for name in self.running:
            with open(os.path.join(self.folder, f'{name}.log'), errors='replace') as stream:
                out.append(f'--- {name}:\n' + ''.join(stream.readlines()[-lines:]))
        return '\n'.join(out)

    def stop(self):
        """SIGINT every process (the bridge runs its failsafe), SIGKILL what stays."""
        for proc in self.running.values():
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGINT)
        for proc in self.running.values():
            try:
                proc.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(timeout=5.0)


#: The operator on the ground: one SetBool call across the link, timed (JSON on stdout).
OPERATOR = """
import json, sys, time
import rclpy
from std_srvs.srv import SetBool
out = {'init': time.monotonic()}
rclpy.init()
node = rclpy.create_node('pvtol_ground_operator')
out['created'] = time.monotonic()
client = node.create_client(SetBool, sys.argv[1])
while not client.service_is_ready() and time.monotonic() - out['created'] < 20.0:
    time.sleep(0.002)
out['found'] = time.monotonic() if client.service_is_ready() else None
if out['found']:
    future = client.call_async(SetBool.Request(data=sys.argv[2] == 'true'))
    rclpy.spin_until_future_complete(node, future, timeout_sec=10.0)
    res = future.result()
    out.update(done=time.monotonic(), success=res is not None and res.success,
               message=res.message if res is not None else 'no response')
print(json.dumps(out))
"""


def operator_call(service, value):
    """Call the bridge's ``service`` from the ground; return the operator's timed record."""
    done = subprocess.run(
        ['ip', 'netns', 'exec', GROUND, sys.executable, '-c', OPERATOR,
         f'/{NS}/pvtol_bridge/{service}', 'true' if value else 'false'],
        env=ros_env_for(GROUND), capture_output=True, text=True, timeout=40.0)
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


def dds_up_in(pid, host):
    """Whether ``pid`` runs in ``host`` and that host has a UDP socket (DDS is up there)."""
    try:
        if os.stat(f'/proc/{pid}/ns/net').st_ino != os.stat(f'/var/run/netns/{host}').st_ino:
            return False
        with open(f'/proc/{pid}/net/udp') as stream:
            return len(stream.readlines()) > 1
    except OSError:
        return False


if UNAVAILABLE or _cannot_make_namespaces():
    def test_two_hosts():
        pytest.skip(UNAVAILABLE or _cannot_make_namespaces())
else:
    from ament_index_python.packages import get_package_prefix
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import AccelStamped, PoseStamped
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, qos_profile_sensor_data, ReliabilityPolicy
    from ros_env import events_since, stamp_s
    import ros_mavlink_flight

    def exe(package, name):
        """Return the path of an executable of ``package``."""
        return os.path.join(get_package_prefix(package), 'lib', package, name)

    def monotonic_of(stamp):
        """Return the host monotonic time of a ROS (system clock) time [s]."""
        return stamp - (time.time() - time.monotonic())

    class Probe:
        """This test's node on the vehicle host: commands, pose, the bridge's diagnostics."""

        def __init__(self):
            env = ros_env_for(VEHICLE)
            saved = {k: os.environ.get(k) for k in
                     ('CYCLONEDDS_URI', 'ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE',
                      *ROS_ENV_DROPPED)}
            for key in saved:
                if key in env:
                    os.environ[key] = env[key]
                else:
                    os.environ.pop(key, None)
            try:    # Cyclone reads its configuration when the node's domain is made
                self.context = rclpy.Context()
                rclpy.init(context=self.context, domain_id=int(DOMAIN))
                self.node = rclpy.create_node('pvtol_two_hosts_probe', context=self.context)
            finally:
                for key, value in saved.items():
                    if value is None:
                        os.environ.pop(key, None)
                    else:
                        os.environ[key] = value
            self.executor = SingleThreadedExecutor(context=self.context)
            self.executor.add_node(self.node)
            self.cmds, self.poses, self.bridge = [], [], []
            reliable = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
            # as the bridge subscribes: what it gets, the probe gets
            self.node.create_subscription(
                AccelStamped, f'/{NS}/cmd_accel',
                lambda m: self.cmds.append((time.monotonic(), monotonic_of(stamp_s(m)))),
                qos_profile_sensor_data)
            self.node.create_subscription(
                PoseStamped, f'/{NS}/pose',
                lambda m: self.poses.append((time.monotonic(), m.pose.position.x,
                                             m.pose.position.z)), reliable)

            def on_diag(msg):
                for s in msg.status:
                    if s.name.endswith('pvtol_bridge: MAVLink'):
                        status = {kv.key: kv.value for kv in s.values}
                        status['_rx'] = time.monotonic()
                        self.bridge.append(status)
            self.node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, reliable)

        def spin_until(self, condition, timeout):
            """Spin until ``condition()`` holds or ``timeout`` s pass; return it."""
            deadline = time.monotonic() + timeout
            while time.monotonic() < deadline:
                if condition():
                    return True
                self.executor.spin_once(timeout_sec=0.01)
            return condition()

        def endpoints(self, topic):
            """Return {(node, 'pub' or 'sub'): qos} of ``topic`` as this host sees them."""
            out = {}
            for kind, infos in (('pub', self.node.get_publishers_info_by_topic(topic)),
                                ('sub', self.node.get_subscriptions_info_by_topic(topic))):
                for info in infos:
                    out[(info.node_name, kind)] = info.qos_profile
            return out

        def destroy(self):
            """Destroy the node and shut the private context down."""
            self.executor.shutdown()
            self.node.destroy_node()
            rclpy.try_shutdown(context=self.context)

    @pytest.fixture(scope='module')
    def rig(tmp_path_factory):
        """Build the two hosts, start the suite across them, yield the pieces, tear down."""
        folder = str(tmp_path_factory.mktemp('pvtol_two_hosts'))
        hosts, procs = Hosts(), Processes(folder)
        home = f'/proc/{os.getpid()}/task/{os.getpid()}/ns/net'
        home_fd = os.open(home, os.O_RDONLY)
        probe = None
        try:
            try:
                hosts.build()
            except RuntimeError as error:
                pytest.skip(f'cannot build the two hosts (network namespaces): {error}')
            scenario, mavlink = ros_mavlink_flight.test_files(
                vehicle={'rc_receiver': True}, command_timeout=0.15)
            events = os.path.join(folder, 'events.jsonl')
            procs.start(VEHICLE, 'vehicle', [
                exe('pvtol_sim', 'mavlink_vehicle'), '--params-file', scenario,
                '--params-file', mavlink, '--event-log', events])
            procs.start(VEHICLE, 'bridge', [
                exe('pvtol_bridge', 'bridge'), '--ros-args', '-r', f'__ns:=/{NS}',
                '-r', '__node:=pvtol_bridge', '--params-file', mavlink])
            setns(f'/var/run/netns/{VEHICLE}')       # the probe's DDS sockets: vehicle's
            try:
                probe = Probe()
            finally:
                setns_fd(home_fd)
            rig = {'hosts': hosts, 'procs': procs, 'probe': probe, 'events': events,
                   'scenario': scenario, 'figures': {}}
            yield rig
        finally:
            try:
                if probe is not None:
                    probe.destroy()
                procs.stop()
            finally:
                hosts.remove()
                os.close(home_fd)
                left = [n for n in (GROUND, VEHICLE)
                        if n in ip('netns', 'list', check=False).stdout]
                assert not left, f'namespaces left behind: {left}'

    def setns_fd(fd):
        """Move this thread back into the network namespace open at ``fd``."""
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.setns(fd, CLONE_NEWNET) != 0:
            raise OSError(ctypes.get_errno(), 'setns back to the first network namespace')

    def test_1_discovery_across_the_link_and_qos(rig):
        """The controller on the ground finds the bridge; the QoS is what the suite says."""
        probe, procs = rig['probe'], rig['procs']
        ok = probe.spin_until(lambda: probe.bridge and probe.bridge[-1]['link'] == 'up', 30.0)
        assert ok, f'the bridge has no link to the vehicle: {probe.bridge[-1:]}\n' \
            + procs.tail()
        controller = procs.start(GROUND, 'controller', [
            exe('pvtol_control', 'controller'), '--ros-args', '-r', f'__ns:=/{NS}',
            '-r', '__node:=pvtol_controller', '--params-file', rig['scenario']])
        launched = time.monotonic()
        assert probe.spin_until(lambda: dds_up_in(controller.pid, GROUND), 30.0), procs.tail()
        participant = time.monotonic()       # the controller's DDS sockets exist
        topic = f'/{NS}/cmd_accel'
        ok = probe.spin_until(lambda: ('pvtol_controller', 'pub') in probe.endpoints(topic),
                              20.0)
        assert ok, 'the ground controller never showed up on the vehicle\n' + procs.tail()
        seen = time.monotonic()
        assert probe.spin_until(lambda: probe.cmds, 20.0), 'no command crossed the link'
        first = probe.cmds[0][0]
        figures = rig['figures']
        figures['controller_start_s'] = participant - launched
        figures['discovery_s'] = seen - participant
        figures['first_command_s'] = first - participant
        qos = {}
        for name in ('cmd_accel', 'pose', 'imu'):
            for (node, kind), profile in probe.endpoints(f'/{NS}/{name}').items():
                if node in ('pvtol_controller', 'pvtol_bridge'):
                    qos[f'{name} {kind} {node}'] = (profile.reliability.name,
                                                    profile.history.name, profile.depth,
                                                    profile.durability.name)
        figures['qos'] = qos
        print(f'\ncontroller process -> DDS up on the ground {participant - launched:.2f} s; '
              f'-> its cmd_accel publisher seen on the vehicle {seen - participant:.3f} s; '
              f'-> first command at the vehicle {first - participant:.3f} s')
        for key in sorted(qos):
            print(f'  QoS {key}: {qos[key]}')
        for host in (GROUND, VEHICLE):
            print(f"  {host}: ROS_DOMAIN_ID={DOMAIN} CYCLONEDDS_URI='{URI[host]}'")
        assert qos['cmd_accel sub pvtol_bridge'][0] == 'BEST_EFFORT'
        assert qos['cmd_accel pub pvtol_controller'][0] == 'RELIABLE'
        for name in ('pose', 'imu'):
            assert qos[f'{name} sub pvtol_controller'][0] == 'BEST_EFFORT'
            assert qos[f'{name} pub pvtol_bridge'][0] == 'RELIABLE'
        assert seen - participant < 5.0

    def test_2_armed_and_enabled_from_the_ground_the_vehicle_hovers(rig):
        """Arm and enable across the link; the vehicle climbs to 1 m and holds it."""
        probe, procs = rig['probe'], rig['procs']
        arm = operator_call('arm', True)
        assert arm.get('success'), f'{arm}\n' + procs.tail()
        rig['figures']['service_found_s'] = arm['found'] - arm['created']
        rig['figures']['operator_init_to_found_s'] = arm['found'] - arm['init']
        rig['figures']['service_call_s'] = arm['done'] - arm['found']
        ok = probe.spin_until(lambda: probe.bridge[-1]['armed'] == 'True', 15.0)
        assert ok, f'not armed: {probe.bridge[-1]}'
        enable = operator_call('enable', True)
        assert enable.get('success'), enable
        enabled = enable['done']
        rig['enabled'] = enabled

        def hovering():
            recent = [z for t, _, z in probe.poses[-150:] if t > time.monotonic() - 3.0]
            return len(recent) > 100 and max(abs(z - 1.0) for z in recent) < 0.03
        probe.spin_until(hovering, 70.0)
        reached = time.monotonic()
        t, x, z = probe.poses[-1]
        status = probe.bridge[-1]
        print(f'\noperator on the ground: bridge service found '
              f'{rig["figures"]["service_found_s"]:.3f} s after its node was made '
              f'({arm["found"] - arm["init"]:.3f} s after rclpy.init), arm answered in '
              f'{rig["figures"]["service_call_s"]:.3f} s; hovering at z = {z:.3f} m '
              f'(x = {x:.3f}) {reached - enabled:.1f} s after enable; bridge command gap max '
              f'{status.get("command_gap_max")} s')
        rig['figures']['hover_z'] = z
        rig['figures']['climb_s'] = reached - enabled
        assert abs(z - 1.0) < 0.05, f'z = {z}; bridge: {status}\n' + procs.tail()
        assert abs(x) < 0.1, f'x = {x}'
        assert status['enabled'] == 'True' and status['state'] == 'driving', status
        assert not status['failsafe'], status

    def test_3_link_down_2_s_fails_safe_and_stays_so_when_it_is_back(rig):
        """Failsafe within 250 ms of the last command; no driving after the link is back."""
        probe, hosts, events = rig['probe'], rig['hosts'], rig['events']
        assert rig.get('enabled'), 'not flying (test_2 failed)'
        probe.spin_until(lambda: False, 1.0)
        down = hosts.link(up=False)
        probe.spin_until(lambda: False, DROP_S)
        up = hosts.link(up=True)
        probe.spin_until(lambda: False, 3.0)
        end = time.monotonic()
        safe = events_since(events, down, {'release', 'mode'})
        safe = [e for e in safe if e['event'] == 'release' or 'LAND' in e['detail']]
        assert safe, 'neither LAND asked nor channels released at the vehicle'
        failsafe = safe[0]['t']
        before = [t for t, _ in probe.cmds if t < failsafe]
        reached = [stamp for t, stamp in probe.cmds if t < failsafe]
        last_cmd = max(reached)                       # sent by the controller at this time
        last_rx = max(before)                         # and received on the vehicle here
        overrides = events_since(events, down - 1.0, {'override'})
        last_override = max(e['t'] for e in overrides if e['t'] < failsafe)
        latency = failsafe - last_cmd
        released = [e['t'] for e in events_since(events, failsafe, {'release'})]
        after_up = [t for t, _ in probe.cmds if t > up]
        print(f'\nlink down at {down:.3f}: last command sent {last_cmd - down:+.3f} s, received '
              f'on the vehicle {last_rx - down:+.3f} s; {safe[0]["event"]} '
              f'{safe[0]["detail"]!r} at the vehicle {failsafe - down:+.3f} s: '
              f'{latency * 1e3:.0f} ms after the last command '
              f'(bound {FAILSAFE_BOUND_S * 1e3:.0f} ms; last driving override '
              f'{(failsafe - last_override) * 1e3:.0f} ms before); channels released '
              f'{(released[0] - down) if released else float("nan"):+.3f} s')
        print(f'link up at {up:.3f} ({up - down:.2f} s down): commands at the '
              f'vehicle again after {(after_up[0] - up) if after_up else float("nan"):.3f} s;'
              f' bridge then: {probe.bridge[-1]}')
        rig['figures'].update(failsafe_latency_s=latency, failsafe_after_down_s=failsafe - down,
                              commands_back_s=(after_up[0] - up) if after_up else None)
        # The probe's time is its callback's: a command that crossed just before the link
        # went down may wait for it on this loaded machine.  A link that was not cut
        # shows as commands through the whole drop.
        assert last_rx <= down + 0.1, 'a command arrived after the link went down'
        assert latency <= FAILSAFE_BOUND_S, latency
        assert released, 'the channels were never released after LAND'
        late = events_since(events, released[0], {'override', 'target'})
        assert late == [], f'the bridge drove again after the failsafe: {late[:3]}'
        assert after_up, 'no command crossed the link once it was back'
        after = [s for s in probe.bridge if s['_rx'] > up + 0.5]
        assert after, 'no /diagnostics from the bridge after the link came back'
        assert all(s['enabled'] == 'False' for s in after), after[-1]
        assert 'cmd_accel stale' in after[-1]['failsafe'], after[-1]
        assert events_since(events, up, {'override'}) == []
        assert end - up >= 2.9
        print(f'figures: {json.dumps(rig["figures"], default=str)}')
