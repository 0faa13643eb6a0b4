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
Fuzz the link's parser: hostile datagrams through ``MavlinkLink`` over UDP.

Random, truncated, bit-flipped and glued datagrams, each followed by a valid probe
datagram: a datagram is self-contained, so garbage must never cost the next one.
"""

import socket
import time

from pvtol_bridge.link import MavlinkLink
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from .common import Hostile, Tally


def probe_frame(tx, seq):
    return mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, seq, 4, 3).pack(tx)


def hostile_datagram(h, tx, tx1):
    """Return a hostile datagram: random, truncated, flipped, glued, v1, odd flags."""
    rng = h.rng
    good = rng.choice((
        mavlink.MAVLink_attitude_message(1, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0),
        mavlink.MAVLink_local_position_ned_message(1, 1.0, 2.0, -3.0, 0.0, 0.0, 0.0),
        mavlink.MAVLink_statustext_message(6, b'x' * 50),
        mavlink.MAVLink_param_value_message(b'MOT_THST_HOVER', 0.39, 9, 30, 1)))
    frame = bytearray(good.pack(rng.choice((tx, tx, tx1))))
    r = rng.random()
    if r < 0.2:
        return bytes(rng.randrange(256) for _ in range(rng.randint(0, 300)))
    if r < 0.4:
        return bytes(frame[:rng.randint(0, len(frame) - 1)])
    if r < 0.5:
        tail = [rng.randrange(256) for _ in range(rng.randint(0, 3))]
        return bytes([rng.choice((0xFD, 0xFE))] + tail)
    if r < 0.65:
        for _ in range(rng.randint(1, 3)):
            frame[rng.randrange(len(frame))] ^= 1 << rng.randrange(8)
        return bytes(frame)
    if r < 0.75:
        return bytes(frame) + bytes(rng.randrange(256) for _ in range(rng.randint(1, 40)))
    if r < 0.85:
        return bytes(rng.randrange(256) for _ in range(rng.randint(1, 40))) + bytes(frame)
    if r < 0.9:
        frame[2] = rng.randrange(2, 256) & ~1 if frame[0] == 0xFD else frame[2]
        return bytes(frame)                       # unknown incompat flags
    if r < 0.95:
        frame[1] = rng.randrange(256)             # a length that lies
        return bytes(frame)
    return b''.join(bytes(rng.choice((frame, frame[:5]))) for _ in range(rng.randint(2, 20)))


def fuzz_link(n, seed):
    """Send ``n`` hostile datagrams (each then a valid probe) to a MavlinkLink over UDP."""
    tally = Tally('link')
    h = Hostile(seed)
    link = MavlinkLink('udpin:127.0.0.1:0')
    tx = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    tx1 = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    tx1.WIRE_PROTOCOL_VERSION = '1.0'
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 1 << 20)
    target = ('127.0.0.1', link.local_port)
    probes_sent = probes_back = garbage_messages = 0
    seq = 0
    try:
        while tally.inputs < n:
            batch = min(100, n - tally.inputs)
            expected = set()
            for _ in range(batch):
                data = hostile_datagram(h, tx, tx1)
                sock.sendto(data, target)
                seq = (seq + 1) % 1000 + 1000
                sock.sendto(probe_frame(tx, seq), target)
                expected.add(seq)
                probes_sent += 1
                tally.inputs += 1
            deadline = time.monotonic() + 1.0
            got = 0
            while got < 2 * batch and time.monotonic() < deadline:
                try:
                    received = link.receive()
                except Exception as error:  # noqa: B902  (an escape is what is counted)
                    tally.escape('receive', error)
                    break
                if not received:
                    link.wait(0.01)
                    continue
                for msg, _ in received:
                    tally.commands += 1
                    if msg.get_type() == 'HEARTBEAT' and msg.custom_mode in expected:
                        expected.discard(msg.custom_mode)
                        probes_back += 1
                    else:
                        garbage_messages += 1
                got = probes_sent - len(expected)
                if not expected:
                    break
            lost = len(expected)
            if lost:
                tally.violations['valid datagram lost after a hostile one'] += lost
    finally:
        sock.close()
        link.close()
    tally.refusals['bad frames counted by the link'] = link.bad_frames
    tally.extra = {'probes_sent': probes_sent, 'probes_back': probes_back,
                   'messages_from_hostile_datagrams': garbage_messages,
                   'bad_frames': link.bad_frames}
    return tally
