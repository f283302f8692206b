"""One MAVLink link over one UDP socket.

`MavlinkCodec` is the socket-free half: it decodes datagrams into messages (dropping and
counting malformed frames, bad CRCs, unknown message ids, and - with signing - unsigned or
wrongly signed frames) and packs outgoing messages as (sysid, compid 1) with its own sequence
numbers and, with a key, MAVLink 2 signatures. `UdpLink` puts a codec on a socket.

Addressing: the link binds `local` and sends every message to the fixed `remote` (if any) and to
every peer it has heard from in the last `peer_timeout_s` seconds, so both client styles work:
a client that listens (`udpin://0.0.0.0:<remote>`) and one that sends first to `local`.

Batching: `send_batch` packs the frames of one tick into as few datagrams as fit in
`MAX_DATAGRAM_BYTES` (MAVLink over UDP allows several frames per datagram; pymavlink, MAVProxy,
MAVSDK and QGroundControl parse them all) and sends each datagram once per target.

No listener (links made with `skip_dead`, the GCS link: its clients are people's ground stations,
outside the simulated flight): with IP_RECVERR (Linux) the kernel reports the ICMP
port-unreachable a datagram to a closed loopback port causes, with the destination. Such a target
is sent only batches holding a HEARTBEAT (1 Hz wall), or one batch after `DEAD_PROBE_S` wall
seconds without one (probes), until a probe draws no error or a datagram arrives from it: a
ground station started later gets the vehicle's next heartbeat as it would have without this. Every frame is still encoded and written to the .tlog as if sent. The API and companion
links always send: their clients (formation module, launcher) are part of a lockstep flight, and
a second of wall time without telemetry would be many seconds of sim time and change the flight.
"""

from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")

import errno
import socket
import struct
import time
from dataclasses import dataclass, field
from typing import Any, Optional, Sequence

from pymavlink.dialects.v20 import ardupilotmega as mav

from airship_common.mavframes import MAX_DATAGRAM_BYTES, datagrams

from airship_sitl.fc.fastpack import PackedMessage
from airship_sitl.links.tlog import TlogWriter

try:
    from fastcrc.crc16 import mcrf4xx as _mcrf4xx
except ImportError:  # pymavlink's own (slower) X.25 CRC
    _mcrf4xx = None

SIGNING_EPOCH_S = 1420070400  # 2015-01-01T00:00:00Z
UNSIGNED_ALLOWED = {mav.MAVLINK_MSG_ID_RADIO_STATUS}
DEAD_PROBE_S = 1.0          # wall s: longest gap between probes of a target that refused a datagram
_HEARTBEAT_ID = mav.MAVLINK_MSG_ID_HEARTBEAT
_HDR_V2 = struct.Struct("<BBBBBBBHB")
_CRC = struct.Struct("<H")
_IP_RECVERR = getattr(socket, "IP_RECVERR", 11)


def _x25(buf: bytes) -> int:
    if _mcrf4xx is not None:
        return _mcrf4xx(buf, 0xFFFF)
    return mav.x25crc(buf).crc


@dataclass
class LinkCounters:
    """Receive / send statistics of one link."""

    rx_datagrams: int = 0
    rx_frames: int = 0
    rx_bad_crc: int = 0
    rx_malformed: int = 0       # bad prefix, bad length, truncated, undecodable payload
    rx_unknown_msgid: int = 0
    rx_bad_signature: int = 0
    rx_unsigned_refused: int = 0
    tx_frames: int = 0
    tx_datagrams: int = 0
    tx_skipped: int = 0         # datagrams not sent to a target known to have no listener
    tx_errors: int = 0

    def as_dict(self) -> dict[str, int]:
        return dict(self.__dict__)


