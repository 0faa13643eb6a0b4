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
The bridge's test doubles, shared by its unit tests: a fake link and message builders.

Messages are packed and parsed back, so their headers are real; time is an argument.
"""

import os

from pvtol_bridge.core import Bridge, configs_from_params

os.environ.setdefault('MAVLINK20', '1')

from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402, I100

G = 9.80665


class FakeLink:
    """Records what the bridge sends; delivers what the test queues."""

    def __init__(self):
        self.sent = []
        self.inbox = []
        self.pinned = None

    def send(self, message):
        self.sent.append(message)

    def receive(self):
        out, self.inbox = self.inbox, []
        return out

    def pin(self, address):
        self.pinned = address

    def of(self, kind):
        return [m for m in self.sent if m.get_type() == kind]


def wire(message, system=1, component=1):
    """Pack ``message`` as sent by ``system`` and parse it back (so the header is real)."""
    tx = mavlink.MAVLink(None, srcSystem=system, srcComponent=component)
    rx = mavlink.MAVLink(None)
    return rx.parse_buffer(message.pack(tx))[0]


def heartbeat(armed=False, mode=0, system=1):
    base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (128 if armed else 0)
    return wire(mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, base, mode, 4, 3),
        system)


def attitude(pitch=0.0, rate=0.0, yaw=0.0, roll=0.0, system=1, boot_ms=0):
    return wire(mavlink.MAVLink_attitude_message(boot_ms, roll, pitch, yaw, 0.0, rate, 0.0),
                system)


def position(n, e, d, vn=0.0, ve=0.0, vd=0.0, system=1, boot_ms=0):
    return wire(mavlink.MAVLink_local_position_ned_message(boot_ms, n, e, d, vn, ve, vd),
                system)


def param_value(name, value, system=1):
    return wire(mavlink.MAVLink_param_value_message(name.encode(), value, 9, 30, 0), system)


def make(**kw):
    """
    Return a bridge built from parameters (the autopilot's not read unless asked).

    The preflight check only reports (``preflight: warn``) unless asked: the fakes answer
    the bridge's own parameters, not the check's (test_core tests the check's refusal).
    """
    kw.setdefault('autopilot_params', 'configured')
    kw.setdefault('preflight', 'warn')
    config, adapter, values = configs_from_params(kw)
    link = FakeLink()
    return Bridge(config, adapter, link, values), link


def telemetry(t, pitch=0.0, yaw=0.0, down=0.0, vd=0.0, armed=None, mode=0, stamped=False):
    """
    Queue ATTITUDE and LOCAL_POSITION_NED (and a heartbeat) as received at ``t``.

    ``stamped``: their time_boot_ms is ``t`` (the autopilot's clock runs with ours);
    otherwise 0, as many of the older tests have it.
    """
    boot = int(round(t * 1000.0)) if stamped else 0
    inbox = [(attitude(pitch, yaw=yaw, boot_ms=boot), None),
             (position(0.0, 0.0, down, vd=vd, boot_ms=boot), None)]
    if armed is not None:
        inbox.insert(0, (heartbeat(armed=armed, mode=mode), None))
    return inbox


def flying(mode=0, **kw):
    """Return a bridge that has locked, armed (on the ground) and enabled at t = 1.0."""
    bridge, link = make(**kw)
    link.inbox = [(heartbeat(mode=mode), ('127.0.0.1', 5760))] + telemetry(0.0)
    bridge.poll(0.0)
    assert bridge.request_arm(True, 0.0)[0]
    for i in range(6):
        bridge.tick(0.05 * i)
    link.inbox = telemetry(0.3, armed=True, mode=mode)
    bridge.poll(0.3)
    bridge.tick(0.3)
    assert bridge.state == 'holding'
    for i in range(7, 21):                  # the bridge runs at 20 Hz up to the enable
        link.inbox = telemetry(0.05 * i)
        bridge.poll(0.05 * i)
        bridge.tick(0.05 * i)
    bridge.set_command(1.0, G, 0.0)
    ok, why = bridge.request_enable(True, 1.0)
    assert ok, why
    link.sent.clear()
    return bridge, link


def run(bridge, link, t0, t1, command=None):
    """Run the bridge at 20 Hz from ``t0`` to ``t1`` with fresh telemetry; return the last."""
    sent, t = None, t0
    while t <= t1 + 1e-9:
        link.inbox = telemetry(t)
        bridge.poll(t)
        if command is not None:
            bridge.set_command(t, *command)
        sent = bridge.tick(t)
        t += 0.05
    return sent


def values_of(frame):
    return [getattr(frame, f'chan{i}_raw') for i in range(1, 19)]


#: What ArduCopter answers for the parameters the bridge reads (its defaults).
ARDUCOPTER_READ = {
    'MOT_THST_HOVER': 0.35, 'ANGLE_MAX': 3000.0, 'ATC_ANGLE_BOOST': 1.0, 'ACRO_RP_RATE': 360.0,
    'ACRO_RP_EXPO': 0.3, 'ACRO_BAL_PITCH': 1.0, 'ACRO_TRAINER': 2.0, 'ACRO_THR_MID': 0.0,
    'RC3_MIN': 1100.0, 'RC3_MAX': 1900.0, 'RC3_DZ': 30.0, 'RC3_REVERSED': 0.0,
    'GUID_OPTIONS': 8.0, 'GUID_TIMEOUT': 3.0}
for _n in (1, 2):
    ARDUCOPTER_READ.update({f'RC{_n}_MIN': 1100.0, f'RC{_n}_TRIM': 1500.0,
                            f'RC{_n}_MAX': 1900.0, f'RC{_n}_DZ': 20.0,
                            f'RC{_n}_REVERSED': 0.0})

#: ArduCopter SITL 4.7 with copter.parm: what the check reads (pilot absent, RC override).
COPTER_PARM = {'MAV_GCS_SYSID': 255, 'RC_OVERRIDE_TIME': 3.0, 'RC_OPTIONS': 32,
               'FS_GCS_ENABLE': 0, 'FS_GCS_TIMEOUT': 5.0, 'FS_OPTIONS': 16, 'FS_THR_ENABLE': 1,
               'FLTMODE_CH': 5, 'FLTMODE1': 7, 'FLTMODE2': 9, 'FLTMODE3': 6, 'FLTMODE4': 3,
               'FLTMODE5': 5, 'FLTMODE6': 0, 'RCMAP_ROLL': 1, 'RCMAP_PITCH': 2,
               'RCMAP_THROTTLE': 3, 'ANGLE_MAX': 3000.0, 'GUID_OPTIONS': 0,
               'GUID_TIMEOUT': 3.0, 'VISO_TYPE': 0, 'EK3_SRC1_POSXY': 3, 'EK3_SRC1_VELXY': 3,
               'EK3_SRC1_POSZ': 1, 'EK3_SRC1_YAW': 1, 'GPS1_TYPE': 1}
for _n in (1, 2, 3):
    COPTER_PARM.update({f'RC{_n}_MIN': 1000.0, f'RC{_n}_TRIM': 1500.0, f'RC{_n}_MAX': 2000.0,
                        f'RC{_n}_DZ': 30.0 if _n == 3 else 20.0, f'RC{_n}_REVERSED': 0.0})
#: What --apply writes to it (pilot absent): the GCS failsafe lands before the sticks expire.
FIXES = {'FS_GCS_ENABLE': 5, 'FS_GCS_TIMEOUT': 2.0, 'FS_OPTIONS': 0, 'FS_THR_ENABLE': 3}
FIXED = dict(COPTER_PARM, **FIXES)
#: PX4 SITL (main, 2026-03-02) as it boots, what the preflight check reads: rcS sets
#: COM_RC_IN_MODE 1.
PX4_BOOT = {'COM_RC_IN_MODE': 1, 'COM_RC_LOSS_T': 0.5, 'NAV_RCL_ACT': 2, 'MPC_MAN_TILT_MAX': 35.0,
            'COM_OF_LOSS_T': 1.0, 'COM_OBL_RC_ACT': 0, 'MAV_FWDEXTSP': 1, 'COM_RCL_EXCEPT': 0,
            'EKF2_EV_CTRL': 0, 'EKF2_HGT_REF': 1, 'EKF2_EV_DELAY': 0.0, 'EKF2_GPS_CTRL': 7,
            'EKF2_MAG_TYPE': 0}
