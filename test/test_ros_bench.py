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

"""The arithmetic of ``make bench-ros`` (bench/ros_bench.py), without ROS."""

import importlib.util
import math
import os
from pathlib import Path
import subprocess
import sys

import pytest

BENCH = Path(__file__).resolve().parent.parent / 'bench' / 'ros_bench.py'
_spec = importlib.util.spec_from_file_location('ros_bench', BENCH)
ros_bench = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(ros_bench)


def test_cpu_seconds_reads_utime_and_stime_past_a_name_with_spaces():
    tick = os.sysconf('SC_CLK_TCK')
    line = ('4242 (python3 a (b) c) S 1 4242 4242 0 -1 4194560 100 0 0 0 '
            f'{3 * tick} {tick // 2} 0 0 20 0 3 0 123 0 0')
    assert ros_bench.cpu_seconds(line) == pytest.approx(3.5, abs=1.0 / tick)


def test_cpu_of_this_process_grows_with_the_work_it_does():
    before = ros_bench.process_cpu(os.getpid())
    total = 0
    for i in range(3_000_000):
        total += i
    assert ros_bench.process_cpu(os.getpid()) - before > 0.02


def test_period_deviation_finds_the_late_tick():
    stamps = [0.05 * i for i in range(101)]
    stamps[50] += 0.004                   # one tick 4 ms late: two periods off by 4 ms
    p50, p99, worst = ros_bench.period_deviation(stamps, 0.05)
    assert p50 == pytest.approx(0.0, abs=1e-12)
    assert worst == pytest.approx(0.004, abs=1e-12)
    assert p99 == pytest.approx(0.004, abs=1e-12)   # 2 of 100 deviations are in the top 1 %


def test_telemetry_figures_are_ages_and_the_spread_of_arrivals():
    # 50 Hz stamps; each arrives 2 ms after its stamp, every tenth 12 ms after
    samples = [(0.02 * i + (0.012 if i % 10 == 0 else 0.002), 0.02 * i) for i in range(1, 201)]
    rate, p50, p99, std = ros_bench.telemetry_figures(samples)
    assert rate == pytest.approx(50.0, rel=0.01)
    assert p50 == pytest.approx(0.002) and p99 == pytest.approx(0.012)
    # two gaps in ten off by 10 ms (30 ms into a late one, 10 ms out): 10 ms * sqrt(0.2)
    assert std == pytest.approx(0.01 * math.sqrt(0.2), rel=0.02)
    assert all(math.isnan(v) for v in ros_bench.telemetry_figures([(1.0, 1.0)]))


def test_verdicts_name_the_broken_bound():
    assert 'ok' in ros_bench.verdict(0.30, 1.0 / 3.0)
    assert 'BROKEN' in ros_bench.verdict(0.40, 1.0 / 3.0)
    assert 'no bound' in ros_bench.verdict(3.0, None)


def test_the_report_sets_the_bridges_telemetry_beside_the_bare_publishers(capsys):
    figures = {'ros_cpu_bare_pct': 15.0, 'ros_cpu_controller_pct': 3.0,
               'ros_controller_rate_hz': 20.0, 'ros_bare_rate_hz': 20.0}
    for key in ('controller', 'bare'):
        for what in ('period_dev_p50_ms', 'period_dev_p99_ms', 'period_dev_max_ms',
                     'tick_to_receipt_p50_ms', 'tick_to_receipt_p99_ms'):
            figures[f'ros_{key}_{what}'] = 1.0
    for name, p50, p99 in (('pose', 3.5, 7.0), ('bare_pose', 2.0, 4.0), ('imu', 2.5, 6.0),
                           ('bare_imu', 1.5, 3.5)):
        figures.update({f'ros_telemetry_{name}_rate_hz': 50.0,
                        f'ros_telemetry_{name}_age_p50_ms': p50,
                        f'ros_telemetry_{name}_age_p99_ms': p99,
                        f'ros_telemetry_{name}_interarrival_std_ms': 2.0})
    ros_bench.report(figures)
    out = capsys.readouterr().out
    assert 'age p50 3.50 ms p99 7.00 ms (bound 5.00: BROKEN)' in out
    assert 'bare publisher pose: 50.0 Hz, age p50 2.00 ms p99 4.00 ms' in out
    assert 'the bridge adds p50 +1.50 ms, p99 +3.00 ms' in out
    assert 'the bridge adds p50 +1.00 ms, p99 +2.50 ms' in out          # imu


def test_percentile_is_nearest_rank():
    values = list(range(1, 101))
    assert ros_bench.percentile(values, 50) == 50
    assert ros_bench.percentile(values, 99) == 99
    assert ros_bench.percentile(values, 100) == 100
    assert ros_bench.percentile([7.0], 99) == 7.0


def test_find_node_pid_matches_node_and_namespace(tmp_path):
    for pid, args in ((11, ['controller', '--ros-args', '-r', '__node:=pvtol_controller',
                            '-r', '__ns:=/other']),
                      (12, ['controller', '--ros-args', '-r', '__node:=pvtol_controller',
                            '-r', '__ns:=/bench']),
                      (13, ['sim', '--ros-args', '-r', '__node:=pvtol_sim', '-r',
                            '__ns:=/bench'])):
        (tmp_path / str(pid)).mkdir()
        (tmp_path / str(pid) / 'cmdline').write_bytes(b'\0'.join(a.encode() for a in args))
    (tmp_path / 'self').mkdir()
    assert ros_bench.find_node_pid('pvtol_controller', 'bench', str(tmp_path)) == 12
    assert ros_bench.find_node_pid('pvtol_sim', 'bench', str(tmp_path)) == 13
    assert ros_bench.find_node_pid('pvtol_bridge', 'bench', str(tmp_path)) is None


def test_without_ros_it_says_why_and_exits_0():
    ros = ('PYTHONPATH', 'AMENT_PREFIX_PATH', 'ROS_DISTRO')
    env = {k: v for k, v in os.environ.items() if k not in ros}
    run = subprocess.run([sys.executable, str(BENCH), '--seconds', '1'], env=env,
                         capture_output=True, text=True, timeout=60)
    if 'bench-ros skipped' not in run.stdout:
        pytest.skip('ROS 2 is importable here without PYTHONPATH')
    assert run.returncode == 0
    assert 'ROS 2 Jazzy is not sourced' in run.stdout or 'colcon build' in run.stdout
