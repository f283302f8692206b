"""Link framing: malformed frames, bad CRCs, unknown ids and signing are dropped and counted;
.tlog records are standard; UDP links reach both listening and sending clients."""

from __future__ import annotations

import os
import socket
import struct
import time

os.environ.setdefault("MAVLINK20", "1")

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mav

from airship_sitl.links.ports import SWARM_SPAN, default_ports
from airship_sitl.links.tlog import TlogWriter
from airship_sitl.links.udp import MavlinkCodec, UdpLink

KEY = bytes(range(32))


def _frame(msg, sysid=245, comp=190, key=None) -> bytes:
    m = mav.MAVLink(None, sysid, comp)
    if key is not None:
        m.signing.secret_key = key
        m.signing.sign_outgoing = True
        m.signing.timestamp = int((time.time() - 1420070400) * 1e5)
    return bytes(msg.pack(m))


def _hb():
    return mav.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)


def _cmd():
    return mav.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)


def test_bad_frames_are_dropped_and_counted_good_ones_survive() -> None:
    c = MavlinkCodec(1)
    good = _frame(_cmd())
    bad_crc = bytearray(good)
    bad_crc[-1] ^= 0xFF
    truncated = good[:-5]
    garbage = bytes([0x55, 0x12, 0x00]) + os.urandom(40).replace(b"\xfd", b"\x00").replace(b"\xfe", b"\x00")
    unknown = bytearray(_frame(_hb()))
    unknown[7:10] = (54321).to_bytes(3, "little")                    # msgid nobody defines
    assert c.decode(bytes(bad_crc)) == [] and c.counters.rx_bad_crc == 1
    assert c.decode(truncated) == [] and c.counters.rx_malformed >= 1
    assert c.decode(garbage) == []
    assert c.decode(bytes(unknown)) == [] and c.counters.rx_unknown_msgid + c.counters.rx_bad_crc >= 2
    for _ in range(200):                                             # fuzz: never raises
        c.decode(os.urandom(int.from_bytes(os.urandom(1), "big") % 300))
    msgs = c.decode(good + good)                                     # parser state is clean again
    assert [m.get_type() for m in msgs] == ["COMMAND_LONG", "COMMAND_LONG"]


def test_signing_refuses_unsigned_and_wrongly_signed_frames() -> None:
    c = MavlinkCodec(1, signing_key=KEY)
    assert c.decode(_frame(_cmd())) == [] and c.counters.rx_unsigned_refused == 1
    assert c.decode(_frame(_cmd(), key=bytes(32))) == [] and c.counters.rx_bad_signature == 1
    ok = c.decode(_frame(_cmd(), key=KEY))
    assert [m.get_type() for m in ok] == ["COMMAND_LONG"]
    out = c.encode(_hb())
    assert out[2] & mav.MAVLINK_IFLAG_SIGNED                         # outgoing frames are signed
    c.set_require_signed(False)
    assert len(c.decode(_frame(_cmd(), sysid=246))) == 1              # MAV_SIGN_REQ=0 accepts unsigned
    with pytest.raises(ValueError):
        MavlinkCodec(1, signing_key=b"short")


def test_tlog_is_big_endian_usec_plus_frame_and_readable_by_pymavlink(tmp_path) -> None:
    path = tmp_path / "a.tlog"
    w = TlogWriter(path)
    c = MavlinkCodec(7, tlog=w)
    c.encode(_hb())
    c.decode(_frame(_cmd()))
    w.close()
    raw = path.read_bytes()
    t_us = struct.unpack(">Q", raw[:8])[0]
    assert abs(t_us / 1e6 - time.time()) < 60 and raw[8] == 0xFD
    log = mavutil.mavlink_connection(str(path))
    types = []
    while (m := log.recv_match()) is not None:
        types.append((m.get_type(), m.get_srcSystem()))
    assert types == [("HEARTBEAT", 7), ("COMMAND_LONG", 245)]


def test_port_scheme_has_no_collisions_for_200_airships_and_two_swarms() -> None:
    seen: set[int] = set()
    for offset in (0, 2000):
        for i in range(1, 201):
            ports = default_ports(i, offset)
            new = set(ports.all()) - {ports.gcs_remote}
            assert not (new & seen) and len(new) == 5
            seen |= new
        assert default_ports(1, offset).gcs_remote not in seen
    assert SWARM_SPAN < 2000
    assert default_ports(1).gcs_remote == 14550 and default_ports(1).api_remote == 15001


def test_udp_link_serves_listening_and_sending_clients() -> None:
    listener = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    listener.bind(("127.0.0.1", 0))
    listener.settimeout(2.0)
    link = UdpLink("api", MavlinkCodec(4), ("127.0.0.1", 0), listener.getsockname())
    try:
        link.send(_hb())                                             # client that listens
        data, addr = listener.recvfrom(2048)
        assert addr[1] == link.local_port
        assert MavlinkCodec(9).decode(data)[0].get_srcSystem() == 4
        sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)   # client that sends first
        sender.settimeout(2.0)
        sender.sendto(_frame(_cmd()), ("127.0.0.1", link.local_port))
        deadline = time.time() + 2
        got = []
        while not got and time.time() < deadline:
            got = link.receive()
            time.sleep(0.01)
        assert got[0].get_type() == "COMMAND_LONG"
        link.send(_hb())
        assert MavlinkCodec(9).decode(sender.recvfrom(2048)[0])[0].get_type() == "HEARTBEAT"
        sender.close()
    finally:
        link.close()
        listener.close()
