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

"""The MAVLink link's parser against hostile datagrams, its fast frames, its signatures."""

import os
import struct

from hypothesis import given, settings, strategies as st
from pvtol_bridge.link import MavlinkLink
import pytest

os.environ.setdefault('MAVLINK20', '1')

from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402, I100

TX = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)


def heartbeat(mode=0, mav=TX):
    return bytes(mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, mode, 4, 3).pack(mav))


@pytest.fixture
def link():
    link = MavlinkLink('udpin:127.0.0.1:0')
    yield link
    link.close()


def kinds(messages):
    return [(m.get_type(), getattr(m, 'custom_mode', None)) for m in messages]


@pytest.mark.parametrize('garbage', [b'\xfd', b'\xfd\x09', b'\xfe', heartbeat()[:5],
                                     heartbeat()[:-1], b'\x00\xfd\xff'],
                         ids=['fd', 'fd-len', 'fe', 'head', 'all-but-one', 'junk'])
def test_a_truncated_datagram_does_not_cost_the_next_one(link, garbage):
    assert link._parse(garbage) == []
    assert link.bad_frames >= 1
    assert kinds(link._parse(heartbeat(7))) == [('HEARTBEAT', 7)]
    assert kinds(link._parse(heartbeat(8))) == [('HEARTBEAT', 8)]


def test_a_frame_after_a_lying_length_in_the_same_datagram_is_found(link):
    lying = bytearray(heartbeat(1))
    lying[1] = 200                      # a length that runs past the datagram's end
    assert kinds(link._parse(bytes(lying) + heartbeat(5))) == [('HEARTBEAT', 5)]
    two = kinds(link._parse(heartbeat(6) + heartbeat(7)))
    assert two == [('HEARTBEAT', 6), ('HEARTBEAT', 7)]


KEY = bytes(range(32))


def signer(key, link_id=3, timestamp=None, system=1):
    mav = mavlink.MAVLink(None, srcSystem=system, srcComponent=1)
    mav.signing.secret_key = key
    mav.signing.sign_outgoing = True
    mav.signing.link_id = link_id
    mav.signing.timestamp = timestamp
    return mav


@pytest.fixture
def signed():
    link = MavlinkLink('udpin:127.0.0.1:0', signing_key=KEY)
    yield link
    link.close()


def test_signed_frames_pass_and_unsigned_wrong_key_and_replayed_ones_do_not(signed):
    vehicle = signer(KEY, timestamp=signed.mav.signing.timestamp)
    first = heartbeat(1, vehicle)
    assert kinds(signed._parse(first)) == [('HEARTBEAT', 1)]
    assert signed._parse(first) == []                                    # replayed
    assert signed._parse(heartbeat(2)) == []                             # unsigned
    assert signed._parse(heartbeat(3, signer(bytes(32), timestamp=vehicle.signing.timestamp
                                             + 10))) == []               # wrong key
    assert kinds(signed._parse(heartbeat(4, vehicle))) == [('HEARTBEAT', 4)]


def test_a_wrong_key_frame_from_the_future_does_not_lock_the_vehicle_out(signed):
    vehicle = signer(KEY, timestamp=signed.mav.signing.timestamp)
    assert kinds(signed._parse(heartbeat(1, vehicle))) == [('HEARTBEAT', 1)]
    forged = signer(b'\x01' * 32, link_id=3, timestamp=2**47)          # the same stream
    assert signed._parse(heartbeat(9, forged)) == []
    assert kinds(signed._parse(heartbeat(2, vehicle))) == [('HEARTBEAT', 2)]


# ------------------------------------------------ the fast frames against pymavlink's parser

FLOATS = st.floats(width=32, allow_nan=True, allow_infinity=True)
SOURCES = st.tuples(st.integers(0, 255), st.integers(0, 255), st.integers(0, 255))


def _attitude(values):
    return mavlink.MAVLink_attitude_message(values[0] % 2**32, *values[1:7])


def _position(values):
    return mavlink.MAVLink_local_position_ned_message(values[0] % 2**32, *values[1:7])


def _target(values):
    return mavlink.MAVLink_attitude_target_message(values[0] % 2**32, 7, list(values[1:5]),
                                                   *values[4:7], values[6])


def _heartbeat(values):
    return mavlink.MAVLink_heartbeat_message(2, 3, 81, values[0] % 2**32, 4, 3)


def _text(values):
    return mavlink.MAVLink_statustext_message(6, b'PreArm: %d' % (values[0] % 1000))


KINDS = {'attitude': _attitude, 'position': _position, 'target': _target,
         'heartbeat': _heartbeat, 'text': _text}
FRAME = st.tuples(st.sampled_from(sorted(KINDS)), SOURCES,
                  st.tuples(st.integers(0, 2**40), *[FLOATS] * 6))


