"""Batched telemetry sends: per-link frames packed from a shared payload are the bytes pymavlink
would make, several frames per datagram reach a real pymavlink client, and on a `skip_dead` link
(GCS) a target with no listener is skipped (but probed, and tlogged) until someone listens."""

from __future__ import annotations

import os
import socket
import time

os.environ.setdefault("MAVLINK20", "1")

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mav

from airship_common.tlog import read_tlog
from airship_sitl.links import udp
from airship_sitl.links.tlog import TlogWriter
from airship_sitl.links.udp import MAX_DATAGRAM_BYTES, MavlinkCodec, UdpLink


def _msgs() -> list:
    return [
        mav.MAVLink_heartbeat_message(7, 12, 129, 65536, 4, 3),
        mav.MAVLink_global_position_int_message(1234, 473977420, 85455940, 518000, 30000, 120, -5, 0, 9000),
        mav.MAVLink_attitude_message(1234, 0.01, -0.02, 1.5, 0.0, 0.001, 0.05),
        mav.MAVLink_statustext_message(6, b"formation switch 2", 0, 0),
        mav.MAVLink_obstacle_distance_message(5, 0, [10001] * 72, 5, 20, 10000, 5.0, 0.0, 12),
    ]


def test_frames_from_a_shared_payload_are_byte_identical_to_pymavlink() -> None:
    payloads: dict = {}          # keyed by id(msg): only valid while the messages live
    msgs = _msgs()
    first, second = MavlinkCodec(3), MavlinkCodec(3)
    second.mav.seq = 200
    def not_again(*_a, **_k):
        raise AssertionError("the payload was packed again")

    for m in msgs:
        a = first.encode(m, payloads)
        m.pack = not_again                        # the second link must use the cached payload
        b = second.encode(m, payloads)           # header and CRC only: payload from the cache
        ref = mav.MAVLink(None, srcSystem=3, srcComponent=1)
        ref.seq = (second.mav.seq - 1) % 256
        assert b == bytes(type(m).pack(m, ref))
        assert a[4] != b[4]                      # each link its own sequence number
    assert len(payloads) == len(msgs)
    for m in msgs:
        del m.pack
    assert [m.get_type() for m in MavlinkCodec(9).decode(b"".join(second.encode(m, payloads) for m in msgs))] == [
        m.get_type() for m in msgs]


def test_a_batch_is_few_datagrams_and_a_pymavlink_client_reads_every_frame() -> None:
    client = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=255)
    port = client.port.getsockname()[1]
    link = UdpLink("gcs", MavlinkCodec(3), ("127.0.0.1", 0), ("127.0.0.1", port))
    params = [mav.MAVLink_param_value_message(f"P{i:03d}".encode(), float(i), 9, 60, i) for i in range(60)]
    try:
        link.send_batch(_msgs() + params, {})
        got = []
        deadline = time.time() + 3.0
        while len(got) < 65 and time.time() < deadline:
            m = client.recv_match(blocking=True, timeout=0.5)
            if m is not None and m.get_type() != "BAD_DATA":
                got.append(m)
        assert [m.get_type() for m in got[:5]] == [m.get_type() for m in _msgs()]
        assert [m.param_index for m in got[5:]] == list(range(60))
        assert got[1].lat == 473977420 and got[3].text == "formation switch 2"
        c = link.codec.counters
        assert c.tx_frames == 65
        assert 2 <= c.tx_datagrams < 65     # batched, yet split: 65 frames do not fit one datagram
    finally:
        link.close()
        client.close()


def test_datagrams_stay_within_the_size_limit() -> None:
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(1.0)
    link = UdpLink("api", MavlinkCodec(3), ("127.0.0.1", 0), rx.getsockname())
    try:
        msgs = [mav.MAVLink_obstacle_distance_message(i, 0, [i] * 72, 5, 20, 10000, 5.0, 0.0, 12) for i in range(1, 30)]
        link.send_batch(msgs, None)
        sizes, frames = [], 0
        for _ in range(link.codec.counters.tx_datagrams):
            data = rx.recv(65535)
            sizes.append(len(data))
            frames += len(MavlinkCodec(9).decode(data))
        assert frames == 29
        assert max(sizes) <= MAX_DATAGRAM_BYTES
    finally:
        link.close()
        rx.close()


def test_a_target_without_listener_is_probed_and_found_once_it_listens(tmp_path, monkeypatch) -> None:
    monkeypatch.setattr(udp, "DEAD_PROBE_S", 0.2)
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()                                    # a free port nobody listens on
    tlog = TlogWriter(tmp_path / "gcs.tlog")
    link = UdpLink("gcs", MavlinkCodec(3, tlog=tlog), ("127.0.0.1", 0), ("127.0.0.1", port), skip_dead=True)
    always = UdpLink("companion", MavlinkCodec(3), ("127.0.0.1", 0), ("127.0.0.1", port))
    batches = 0

    def send_gcs() -> None:
        nonlocal batches
        link.send_batch(_msgs()[1:3], {})
        batches += 1

    try:
        for _ in range(20):                          # no heartbeat in these batches
            always.send_batch(_msgs()[1:3], {})
            send_gcs()
            time.sleep(0.005)
        c = link.codec.counters
        assert ("127.0.0.1", port) in link.dead
        assert c.tx_skipped >= 15 and c.tx_datagrams <= 3   # the first datagram and probes only
        assert c.tx_errors == 0
        assert always.codec.counters.tx_datagrams == 20 and not always.dead   # part of the flight: always sent
        gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)   # a ground station starts
        gcs.bind(("127.0.0.1", port))
        gcs.settimeout(0.05)
        seen = None
        t0 = time.monotonic()
        while seen is None and time.monotonic() - t0 < 2.0:
            send_gcs()
            try:
                seen = gcs.recv(65535)
            except socket.timeout:
                pass
        assert seen is not None and time.monotonic() - t0 < 0.5
        for _ in range(5):                           # and from then on every batch
            send_gcs()
            assert len(MavlinkCodec(9).decode(gcs.recv(65535))) == 2
        gcs.close()
    finally:
        link.close()
        always.close()
    # every frame is in the file, those never sent to the port without listener too
    assert sum(1 for _ in read_tlog(tlog.path)) == 2 * batches > 2 * link.codec.counters.tx_datagrams


def test_a_heartbeat_always_probes_a_target_without_listener() -> None:
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    link = UdpLink("gcs", MavlinkCodec(3), ("127.0.0.1", 0), ("127.0.0.1", port), skip_dead=True)
    hb, gpi = _msgs()[0], _msgs()[1]
    try:
        for _ in range(3):
            link.send_batch([gpi], {})
        assert ("127.0.0.1", port) in link.dead
        gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)   # a ground station starts
        gcs.bind(("127.0.0.1", port))
        gcs.settimeout(0.2)
        link.send_batch([gpi], {})                   # still taken for dead: skipped
        link.send_batch([gpi, hb], {})               # the 1 Hz heartbeat goes out at once
        got = MavlinkCodec(9).decode(gcs.recv(65535))
        assert [m.get_type() for m in got] == ["GLOBAL_POSITION_INT", "HEARTBEAT"]
        assert ("127.0.0.1", port) not in link.dead
        gcs.close()
    finally:
        link.close()