class MavlinkCodec:
    """Frame-level MAVLink for one link (no sockets)."""

    def __init__(
        self,
        sysid: int,
        compid: int = 1,
        *,
        signing_key: Optional[bytes] = None,
        require_signed: bool = True,
        link_id: int = 0,
        tlog: Optional[TlogWriter] = None,
    ) -> None:
        self.mav = mav.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.mav.robust_parsing = True
        self.counters = LinkCounters()
        self.tlog = tlog
        self.signing = signing_key is not None
        if signing_key is not None:
            if len(signing_key) != 32:
                raise ValueError(f"signing key must be 32 bytes, got {len(signing_key)}")
            sg = self.mav.signing
            sg.secret_key = signing_key
            sg.sign_outgoing = True
            sg.link_id = link_id
            sg.timestamp = int((time.time() - SIGNING_EPOCH_S) * 1e5)
            self.set_require_signed(require_signed)

    def set_require_signed(self, require: bool) -> None:
        """With a key: refuse unsigned frames (except RADIO_STATUS) or accept them."""
        if not self.signing:
            return
        if require:
            self.mav.signing.allow_unsigned_callback = lambda _m, msgid: msgid in UNSIGNED_ALLOWED
        else:
            self.mav.signing.allow_unsigned_callback = lambda _m, msgid: True

    def _reset_parser(self) -> None:
        p = self.mav
        p.buf = bytearray()
        p.buf_index = 0
        p.expected_length = mav.HEADER_LEN_V1 + 2

    def decode(self, data: bytes) -> list[Any]:
        """Messages in one datagram. Never raises on bad input; counts what it drops."""
        self.counters.rx_datagrams += 1
        out: list[Any] = []
        try:
            msgs = self.mav.parse_buffer(data) or []
        except Exception:  # pymavlink raises on some malformed inputs even in robust mode
            msgs = []
            self.counters.rx_malformed += 1
        for m in msgs:
            t = m.get_type()
            if t == "BAD_DATA":
                reason = getattr(m, "reason", "")
                raw = bytes(m.data) if hasattr(m, "data") else b""
                if "Invalid signature" in reason:
                    signed = len(raw) > 2 and raw[0] == mav.PROTOCOL_MARKER_V2 and raw[2] & mav.MAVLINK_IFLAG_SIGNED
                    if signed:
                        self.counters.rx_bad_signature += 1
                    else:
                        self.counters.rx_unsigned_refused += 1
                elif "CRC" in reason:
                    self.counters.rx_bad_crc += 1
                else:
                    self.counters.rx_malformed += 1
                continue
            if t.startswith("UNKNOWN") or m.get_msgId() < 0:
                self.counters.rx_unknown_msgid += 1
                continue
            self.counters.rx_frames += 1
            if self.tlog is not None:
                self.tlog.write(bytes(m.get_msgbuf()))
            out.append(m)
        if self.mav.buf_len() > 0:  # a datagram ends every frame: leftovers are a truncated frame
            self.counters.rx_malformed += 1
            self._reset_parser()
        return out

    def encode(self, msg: Any, payloads: Optional[dict[int, tuple[int, int, bytes]]] = None,
               t_unix_s: Optional[float] = None) -> bytes:
        """One frame of `msg` with this link's next sequence number (and signature, with a key).

        A `PackedMessage` (unsigned link) is framed from its payload. `payloads`
        (id(msg) -> (msgid, crc_extra, payload)) is shared by the links of one flush: another
        message's payload is packed once and only the header and CRC are made per link, byte
        for byte what pymavlink's `pack` gives. It must not outlive the flush's messages."""
        buf = self._frame(msg, payloads)
        if self.tlog is not None:
            self.tlog.write(buf, t_unix_s)
        return buf

    def encode_batch(self, msgs: Sequence[Any], payloads: Optional[dict] = None,
                     t_unix_s: Optional[float] = None) -> list[bytes]:
        """`encode` of each of `msgs`, in order; the frames go to the .tlog in one write."""
        frames = [self._frame(m, payloads) for m in msgs]
        if self.tlog is not None:
            self.tlog.write_many(frames, t_unix_s)
        return frames

    def _frame(self, msg: Any, payloads: Optional[dict[int, tuple[int, int, bytes]]]) -> bytes:
        m = self.mav
        if type(msg) is PackedMessage and not self.signing:
            fmt = msg.fmt
            buf = self._v2(fmt.msgid, fmt.crc_extra, msg.payload)
        else:
            key = id(msg)
            cached = None if payloads is None or self.signing else payloads.get(key)
            if cached is None:
                buf = bytes(msg.pack(m))
                if payloads is not None and not self.signing and buf[0] == mav.PROTOCOL_MARKER_V2:
                    payloads[key] = (msg.get_msgId(), msg.crc_extra, buf[10:-2])
            else:
                buf = self._v2(*cached)
        m.seq = (m.seq + 1) % 256
        self.counters.tx_frames += 1
        return buf

    def _v2(self, msgid: int, crc_extra: int, payload: bytes) -> bytes:
        """Unsigned MAVLink 2 frame of a packed payload with this link's header."""
        m = self.mav
        hdr = _HDR_V2.pack(253, len(payload), 0, 0, m.seq, m.srcSystem, m.srcComponent,
                           msgid & 0xFFFF, msgid >> 16)
        body = hdr + payload
        return body + _CRC.pack(_x25(body[1:] + bytes((crc_extra,))))


