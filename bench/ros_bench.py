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
``make bench-ros``: what the nodes cost under a real ROS 2, next to bare rclpy.

Launches the suite (``ros2 launch pvtol_control pvtol.launch.py``, sim backend, or with
``--backend mavlink`` the bridge, armed and enabled, and the MAVLink vehicle simulator)
in a private ROS domain, and beside it ``ros_bare_node.py``: the controller's subscriptions,
timers and executor with no work, the baseline of the same run.  After a warm-up it
measures, over ``--seconds`` (60):

- each node's CPU, in % of one core, from /proc (utime + stime);
- the cmd_accel period: the deviation of successive tick stamps from 1/rate_hz, p50, p99
  and max, for the controller and for the bare node;
- tick to receipt: from a command's stamp (its tick) to its arrival at this probe;
- with the mavlink backend, the bridge's telemetry at this probe (a plain rclpy
  subscriber): each pose and imu sample's age when it arrives (arrival less its header
  stamp) p50 and p99, and the spread (std) of their inter-arrival times; beside them the
  same figures of a bare rclpy publisher of the same messages at the same rate, stamped
  as it publishes (``ros_bare_node.py --telemetry-hz``): what ROS and this probe add.

``--backend both`` (the default, ``make bench-ros``) measures the sim backend, then the
mavlink one, each with a bare node of its own run.  Prints a line per figure with the
baseline, their ratio and issue 19's bound, then one JSON line.  Needs ROS 2 sourced and
the workspace built; otherwise it says why and exits 0.
"""

import argparse
import json
import math
import os
from pathlib import Path
import random
import signal
import subprocess
import sys
import time

HERE = Path(__file__).resolve().parent
TICK = os.sysconf('SC_CLK_TCK')


def cpu_seconds(stat_line):
    """Return utime + stime [s] of a /proc/PID/stat line (the name may hold spaces)."""
    fields = stat_line[stat_line.rindex(')') + 2:].split()
    return (int(fields[11]) + int(fields[12])) / TICK


def process_cpu(pid):
    """Return the CPU seconds process ``pid`` has used so far."""
    with open(f'/proc/{pid}/stat') as stream:
        return cpu_seconds(stream.read())


def find_pid(match, proc='/proc'):
    """Return the pid of the process whose argument list ``match(args)`` accepts."""
    for entry in os.listdir(proc):
        if not entry.isdigit():
            continue
        try:
            with open(os.path.join(proc, entry, 'cmdline'), 'rb') as stream:
                args = [a.decode(errors='replace') for a in stream.read().split(b'\0')]
        except OSError:
            continue
        if match(args):
            return int(entry)
    return None


def find_node_pid(node, namespace, proc='/proc'):
    """Return the pid whose command line remaps ``__node:=node`` in ``namespace``."""
    return find_pid(lambda args: f'__node:={node}' in args and f'__ns:=/{namespace}' in args,
                    proc)


def find_vehicle_pid(folder, proc='/proc'):
    """Return the pid of the MAVLink vehicle simulator reading a file in ``folder``."""
    return find_pid(lambda args: any(a.endswith('mavlink_vehicle') for a in args)
                    and any(a.startswith(folder) for a in args), proc)


def percentile(values, q):
    """Return the ``q`` percentile of ``values`` (nearest rank, 0 <= q <= 100)."""
    ordered = sorted(values)
    if not ordered:
        return float('nan')
    rank = math.ceil(q / 100.0 * len(ordered))
    return ordered[max(0, min(len(ordered), rank) - 1)]


def period_deviation(stamps, period):
    """Return p50, p99 and max of |successive stamp difference - period| [s]."""
    deviations = [abs(b - a - period) for a, b in zip(stamps, stamps[1:])]
    return (percentile(deviations, 50), percentile(deviations, 99),
            max(deviations) if deviations else float('nan'))


def telemetry_figures(samples):
    """
    Return rate [Hz], age p50 and p99 [s] and inter-arrival std [s] of telemetry.

    ``samples`` are (arrival, stamp) pairs in arrival order, both on the wall clock.
    """
    if len(samples) < 2:
        nan = float('nan')
        return nan, nan, nan, nan
    arrivals = [a for a, _ in samples]
    ages = [a - s for a, s in samples]
    gaps = [b - a for a, b in zip(arrivals, arrivals[1:])]
    mean = sum(gaps) / len(gaps)
    std = math.sqrt(sum((g - mean) ** 2 for g in gaps) / len(gaps))
    rate = len(gaps) / (arrivals[-1] - arrivals[0]) if arrivals[-1] > arrivals[0] else 0.0
    return rate, percentile(ages, 50), percentile(ages, 99), std


def ratio(value, baseline):
    """Return value / baseline, or inf when the baseline is zero."""
    return value / baseline if baseline else float('inf')


def telemetry_rate_hz():
    """Return the bridge's default ATTITUDE rate [Hz] (LOCAL_POSITION_NED's is the same)."""
    from pvtol_bridge.params import BRIDGE_PARAMS
    from pvtol_control.nodes.paramspec import defaults
    return defaults(BRIDGE_PARAMS)['attitude_rate_hz']


def ros_env():
    """Import test/ros_env.py: why ROS is unavailable, a private MAVLink file, spinning."""
    sys.path.insert(0, str(HERE.parent / 'test'))
    import ros_env as module
    return module


def launch_arguments(backend, namespace, folder):
    """Return the ros2 launch arguments; mavlink: a private port and a 1 m setpoint."""
    args = [f'namespace:={namespace}', f'backend:={backend}']
    if backend == 'mavlink':
        import yaml
        from ament_index_python.packages import get_package_share_directory
        share = get_package_share_directory('pvtol_control')
        with open(os.path.join(share, 'config', 'paper.yaml')) as stream:
            doc = yaml.safe_load(stream)
        doc['/**/pvtol_controller']['ros__parameters']['setpoint_z'] = 1.0
        scenario = os.path.join(folder, 'scenario.yaml')
        with open(scenario, 'w') as stream:
            yaml.safe_dump(doc, stream)
        args += [f'params_file:={scenario}',
                 f'mavlink_params_file:={ros_env().private_mavlink_file(folder, share)}']
    return args


def drive(node, namespace, timeout=30.0):
    """Arm and enable the bridge through its services; raise if it does not drive."""
    import rclpy
    from std_srvs.srv import SetBool
    for service in ('arm', 'enable'):
        client = node.create_client(SetBool, f'/{namespace}/pvtol_bridge/{service}')
        if not client.wait_for_service(timeout_sec=timeout):
            raise RuntimeError(f'no ~/{service} service')
        deadline = time.monotonic() + timeout
        while True:
            future = client.call_async(SetBool.Request(data=True))
            rclpy.spin_until_future_complete(node, future, timeout_sec=5.0)
            reply = future.result()
            if reply is not None and reply.success:
                break
            if time.monotonic() > deadline:
                raise RuntimeError(f'{service} refused: {reply and reply.message}')
            rclpy.spin_once(node, timeout_sec=0.5)


def measure(namespace, seconds, warmup, rate_hz, backend='sim'):
    """Launch, probe and measure; return the figures as a dict."""
    import tempfile

    import rclpy
    from geometry_msgs.msg import AccelStamped, PoseStamped
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import Imu

    env = dict(os.environ, ROS_DOMAIN_ID=str(random.randint(100, 200)))
    os.environ['ROS_DOMAIN_ID'] = env['ROS_DOMAIN_ID']
    folder = tempfile.mkdtemp(prefix='pvtol_bench_ros_')
    launch = subprocess.Popen(
        ['ros2', 'launch', 'pvtol_control', 'pvtol.launch.py']
        + launch_arguments(backend, namespace, folder),
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    bare = subprocess.Popen(
        [sys.executable, str(HERE / 'ros_bare_node.py'), '--rate-hz', str(rate_hz),
         '--ros-args', '-r', '__node:=pvtol_bare', '-r', f'__ns:=/{namespace}'],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    baselines = [bare]
    if backend == 'mavlink':
        baselines.append(subprocess.Popen(
            [sys.executable, str(HERE / 'ros_bare_node.py'), '--telemetry-hz',
             str(telemetry_rate_hz()), '--ros-args', '-r', '__node:=pvtol_bare_telemetry',
             '-r', f'__ns:=/{namespace}'],
            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            start_new_session=True))
    rclpy.init()
    node = rclpy.create_node('pvtol_bench_probe')
    received = {'cmd_accel': [], 'bare_cmd_accel': []}
    telemetry = {'pose': [], 'imu': [], 'bare_pose': [], 'bare_imu': []}
    recording = [False]

    def recorder(into, stamp_first=True):
        """Return a callback appending (stamp, arrival), or (arrival, stamp), to ``into``."""
        def on_msg(msg):
            if recording[0]:
                arrival = time.time()
                stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
                into.append((stamp, arrival) if stamp_first else (arrival, stamp))
        return on_msg

    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    for name in received:
        node.create_subscription(AccelStamped, f'/{namespace}/{name}', recorder(received[name]),
                                 qos)
    if backend == 'mavlink':
        for name, kind in (('pose', PoseStamped), ('imu', Imu), ('bare_pose', PoseStamped),
                           ('bare_imu', Imu)):
            node.create_subscription(kind, f'/{namespace}/{name}',
                                     recorder(telemetry[name], False), qos)
    try:
        end = time.monotonic() + warmup
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.1)
        nodes = ('pvtol_controller', 'pvtol_bare') + (
            ('pvtol_sim',) if backend == 'sim' else ('pvtol_bridge',))
        if backend == 'mavlink':
            drive(node, namespace)
        pids = {name: find_node_pid(name, namespace) for name in nodes}
        if backend == 'mavlink':
            nodes += ('pvtol_mavlink_vehicle',)
            pids['pvtol_mavlink_vehicle'] = find_vehicle_pid(folder)
        missing = [name for name, pid in pids.items() if pid is None]
        if missing:
            raise RuntimeError(f'not running after {warmup:g} s: {", ".join(missing)}')
        cpu0 = {name: process_cpu(pid) for name, pid in pids.items()}
        t0 = time.monotonic()
        recording[0] = True
        while time.monotonic() - t0 < seconds:
            rclpy.spin_once(node, timeout_sec=0.1)
        recording[0] = False
        elapsed = time.monotonic() - t0
        cpu = {name: 100.0 * (process_cpu(pid) - cpu0[name]) / elapsed
               for name, pid in pids.items()}
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        for process in [launch] + baselines:
            try:
                os.killpg(process.pid, signal.SIGINT)
            except ProcessLookupError:
                pass
        for process in [launch] + baselines:
            try:
                process.wait(timeout=15)
            except subprocess.TimeoutExpired:
                os.killpg(process.pid, signal.SIGKILL)
    period = 1.0 / rate_hz
    figures = {'ros_seconds': round(elapsed, 1)}
    for name in nodes:
        key = name.replace('pvtol_', '')
        figures[f'ros_cpu_{key}_pct'] = round(cpu[name], 2)
    for topic, key in (('cmd_accel', 'controller'), ('bare_cmd_accel', 'bare')):
        samples = received[topic]
        p50, p99, worst = period_deviation([s for s, _ in samples], period)
        latency = [arrival - stamp for stamp, arrival in samples]
        figures.update({
            f'ros_{key}_rate_hz': round((len(samples) - 1) / max(
                1e-9, samples[-1][0] - samples[0][0]), 3) if len(samples) > 1 else 0.0,
            f'ros_{key}_period_dev_p50_ms': round(1e3 * p50, 3),
            f'ros_{key}_period_dev_p99_ms': round(1e3 * p99, 3),
            f'ros_{key}_period_dev_max_ms': round(1e3 * worst, 3),
            f'ros_{key}_tick_to_receipt_p50_ms': round(1e3 * percentile(latency, 50), 3),
            f'ros_{key}_tick_to_receipt_p99_ms': round(1e3 * percentile(latency, 99), 3),
        })
    for name, samples in telemetry.items() if backend == 'mavlink' else ():
        rate, p50, p99, std = telemetry_figures(samples)
        figures.update({
            f'ros_telemetry_{name}_rate_hz': round(rate, 3),
            f'ros_telemetry_{name}_age_p50_ms': round(1e3 * p50, 3),
            f'ros_telemetry_{name}_age_p99_ms': round(1e3 * p99, 3),
            f'ros_telemetry_{name}_interarrival_std_ms': round(1e3 * std, 3),
        })
    return figures


#: Issue 19: each node's CPU at most this fraction of the bare node's of the same run.
CPU_RATIO_BOUNDS = {'controller': 1.0 / 3.0, 'sim': 1.0 / 3.0, 'bridge': 0.5,
                    'mavlink_vehicle': None}
#: Issue 19: the controller's cmd_accel period deviation p99 and its tick to receipt
#: p99 (what it was before, 2.5 ms), and the telemetry age p99 at a subscriber [ms].
MS_BOUNDS = {'period_dev_p99_ms': 1.0, 'tick_to_receipt_p99_ms': 2.5, 'age_p99_ms': 5.0}


def verdict(value, bound):
    """Return the text that says whether ``value`` is within ``bound`` (None: no bound)."""
    if bound is None:
        return '(no bound: it stands in for the vehicle)'
    return f'(bound {bound:.2f}: {"ok" if value <= bound else "BROKEN"})'


def report(figures):
    """Print each figure next to its baseline, their ratio, and issue 19's bounds."""
    b = figures['ros_cpu_bare_pct']
    for key, bound in CPU_RATIO_BOUNDS.items():
        c = figures.get(f'ros_cpu_{key}_pct')
        if c is not None:
            r = ratio(c, b)
            print(f'CPU {key:15s} {c:6.2f} %  bare rclpy {b:6.2f} %  ratio {r:5.2f}  '
                  f'{verdict(r, bound)}')
    for what in ('period_dev_p50_ms', 'period_dev_p99_ms', 'period_dev_max_ms',
                 'tick_to_receipt_p50_ms', 'tick_to_receipt_p99_ms'):
        value, base = figures[f'ros_controller_{what}'], figures[f'ros_bare_{what}']
        bound = f'  {verdict(value, MS_BOUNDS[what])}' if what in MS_BOUNDS else ''
        print(f'{what:24s} controller {value:7.3f}  bare {base:7.3f}  '
              f'ratio {ratio(value, base):5.2f}{bound}')
    print(f'rate controller {figures["ros_controller_rate_hz"]:.3f} Hz, '
          f'bare {figures["ros_bare_rate_hz"]:.3f} Hz')
    for name in ('pose', 'imu'):
        key, base = f'ros_telemetry_{name}', f'ros_telemetry_bare_{name}'
        if f'{key}_rate_hz' in figures:
            p99 = figures[f'{key}_age_p99_ms']
            print(f'telemetry {name:4s} at a subscriber: {figures[f"{key}_rate_hz"]:.1f} Hz, '
                  f'age p50 {figures[f"{key}_age_p50_ms"]:.2f} ms p99 {p99:.2f} ms '
                  f'{verdict(p99, MS_BOUNDS["age_p99_ms"])}, inter-arrival std '
                  f'{figures[f"{key}_interarrival_std_ms"]:.2f} ms')
            print(f'  bare publisher {name:4s}: {figures[f"{base}_rate_hz"]:.1f} Hz, '
                  f'age p50 {figures[f"{base}_age_p50_ms"]:.2f} ms p99 '
                  f'{figures[f"{base}_age_p99_ms"]:.2f} ms, inter-arrival std '
                  f'{figures[f"{base}_interarrival_std_ms"]:.2f} ms; the bridge adds p50 '
                  f'{figures[f"{key}_age_p50_ms"] - figures[f"{base}_age_p50_ms"]:+.2f} ms, '
                  f'p99 {p99 - figures[f"{base}_age_p99_ms"]:+.2f} ms')


def main(argv=None):
    """Run the ROS benchmark; exit 0 (saying why) where ROS 2 is not available."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--seconds', type=float, default=60.0, help='measured time [s]')
    parser.add_argument('--warmup', type=float, default=8.0,
                        help='time after launch before measuring [s]')
    parser.add_argument('--namespace', default='pvtol_bench', help='namespace of the suite')
    parser.add_argument('--backend', choices=('sim', 'mavlink', 'both'), default='both',
                        help='sim: controller and sim node; mavlink: controller, bridge '
                        '(armed and enabled) and the MAVLink vehicle simulator; both: one '
                        'run of each (the default)')
    options = parser.parse_args(argv)
    why = ros_env().UNAVAILABLE
    if why:
        print(f'bench-ros skipped: {why}')
        return 0
    backends = ('sim', 'mavlink') if options.backend == 'both' else (options.backend,)
    results = {}
    for backend in backends:
        print(f'-- backend {backend}, {options.seconds:g} s')
        results[backend] = measure(options.namespace, options.seconds, options.warmup,
                                   20.0, backend)
        report(results[backend])
    print(json.dumps(results if len(backends) > 1 else results[backends[0]], sort_keys=True))
    return 0


if __name__ == '__main__':
    sys.exit(main())
