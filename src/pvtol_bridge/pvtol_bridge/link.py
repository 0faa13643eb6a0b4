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
The MAVLink link: a pymavlink connection opened from a URL, and the signing key.

This is the one class that touches sockets.  It makes no timing decisions: it sends
what it is given and returns what has arrived, each message with the address it came
from (UDP), so the bridge core can pin a listening socket to the vehicle it locked on.
Every datagram is parsed defensively: random or truncated bytes become nothing, never
an exception.
"""

import functools
import hashlib
import os
import select
import socket
import sys

os.environ.setdefault('MAVLINK20', '1')

from pymavlink import mavutil  # noqa: E402  (MAVLINK20 must be set first)
from pymavlink.generator.mavcrc import x25crc  # noqa: E402

URL_SCHEMES = ('udpin:', 'udpout:', 'tcp:', 'tcpin:', 'udp:')
#: The telemetry that arrives tens of times a second, decoded without pymavlink's parser
#: (``FastFrames``; messages without arrays only); everything else goes through pymavlink.
FAST_MESSAGES = ('ATTITUDE', 'LOCAL_POSITION_NED')


class LinkError(RuntimeError):
    """The link could not be opened, or its settings were refused; says why."""


def load_signing_key(path='', env='', environ=None):
    """
    Return the 32-byte MAVLink 2 signing key from a file or an env variable, or None.

    The text is either 64 hex digits (the key itself) or a passphrase, hashed with
    SHA-256 as MAVProxy's ``signing setup`` does.  The key never sits in a params file:
    only the path of the file or the name of the variable does.
    """
    environ = os.environ if environ is None else environ
    if path and env:
        raise LinkError('give signing_key_file or signing_key_env, not both')
    if path:
        try:
            with open(path, 'rb') as stream:
                raw = stream.read()
        except OSError as error:
            raise LinkError(f'cannot read signing key file {path}: {error.strerror}') from None
        text = raw.decode('utf-8', errors='replace').strip()
        if len(raw) == 32 and not text.isprintable():
            return bytes(raw)
    elif env:
        if env not in environ:
            raise LinkError(f'signing key variable {env} is not set')
        text = environ[env].strip()
    else:
        return None
    if not text:
        raise LinkError('the signing key is empty')
    try:
        if len(text) == 64:
            return bytes.fromhex(text)
    except ValueError:
        pass
    return hashlib.sha256(text.encode('utf-8')).digest()


def check_url(url):
    """Raise LinkError unless ``url`` is a pymavlink device this project supports."""
    if not isinstance(url, str) or not url:
        raise LinkError('url is empty')
    if url.startswith(URL_SCHEMES):
        host_port = url.split(':', 1)[1]
        if host_port.count(':') != 1:
            raise LinkError(f'{url}: expected SCHEME:HOST:PORT')
        port = host_port.split(':')[1]
        if not port.isdigit() or int(port) > 65535:
            raise LinkError(f'{url}: bad port {port!r}')
        return url
    if url.startswith('/') or url.upper().startswith('COM'):
        return url
    raise LinkError(f'{url}: not udpin:/udpout:/tcp:HOST:PORT or a serial device path')


def check_signature(mav, msgbuf, src_system, src_component):
    """
    Check an incoming frame's MAVLink 2 signature; a replacement for pymavlink's.

    pymavlink records a frame's timestamp for its stream (link id, system, component)
    before it checks the signature, so one frame with a wrong key and a far-future
    timestamp made every genuine frame of that stream look replayed, for as long as
    the forged timestamp stays ahead.  Here, as in MAVLink's C library, the signature
    comes first and only a signed frame moves the stream's timestamp: older or equal
    timestamps are replays; a new stream more than a minute behind our clock too.
    """
    signing = mav.signing
    digest = hashlib.sha256(signing.secret_key + bytes(msgbuf[:-6])).digest()
    if digest[:6] != bytes(msgbuf[-6:]):
        return False
    low, high = mav.mav_sign_unpacker.unpack(msgbuf[-12:-6])
    timestamp = low + (high << 32)
    stream = (msgbuf[-13], src_system, src_component)
    last = signing.stream_timestamps.get(stream)
    if last is not None and timestamp <= last:
        return False
    if last is None and timestamp + 6000 * 1000 < signing.timestamp:
        return False
    signing.stream_timestamps[stream] = timestamp
    signing.timestamp = max(signing.timestamp, timestamp)
    return True


class FastFrames:
    """
    The unsigned MAVLink 2 frames of the high-rate telemetry, decoded as pymavlink would.

    pymavlink's parser costs about 35 us a frame in pure Python (byte buffer, state
    machine, generic decode), a third of what the bridge spends at 100 frames a second.
    A datagram holds whole frames, so each of the ``names`` is checked and unpacked
    here with pymavlink's own message class (its struct, CRC extra, field order) and
    its CRC function: the same message object, a third of the cost.  Anything else
    (another message, MAVLink 1, a signed or corrupt frame, a frame cut short) is
    pymavlink's from that byte on, so what is returned is what pymavlink returns;
    ``test_link`` holds the two against each other on random and hostile datagrams.
    """

    def __init__(self, mav, names=FAST_MESSAGES):
        module = sys.modules[type(mav).__module__]
        self._header = module.MAVLink_header
        self._types = {}
        for cls in module.mavlink_map.values():
            if cls.msgname in names and all(n == 0 for n in cls.array_lengths):
                self._types[cls.id] = (cls, cls.unpacker, cls.unpacker.size,
                                       bytes([cls.crc_extra]), tuple(cls.orders))

    def split(self, data):
        """
        Return (messages, rest): the fast frames at the start of ``data``, decoded.

        ``rest`` is where the first frame that is not one starts (b'' at the end),
        for pymavlink's parser; a fast frame after it is pymavlink's too.
        """
        out = []
        i, n = 0, len(data)
        header, types = self._header, self._types
        while n - i >= 12 and data[i] == 0xFD and data[i + 2] == 0:
            length = data[i + 1]
            end = i + 10 + length
            if end + 2 > n:
                break
            msgid = data[i + 7] | data[i + 8] << 8 | data[i + 9] << 16
            entry = types.get(msgid)
            if entry is None:
                break
            cls, unpacker, size, extra, orders = entry
            crc = x25crc(data[i + 1:end] + extra).crc
            if crc != data[end] | data[end + 1] << 8:
                break
            payload = data[i + 10:end]
            if length < size:
                payload += bytes(size - length)
            values = unpacker.unpack(payload[:size])
            msg = cls(*[values[k] for k in orders])
            msg._signed = False
            msg._msgbuf = bytearray(data[i:end + 2])
            msg._payload = msg._msgbuf[6:-2]
            msg._crc = crc
            msg._header = header(msgid, 0, data[i + 3], length, data[i + 4], data[i + 5],
                                 data[i + 6])
            out.append(msg)
            i = end + 2
        return out, data[i:]


class MavlinkLink:
    """A pymavlink connection with sender addresses, pinning and signing."""

    def __init__(self, url, source_system=255, source_component=190, baud=57600,
                 signing_key=None):
        check_url(url)
        try:
            self.conn = mavutil.mavlink_connection(
                url, baud=baud, source_system=source_system,
                source_component=source_component, autoreconnect=True)
        except (OSError, ValueError) as error:
            raise LinkError(f'cannot open {url}: {error}') from None
        self.url = url
        self.mav = self.conn.mav
        self.mav.robust_parsing = True
        self._expected_length = self.mav.expected_length   #: the empty parser's
        self.signing = signing_key is not None
        if self.signing:
            if len(signing_key) != 32:
                raise LinkError('the signing key must be 32 bytes')
            self.conn.setup_signing(signing_key, sign_outgoing=True,
                                    allow_unsigned_callback=None)
            self.mav.check_signature = functools.partial(check_signature, self.mav)
        self._udp = isinstance(self.conn, mavutil.mavudp)
        # signed frames are pymavlink's (and check_signature's) alone
        self._fast = None if self.signing else FastFrames(self.mav)
        self.bad_frames = 0
        self.send_errors = 0
        self._pinned = False

    @property
    def local_port(self):
        """Return the local UDP port (useful when bound to port 0), else None."""
        if self._udp:
            return self.conn.port.getsockname()[1]
        return None

    def pin(self, address):
        """Send only to ``address`` from now on (a listening UDP socket's vehicle)."""
        if self._udp and self.conn.udp_server and address is not None:
            self.conn.clients = {address}
            self.conn.clients_last_alive = {address: 0.0}
            self._pinned = True

    def fileno(self):
        """Return the file descriptor to wait on (socket or serial port), or None."""
        port = getattr(self.conn, 'port', None)
        try:
            return port.fileno() if port is not None else None
        except (AttributeError, OSError, ValueError):
            return None

    def wait(self, timeout):
        """
        Block until data may be read or ``timeout`` s pass; return whether it may.

        What a reader thread sleeps on, so telemetry is read as it arrives.  Without a
        descriptor (an exotic connection) it sleeps the timeout and says True.
        """
        fd = self.fileno()
        if fd is None:
            select.select([], [], [], timeout)
            return True
        try:
            ready, _, _ = select.select([fd], [], [], timeout)
        except (OSError, ValueError):
            return False
        return bool(ready)

    def send(self, message):
        """Pack and send one pymavlink message object; socket errors are swallowed."""
        try:
            self.mav.send(message)
        except (OSError, ValueError, TypeError):
            self.send_errors += 1

    def _parse(self, data):
        """
        Return the messages of one datagram; a datagram is whole or nothing.

        pymavlink's parser keeps the bytes of a frame cut short and completes it with
        the next datagram's, so one truncated datagram (or a single 0xFD byte) used
        to cost the valid datagrams after it.  A frame that cannot complete within
        its datagram is dropped one byte at a time (the parser resynchronizes on the
        next start marker), and the parser starts every datagram empty.
        """
        mav = self.mav
        messages = []
        if self._fast is not None:
            messages, data = self._fast.split(data)
            if not data:
                return messages
        try:
            messages += mav.parse_buffer(data) or []
            cut = False
            while mav.buf_len() > 0:
                cut = True
                mav.buf_index += 1
                mav.expected_length = self._expected_length
                messages += mav.parse_buffer(b'') or []
            self.bad_frames += cut
        except Exception:  # noqa: B902  (pymavlink raises many kinds on garbage)
            self.bad_frames += 1
        finally:
            mav.buf, mav.buf_index = bytearray(), 0
            mav.expected_length = self._expected_length
        good = []
        for m in messages:
            if m.get_type() == 'BAD_DATA':
                self.bad_frames += 1
            else:
                good.append(m)
        return good

    def receive(self, limit=1000):
        """Return the messages that have arrived, as (message, sender address) pairs."""
        out = []
        if self._udp:
            for _ in range(limit):
                try:
                    data, address = self.conn.port.recvfrom(65535)
                except (BlockingIOError, InterruptedError, ConnectionRefusedError):
                    break
                except OSError:
                    break
                if self.conn.udp_server and not self._pinned:
                    self.conn.clients.add(address)
                    self.conn.clients_last_alive[address] = 0.0
                out.extend((m, address) for m in self._parse(data))
            return out
        for _ in range(limit):
            try:
                m = self.conn.recv_msg()
            except Exception:  # noqa: B902
                self.bad_frames += 1
                break
            if m is None:
                break
            if m.get_type() == 'BAD_DATA':
                self.bad_frames += 1
                continue
            out.append((m, None))
        return out

    def close(self):
        """Close the connection."""
        try:
            self.conn.close()
        except (OSError, socket.error):
            pass
