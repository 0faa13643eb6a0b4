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
The signing checks over real UDP on loopback, with a key on both ends.

Wrong-key, unsigned (v2 and v1) and replayed frames of the vehicle's system id change
nothing, a wrong-key frame with a far-future timestamp does not lock the vehicle's
genuine frames out, and replayed heartbeats do not hide a lost vehicle.
"""

from collections import Counter
import hashlib
import socket

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from .common import INF
from .loopback import drive, Pair, run_pairs, wait


def signer(key, link_id, timestamp, system=1):
    """Return a MAVLink packer that signs with ``key`` (as the vehicle's system)."""
    mav = mavlink.MAVLink(None, srcSystem=system, srcComponent=1)
    mav.signing.secret_key = key
    mav.signing.sign_outgoing = True
    mav.signing.link_id = link_id
    mav.signing.timestamp = timestamp
    return mav


def signing_checks(frames, out):
    """With a key on both ends: wrong-key, unsigned and replayed frames change nothing."""
    key = hashlib.sha256(b'pvtol stress key').digest()
    wrong = hashlib.sha256(b'not the key').digest()
    pair = Pair(key)
    b, v = pair.bridge, pair.vehicle
    attacker = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    attacker.bind(('127.0.0.1', 0))
    attacker_address = attacker.getsockname()
    target = ('127.0.0.1', b.link.local_port)
    results = {'enable_refused': Counter()}
    counts = {}
    received = Counter()
    original_receive = b.link.receive

    def watched_receive(limit=1000):
        got = original_receive(limit)
        for msg, address in got:
            if address == attacker_address:
                received[msg.get_type()] += 1
        return got
    b.link.receive = watched_receive

    def forged(kind, mav, n):
        """``n`` frames of the vehicle's id that try to change the bridge's state."""
        msgs = (mavlink.MAVLink_heartbeat_message(  # disarmed, LAND
                    mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 1, 9, 4, 3),
                mavlink.MAVLink_attitude_message(0, 0.5, 0.7, 1.0, 0.0, 3.0, 0.0),
                mavlink.MAVLink_local_position_ned_message(0, 99.0, 99.0, -50.0, 5.0, 5.0, 5.0))
        return [bytes(msgs[i % 3].pack(mav)) for i in range(n)]

    def gen():
        if not (yield from drive(pair, results)):
            counts['drive_failed'] = 1
            return
        yield wait(0.3)
        link_id = v.link.mav.signing.link_id
        stamp = v.link.mav.signing.timestamp
        mav1 = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        mav1.WIRE_PROTOCOL_VERSION = '1.0'
        attacks = (
            ('wrong_key', forged('wrong_key', signer(wrong, link_id, stamp + 100), frames)),
            ('wrong_key_future', forged('wrong_key_future', signer(wrong, link_id, 2**47),
                                        frames)),
            ('unsigned', forged('unsigned', mavlink.MAVLink(None, srcSystem=1, srcComponent=1),
                                frames)),
            ('unsigned_v1', forged('unsigned_v1', mav1, frames)),
            ('replayed', [data for _, data in list(v.captured)] * (frames // 100 + 1)),
        )
        for name, datagrams in attacks:
            datagrams = datagrams[:frames]
            bad_before = b.link.bad_frames
            state_before = (b.state, b.armed, b.custom_mode, b.target_address)
            failsafe_before = b.failsafe
            accepted_before = sum(received.values())
            for i in range(0, len(datagrams), 20):
                for data in datagrams[i:i + 20]:
                    attacker.sendto(data, target)
                yield wait(0.002)
            now, _ = yield wait(0.7)            # longer than link_timeout
            t_attack = now - 0.7
            counts[name] = {
                'sent': len(datagrams),
                'accepted': sum(received.values()) - accepted_before,
                'dropped_by_link': b.link.bad_frames - bad_before,
                'state_changed': int((b.state, b.armed, b.custom_mode, b.target_address)
                                     != state_before),
                'failsafe': int(b.failsafe != failsafe_before),
                'genuine_after': int(b.last_heartbeat_rx is not None
                                     and b.last_heartbeat_rx > t_attack + 0.3),
            }
        # the vehicle stops; replayed heartbeats must not keep the link up
        old = [data for kind, data in list(v.captured) if kind == 'HEARTBEAT']
        if not b.enabled and not (yield from drive(pair, results)):
            counts['drive_failed'] = 1
            return
        v.heartbeats = False
        t_hb = v.last_hb
        replays = 0
        while True:
            now, ok = yield (lambda now: v.first_event(t_hb) is not None), 0.05
            if ok or now - t_hb > 2.0:
                break
            for data in old:
                attacker.sendto(data, target)
                replays += 1
        event = v.first_event(t_hb)
        counts['replayed_heartbeats_after_loss'] = {
            'sent': replays, 'accepted': received['HEARTBEAT'],
            'failsafe_ms': (event - t_hb) * 1e3 if event is not None else INF}
    try:
        run_pairs([pair], [gen()], timeout=120.0)
    finally:
        attacker.close()
        pair.close()
    out('  signing: ' + ', '.join(f'{k} {v_["accepted"]}/{v_["sent"]} accepted'
                                  for k, v_ in counts.items() if isinstance(v_, dict)))
    return counts