def _frame(kind, source, values, mavlink1=False):
    system, component, seq = source
    mav = mavlink.MAVLink(None, srcSystem=system, srcComponent=component)
    mav.seq = seq
    return bytes(KINDS[kind](values).pack(mav, force_mavlink1=mavlink1))


def _seen(messages):
    """Return what the bridge can read of each message, floats bit for bit (NaN is NaN)."""
    def bits(value):
        if isinstance(value, list):
            return tuple(bits(v) for v in value)
        return struct.pack('<f', value) if isinstance(value, float) else value

    out = []
    for m in messages:
        fields = tuple(bits(getattr(m, name)) for name in m.get_fieldnames())
        out.append((m.get_type(), m.get_msgId(), m.get_srcSystem(), m.get_srcComponent(),
                    m.get_seq(), fields, bytes(m.get_msgbuf()), m.get_crc()))
    return out


@pytest.fixture
def pair():
    fast, slow = MavlinkLink('udpin:127.0.0.1:0'), MavlinkLink('udpin:127.0.0.1:0')
    slow._fast = None                   # pymavlink's parser alone, as before FastFrames
    yield fast, slow
    fast.close()
    slow.close()


def test_the_fast_frames_are_the_high_rate_telemetry_and_decode_as_pymavlink(pair):
    fast, slow = pair
    assert sorted(cls.msgname for cls, *_ in fast._fast._types.values()) == [
        'ATTITUDE', 'LOCAL_POSITION_NED']
    data = (_frame('attitude', (1, 1, 7), (123456, 0.1, -0.2, 3.0, 0.0, 0.5, -0.5))
            + _frame('position', (1, 1, 8), (123470, 1.5, -2.0, -0.0, 0.2, 0.0, 0.0)))
    messages, rest = fast._fast.split(data)
    assert rest == b''
    assert [m.get_type() for m in messages] == ['ATTITUDE', 'LOCAL_POSITION_NED']
    assert messages[0].pitch == pytest.approx(-0.2) and messages[1].time_boot_ms == 123470
    cut = messages[1].get_msgbuf()[1]
    assert cut == 20 and messages[1].vx == pytest.approx(0.2)         # MAVLink 2 cut the
    assert (messages[1].vy, messages[1].vz) == (0.0, 0.0)             # trailing zeros
    assert _seen(fast._parse(data)) == _seen(slow._parse(data))


def test_a_corrupt_or_foreign_frame_is_left_to_pymavlink_from_its_first_byte(pair):
    fast, slow = pair
    good = _frame('attitude', (1, 1, 1), (1, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6))
    bad = bytearray(good)
    bad[-1] ^= 0xFF                                                   # the CRC wrong
    signed_attitude = bytes(_attitude((3, *[0.25] * 6)).pack(signer(KEY, timestamp=1)))
    for data, decoded in ((bytes(bad) + good, 0), (good + bytes(bad) + good, 1),
                          (good + heartbeat(3) + good, 1),
                          (good + _frame('attitude', (1, 1, 2), (2, *[0.5] * 6), True), 1),
                          (good + signed_attitude + good, 1)):
        messages, rest = fast._fast.split(data)
        assert len(messages) == decoded and rest == data[decoded * len(good):]
        assert _seen(fast._parse(data)) == _seen(slow._parse(data))
        assert fast.bad_frames == slow.bad_frames


@settings(max_examples=300, deadline=None)
@given(frames=st.lists(st.tuples(FRAME, st.booleans()), min_size=1, max_size=5),
       cut=st.none() | st.integers(0, 400), flip=st.none() | st.tuples(
           st.integers(0, 400), st.integers(1, 255)), junk=st.binary(max_size=3))
def test_any_datagram_parses_as_pymavlink_parses_it(frames, cut, flip, junk):
    """Random frames, MAVLink 1 and 2, cut short, a byte flipped, junk before them."""
    data = bytearray(junk + b''.join(_frame(*frame, mavlink1=v1) for frame, v1 in frames))
    if flip is not None and data:
        data[flip[0] % len(data)] ^= flip[1]
    if cut is not None:
        data = data[:cut]
    fast, slow = MavlinkLink('udpin:127.0.0.1:0'), MavlinkLink('udpin:127.0.0.1:0')
    slow._fast = None
    try:
        assert _seen(fast._parse(bytes(data))) == _seen(slow._parse(bytes(data)))
        assert fast.bad_frames == slow.bad_frames
        # and the parser is left as empty for the next datagram as pymavlink's
        after = heartbeat(9)
        assert _seen(fast._parse(after)) == _seen(slow._parse(after))
    finally:
        fast.close()
        slow.close()