@dataclass
class UdpLink:
    """A named MAVLink link on one UDP socket."""

    name: str
    codec: MavlinkCodec
    local: tuple[str, int]
    remote: Optional[tuple[str, int]] = None
    peer_timeout_s: float = 15.0
    skip_dead: bool = False
    """Skip (probe at 1 Hz wall) targets that refused the last datagram; see the module docstring."""
    sock: socket.socket = field(init=False)
    peers: dict[tuple[str, int], float] = field(init=False, default_factory=dict)

    dead: dict[tuple[str, int], float] = field(init=False, default_factory=dict)
    """Targets that refused a datagram (ICMP port unreachable) -> wall time of the next probe."""

    def __post_init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 0)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        self._recverr = False
        if self.skip_dead:
            try:
                self.sock.setsockopt(socket.IPPROTO_IP, _IP_RECVERR, 1)
                self._recverr = True
            except OSError:  # not Linux: every target is always sent to
                pass
        self.sock.bind(self.local)
        self.sock.setblocking(False)

    @property
    def local_port(self) -> int:
        return self.sock.getsockname()[1]

    def fileno(self) -> int:
        return self.sock.fileno()

    def receive(self, max_datagrams: int = 256) -> list[Any]:
        """Drain pending datagrams (non-blocking); decoded messages in arrival order."""
        out: list[Any] = []
        now = time.monotonic()
        for _ in range(max_datagrams):
            try:
                data, addr = self.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                break
            except OSError as e:
                if e.errno == errno.ECONNREFUSED and self._recverr:
                    self._read_errors()  # an earlier send's ICMP error, reported here once
                    continue
                break
            msgs = self.codec.decode(data)
            if msgs:
                self.peers[addr] = now
                self.dead.pop(addr, None)
            out.extend(msgs)
        return out

    def _read_errors(self) -> None:
        """Drain the socket's error queue: every refused destination becomes dead until its probe."""
        if not self._recverr:
            return
        for _ in range(64):
            try:
                _data, _anc, _flags, addr = self.sock.recvmsg(1, 512, socket.MSG_ERRQUEUE)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return
            if addr:
                self.dead[(addr[0], addr[1])] = time.monotonic() + DEAD_PROBE_S

    def _targets(self) -> list[tuple[str, int]]:
        now = time.monotonic()
        stale = [a for a, t in self.peers.items() if now - t > self.peer_timeout_s]
        for a in stale:
            del self.peers[a]
        targets = list(self.peers)
        if self.remote is not None and self.remote not in self.peers:
            targets.append(self.remote)
        return targets

    def send(self, msg: Any) -> None:
        """Encode and send one message (one datagram)."""
        self._send_datagrams([self.codec.encode(msg)], msg.get_msgId() == _HEARTBEAT_ID)

    def send_batch(self, msgs: Sequence[Any], payloads: Optional[dict] = None) -> None:
        """Encode `msgs` in order and send them in as few datagrams as fit MAX_DATAGRAM_BYTES.
        `payloads`: see MavlinkCodec.encode (shared by the links of one flush)."""
        if not msgs:
            return
        t = time.time() if self.codec.tlog is not None else None
        grams = datagrams(self.codec.encode_batch(msgs, payloads, t), MAX_DATAGRAM_BYTES)
        heartbeat = self._recverr and any(m.get_msgId() == _HEARTBEAT_ID for m in msgs)
        self._send_datagrams(grams, heartbeat)

    def _send_datagrams(self, grams: list[bytes], heartbeat: bool = False) -> None:
        # No error-queue read here: a refusal queued since the last batch is reported by the
        # next system call on the socket (the run loop's receive, or the first sendto below)
        # as ECONNREFUSED, and both drain the queue then.
        now = time.monotonic()
        c = self.codec.counters
        for addr in self._targets():
            probe = self.dead.get(addr)
            if probe is not None:
                if now < probe and not heartbeat:
                    c.tx_skipped += len(grams)
                    continue
                del self.dead[addr]  # probe: a refusal marks it dead again
            for g in grams:
                self._sendto(g, addr)

    def _sendto(self, data: bytes, addr: tuple[str, int]) -> None:
        c = self.codec.counters
        for _ in range(2):
            try:
                self.sock.sendto(data, addr)
                c.tx_datagrams += 1
                return
            except OSError as e:
                # With IP_RECVERR an ICMP error of an *earlier* datagram fails the next send
                # once (whatever its destination): learn who refused, then send again.
                if e.errno != errno.ECONNREFUSED or not self._recverr:
                    break
                self._read_errors()
                if addr in self.dead:
                    c.tx_skipped += 1
                    return
        c.tx_errors += 1

    def close(self) -> None:
        self.sock.close()
        if self.codec.tlog is not None:
            self.codec.tlog.close()
