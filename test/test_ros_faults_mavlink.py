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
Node kills, backend:=mavlink: measured at the vehicle simulator's end.

The suite is launched without its controller (``controller:=false``); this test starts
the controller as a process of its own, arms and enables the bridge (the vehicle on the
ground, the take-off search driving), and ``kill -9``s it: ten times, each time the
time from the controller's last command to the channels released at the vehicle
(``--event-log`` of the vehicle simulator, host monotonic clock) must be within 250 ms,
and a controller started again must not make the bridge drive until ``~/enable``.  The
bridge runs its defaults (``command_timeout`` 0.15 s) with ``failsafe_action:
release``, so the vehicle stays armed in STABILIZE on the ground for the next trial
(with ``land`` it would land and disarm; LAND within 250 ms is measured over UDP in
test_mavlink_loopback.py for both interfaces).  The vehicle has a radio receiver with
nobody on the sticks, as SITL has.  Last, ``kill -9`` of the bridge while it drives:
with the autopilot set up as the preflight check asks (the simulator's defaults), the
GCS failsafe acts FS_GCS_TIMEOUT (2 s) after the last override, before the overrides
would expire (RC_OVERRIDE_TIME 3 s), and no radio failsafe, as ArduCopter does.
"""

import os
from pathlib import Path
import statistics
import sys
import tempfile
import time
import unittest

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from ros_env import UNAVAILABLE  # noqa: E402

TRIALS = 10
FOLDER = tempfile.mkdtemp(prefix='pvtol_faults_')
EVENTS = os.path.join(FOLDER, 'events.jsonl')
FILES = {}

if UNAVAILABLE:
    def test_topic_level_node_kills_mavlink():
        pytest.skip(UNAVAILABLE)
else:
    from ros_env import events_since, kill9, spin_until, start_controller, stamp_s
    from ros_mavlink_flight import launch_description, Probe

    @pytest.mark.launch_test
    def generate_test_description():
        return launch_description(
            vehicle={'rc_receiver': True}, files=FILES,
            launch_arguments={'controller': 'false', 'vehicle_args': f'--event-log {EVENTS}'},
            failsafe_action='release', command_timeout=0.15,
            # release without a pilot is a blocking preflight finding; this test measures
            # what a release reaches at the vehicle, so the check only reports here
            preflight='warn')

    def monotonic_of(stamp):
        """Return the host monotonic time of a ROS (system clock) time [s]."""
        return stamp - (time.time() - time.monotonic())

    def bridge_pid():
        """Return the pid of this test's bridge node (its ROS domain, its executable)."""
        domain = os.environ.get('ROS_DOMAIN_ID', '')
        for entry in os.listdir('/proc'):
            if not entry.isdigit():
                continue
            try:
                with open(f'/proc/{entry}/cmdline', 'rb') as stream:
                    cmdline = stream.read().split(b'\0')
                with open(f'/proc/{entry}/environ', 'rb') as stream:
                    environ = stream.read().split(b'\0')
            except OSError:
                continue
            if any(arg.endswith(b'pvtol_bridge/bridge') for arg in cmdline) \
                    and f'ROS_DOMAIN_ID={domain}'.encode() in environ:
                return int(entry)
        return None

    class TestNodeKills(Probe, unittest.TestCase):
        """Run in name order while the launched processes live."""

        latencies = []

        def drive(self, seconds=1.0):
            """Enable (arming first if needed) and let the bridge drive; return the time."""
            if self.bridge[-1]['armed'] != 'True':
                self.assertTrue(self.call('arm', True).success)
                self.assertTrue(spin_until(self.node, lambda: self.bridge[-1]['armed']
                                           == 'True', 15.0), self.bridge[-1])
            res = self.call('enable', True)
            self.assertTrue(res.success, res.message)
            enabled = time.monotonic()
            spin_until(self.node, lambda: False, seconds)
            self.assertTrue(events_since(EVENTS, enabled, {'override'}), 'no overrides')
            return enabled

        def test_1_kill_9_of_the_controller_releases_within_250_ms_ten_times(self):
            ok = spin_until(self.node, lambda: self.bridge and self.bridge[-1]['link'] == 'up',
                            40.0)
            self.assertTrue(ok, 'no link')
            released = None
            for trial in range(TRIALS):
                controller = start_controller(FILES['scenario'])
                try:
                    count = len(self.cmds)
                    self.assertTrue(spin_until(self.node, lambda: len(self.cmds) > count + 20,
                                               30.0), 'the controller sent no commands')
                    if released is not None:      # a new controller alone drives nothing
                        spin_until(self.node, lambda: False, 1.0)
                        self.assertEqual(self.bridge[-1]['enabled'], 'False')
                        self.assertEqual(events_since(EVENTS, released + 0.01, {'override'}),
                                         [])
                    enabled = self.drive()
                    killed = kill9(controller)
                    spin_until(self.node, lambda: events_since(EVENTS, enabled, {'release'}),
                               2.0)
                    release = events_since(EVENTS, enabled, {'release'})
                    self.assertTrue(release, f'trial {trial}: no release at the vehicle')
                    released = release[0]['t']
                    last = max(monotonic_of(stamp_s(m)) for m in self.cmds)
                    self.assertLess(last, killed + 0.001)
                    self.latencies.append(released - last)
                    spin_until(self.node, lambda: self.bridge[-1]['failsafe'], 1.5)
                    self.assertIn('cmd_accel stale', self.bridge[-1]['failsafe'])
                finally:
                    if controller.poll() is None:
                        controller.kill()
            lat = sorted(self.latencies)
            print(f'\ncontroller kill -9 -> channels released at the vehicle, {TRIALS} trials: '
                  f'p50 {statistics.median(lat) * 1e3:.0f} ms, max {lat[-1] * 1e3:.0f} ms '
                  f'(bound 250 ms)')
            self.assertEqual(len(lat), TRIALS)
            self.assertLessEqual(lat[-1], 0.25, lat)

        def test_2_a_restarted_controller_does_not_resume_until_enable(self):
            controller = start_controller(FILES['scenario'])
            try:
                since = time.monotonic()
                count = len(self.cmds)
                self.assertTrue(spin_until(self.node, lambda: len(self.cmds) > count + 40,
                                           30.0))
                self.assertEqual(self.bridge[-1]['enabled'], 'False')
                self.assertEqual(events_since(EVENTS, since, {'override'}), [])
            finally:
                controller.kill()
                controller.wait()

        def test_3_kill_9_of_the_bridge_leaves_the_vehicle_to_arducopters_rules(self):
            controller = start_controller(FILES['scenario'])
            try:
                count = len(self.cmds)
                self.assertTrue(spin_until(self.node, lambda: len(self.cmds) > count + 20,
                                           30.0))
                self.drive()
                pid = bridge_pid()
                self.assertIsNotNone(pid, 'bridge process not found')
                killed = kill9(pid)
                time.sleep(3.6)
                last = events_since(EVENTS, killed - 1.0, {'override'})[-1]['t']
                failsafe = events_since(EVENTS, killed, {'gcs_failsafe'})
                self.assertTrue(failsafe, 'no GCS failsafe after the kill')
                after = failsafe[0]['t'] - last
                print(f'\nbridge kill -9: the GCS failsafe {after:.2f} s after the last '
                      'override (FS_GCS_TIMEOUT 2 s, checked at 3 Hz), before the overrides '
                      f'expired (RC_OVERRIDE_TIME 3 s); then: '
                      f'{events_since(EVENTS, killed, {"mode", "disarm", "armed"})}')
                self.assertGreaterEqual(after, 2.0)
                self.assertLessEqual(after, 2.0 + 1.0 / 3.0 + 0.1)
                self.assertEqual(events_since(EVENTS, killed, {'override_expired', 'rc_lost'}),
                                 [])
            finally:
                controller.kill()
                controller.wait()
