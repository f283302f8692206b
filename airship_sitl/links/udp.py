"""One MAVLink link over one UDP socket.

`MavlinkCodec` is the socket-free half: it decodes datagrams into messages (dropping and
counting malformed frames, bad CRCs, unknown message ids, and - with signing - unsigned or
wrongly signed frames) and packs outgoing messages as (sysid, compid 1) with its own sequence
numbers and, with a key, MAVLink 2 signatures. `UdpLink` puts a codec on a socket.

Addressing: the link binds `local` and sends every message to the fixed `remote` (if any) and to
every peer it has heard from in the last `peer_timeout_s` seconds, so both client styles work:
a client that listens (`udpin://0.0.0.0:<remote>`) and one that sends first to `local`.
"""

from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")

import socket
import time
from dataclasses import dataclass, field
from typing import Any, Optional

from pymavlink.dialects.v20 import ardupilotmega as mav

from airship_sitl.links.tlog import TlogWriter

SIGNING_EPOCH_S = 1420070400  # 2015-01-01T00:00:00Z
UNSIGNED_ALLOWED = {mav.MAVLINK_MSG_ID_RADIO_STATUS}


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

    def encode(self, msg: Any) -> bytes:
        buf = bytes(msg.pack(self.mav))
        self.mav.seq = (self.mav.seq + 1) % 256
        self.counters.tx_frames += 1
        if self.tlog is not None:
            self.tlog.write(buf)
        return buf


@dataclass
class UdpLink:
    """A named MAVLink link on one UDP socket."""

    name: str
    codec: MavlinkCodec
    local: tuple[str, int]
    remote: Optional[tuple[str, int]] = None
    peer_timeout_s: float = 15.0
    sock: socket.socket = field(init=False)
    peers: dict[tuple[str, int], float] = field(init=False, default_factory=dict)

    def __post_init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 0)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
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
            except OSError:
                break  # e.g. ICMP port unreachable from an earlier send: harmless on UDP
            msgs = self.codec.decode(data)
            if msgs:
                self.peers[addr] = now
            out.extend(msgs)
        return out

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
        buf = self.codec.encode(msg)
        for addr in self._targets():
            try:
                self.sock.sendto(buf, addr)
            except OSError:
                self.codec.counters.tx_errors += 1

    def close(self) -> None:
        self.sock.close()
        if self.codec.tlog is not None:
            self.codec.tlog.close()
