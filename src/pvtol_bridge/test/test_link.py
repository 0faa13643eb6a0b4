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

"""The MAVLink link's parser against hostile datagrams, and its signature check."""

import os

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
