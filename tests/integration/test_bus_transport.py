"""The swarm bus over real Zenoh sessions: a Python router and client processes on loopback.

Child processes are started with multiprocessing "spawn" (a forked child of a process that used
zenoh hangs, notes/zenoh.md P1) and always close their sessions (P2).
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator

import pytest
import zenoh
from pymavlink.dialects.v20 import common as mavlink2

from airship_common.bus import SwarmBus, mavlink_key
from airship_common.zenoh_config import (
    BusConfig,
    UserPassword,
    client_config,
    free_tcp_port,
    open_client,
    open_router,
    router_config,
    serve_router,
)

SWARM = "test-bus"
SPAWN = mp.get_context("spawn")


def _router_on_free_port(**kwargs: object) -> Iterator[tuple[str, zenoh.Session]]:
    last: Exception | None = None
    for _ in range(5):
        ep = f"tcp/127.0.0.1:{free_tcp_port()}"
        try:
            cm = open_router(ep, **kwargs)  # type: ignore[arg-type]
            session = cm.__enter__()
        except zenoh.ZError as exc:  # port taken between the probe and the listen
            last = exc
            continue
        try:
            yield ep, session
        finally:
            cm.__exit__(None, None, None)
        return
    raise RuntimeError(f"could not start a router: {last}")


@pytest.fixture
def router() -> Iterator[tuple[str, zenoh.Session]]:
    yield from _router_on_free_port()


def _eventually(get: Callable[[], object], want: object, timeout_s: float = 3.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if get() == want:
            return True
        time.sleep(0.02)
    return False


def _sigterm_exits() -> None:
    def handler(_sig: int, _frm: object) -> None:
        raise SystemExit(0)

    signal.signal(signal.SIGTERM, handler)


def _position_frames(mav: mavlink2.MAVLink, i: int) -> bytes:
    """One sample: GLOBAL_POSITION_INT + LOCAL_POSITION_NED + ATTITUDE as MAVLink 2 frames."""
    gpi = mavlink2.MAVLink_global_position_int_message(
        time_boot_ms=1000 * i, lat=414_500_000 + i, lon=-84_300_000 - i, alt=120_000,
        relative_alt=100_000 + i, vx=500, vy=-20, vz=0, hdg=9000,
    )
    lpn = mavlink2.MAVLink_local_position_ned_message(
        time_boot_ms=1000 * i, x=float(i), y=-2.0 * i, z=-100.0, vx=5.0, vy=0.0, vz=0.0
    )
    att = mavlink2.MAVLink_attitude_message(
        time_boot_ms=1000 * i, roll=0.01, pitch=-0.02, yaw=0.5 + 0.001 * i,
        rollspeed=0.0, pitchspeed=0.0, yawspeed=0.001,
    )
    return gpi.pack(mav) + lpn.pack(mav) + att.pack(mav)


def _publisher_proc(ep: str, sysid: int, n: int) -> None:
    _sigterm_exits()
    mav = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=1)
    with open_client(ep) as s:
        bus = SwarmBus(s, SWARM)
        probe = s.declare_publisher(mavlink_key(SWARM, sysid))
        deadline = time.monotonic() + 5.0
        while not probe.matching_status.matching and time.monotonic() < deadline:
            time.sleep(0.01)
        probe.undeclare()
        for i in range(n):
            bus.publish_mavlink(sysid, _position_frames(mav, i))
            time.sleep(0.005)
        bus.close()


def test_mavlink_frames_reach_subscriber_in_another_process_through_router(router):
    ep, _ = router
    n, sysid = 40, 7
    got: list[bytes] = []
    done = threading.Event()

    def on_frames(frames: bytes) -> None:
        got.append(frames)
        if len(got) == n:
            done.set()

    with open_client(ep) as s, SwarmBus(s, SWARM) as bus:
        bus.subscribe_mavlink(sysid, on_frames)
        others: list[bytes] = []
        bus.subscribe_mavlink(sysid + 1, others.append)
        p = SPAWN.Process(target=_publisher_proc, args=(ep, sysid, n))
        p.start()
        try:
            assert done.wait(15.0), f"received {len(got)} of {n} samples"
        finally:
            p.join(10.0)
    assert p.exitcode == 0
    assert others == []
    parser = mavlink2.MAVLink(None)
    for i, frames in enumerate(got):
        msgs = parser.parse_buffer(bytearray(frames))
        assert [m.get_type() for m in msgs] == [
            "GLOBAL_POSITION_INT", "LOCAL_POSITION_NED", "ATTITUDE"
        ]
        assert all(m.get_srcSystem() == sysid for m in msgs)
        gpi, lpn, att = msgs
        assert gpi.lat == 414_500_000 + i and gpi.relative_alt == 100_000 + i
        assert lpn.x == pytest.approx(float(i)) and lpn.y == pytest.approx(-2.0 * i)
        assert att.yaw == pytest.approx(0.5 + 0.001 * i, abs=1e-6)


def test_latest_mavlink_keeps_only_newest_sample(router):
    ep, _ = router
    with open_client(ep) as a, open_client(ep) as b, SwarmBus(a, SWARM) as pub, \
            SwarmBus(b, SWARM) as sub:
        latest = sub.latest_mavlink(3)
        last = sub.subscribe_mavlink(3, lambda _f: None)
        time.sleep(0.2)
        assert latest.take() is None
        for i in range(10):
            pub.publish_mavlink(3, bytes([i]) * 20)
        deadline = time.monotonic() + 2.0
        newest = None
        while time.monotonic() < deadline:
            got = latest.take()
            if got is not None:
                newest = got
                if got[0] == 9:
                    break
            time.sleep(0.01)
        assert newest == bytes([9]) * 20
        assert latest.take() is None
        last.close()


def _gcs_proc(ep: str, payload: bytes, index: int, seq: int) -> None:
    _sigterm_exits()
    with open_client(ep) as s:
        bus = SwarmBus(s, SWARM)
        bus.put_formation_set(payload)
        bus.put_active_formation(index, seq)
        # The puts are queued for the router; a round trip through it proves they arrived.
        assert bus.get_formation_set() == payload
        bus.close()


def test_late_joiner_gets_formation_set_after_the_uploader_exited(router):
    ep, _ = router
    v1 = b'{"formations": [{"name": "line"}]}'
    p = SPAWN.Process(target=_gcs_proc, args=(ep, v1, 2, 5))
    p.start()
    p.join(15.0)
    assert p.exitcode == 0
    with open_client(ep) as s, SwarmBus(s, SWARM) as bus:
        assert bus.get_formation_set() == v1
        assert bus.get_active_formation() == (2, 5)
        sets: list[bytes] = []
        actives: list[tuple[int, int]] = []
        bus.subscribe_formation_set(sets.append)
        bus.subscribe_active_formation(lambda i, q: actives.append((i, q)))
        assert sets == [v1]
        assert actives == [(2, 5)]
        with open_client(ep) as s2, SwarmBus(s2, SWARM) as gcs2:
            v2 = b'{"formations": [{"name": "V"}]}'
            gcs2.put_formation_set(v2)
            gcs2.put_active_formation(0, 6)
            gcs2.put_active_formation(1, 4)  # older seq than the current one: not delivered
            deadline = time.monotonic() + 3.0
            while (len(sets) < 2 or len(actives) < 2) and time.monotonic() < deadline:
                time.sleep(0.01)
            time.sleep(0.1)
        assert sets == [v1, v2]
        assert actives == [(2, 5), (0, 6)]
    with open_client(ep) as s3, SwarmBus(s3, "other-swarm") as other:
        assert other.get_formation_set(timeout_s=1.0) is None


def test_formation_set_served_by_uploader_when_router_has_no_store():
    for ep, _ in _router_on_free_port(store=False):
        with open_client(ep) as a, open_client(ep) as b, SwarmBus(a, SWARM) as gcs, \
                SwarmBus(b, SWARM) as ship:
            assert ship.get_formation_set(timeout_s=1.0) is None
            gcs.put_formation_set(b"set-1")
            # The uploader's queryable reaches the router on another link than the query:
            # eventually consistent, within milliseconds.
            assert _eventually(ship.get_formation_set, b"set-1")
            gcs.close()
            assert ship.get_formation_set(timeout_s=1.0) is None


def _presence_proc(ep: str, sysid: int, lease_ms: int) -> None:
    _sigterm_exits()
    with open_client(client_config(ep, lease_ms=lease_ms)) as s:
        bus = SwarmBus(s, SWARM)
        bus.declare_presence(sysid)
        try:
            while True:
                time.sleep(0.05)
        finally:
            bus.close()


def _wait_presence(events: list[tuple[float, int, bool]], sysid: int, alive: bool,
                   timeout_s: float) -> float:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        for t, i, a in list(events):
            if i == sysid and a == alive:
                return t
        time.sleep(0.002)
    raise AssertionError(f"presence of {sysid} never became {alive}: {events}")


def test_killed_process_is_seen_gone_within_documented_timeout(router):
    """SIGKILL: gone within 0.5 s (measured ~10 ms: the TCP link resets)."""
    ep, _ = router
    events: list[tuple[float, int, bool]] = []
    with open_client(ep) as s, SwarmBus(s, SWARM) as bus:
        bus.watch_presence(lambda i, a: events.append((time.monotonic(), i, a)))
        p = SPAWN.Process(target=_presence_proc, args=(ep, 11, 2000))
        p.start()
        try:
            _wait_presence(events, 11, True, 15.0)
            assert _eventually(bus.present, {11})
            t_kill = time.monotonic()
            os.kill(p.pid, signal.SIGKILL)
            t_gone = _wait_presence(events, 11, False, 2.0)
        finally:
            p.join(5.0)
        assert t_gone - t_kill < 0.5
        assert _eventually(bus.present, set())


def test_hung_process_is_seen_gone_after_the_lease():
    """SIGSTOP keeps the socket open: gone only at lease expiry (lease_ms on router and client)."""
    lease_ms = 500
    last: Exception | None = None
    for _ in range(5):
        ep = f"tcp/127.0.0.1:{free_tcp_port()}"
        try:
            cm = open_router(router_config(ep, lease_ms=lease_ms))
            cm.__enter__()
            break
        except zenoh.ZError as exc:
            last = exc
    else:
        raise RuntimeError(f"could not start a router: {last}")
    events: list[tuple[float, int, bool]] = []
    try:
        with open_client(client_config(ep, lease_ms=lease_ms)) as s, SwarmBus(s, SWARM) as bus:
            bus.watch_presence(lambda i, a: events.append((time.monotonic(), i, a)))
            p = SPAWN.Process(target=_presence_proc, args=(ep, 12, lease_ms))
            p.start()
            try:
                _wait_presence(events, 12, True, 15.0)
                t_stop = time.monotonic()
                os.kill(p.pid, signal.SIGSTOP)
                t_gone = _wait_presence(events, 12, False, 5.0)
            finally:
                os.kill(p.pid, signal.SIGKILL)
                p.join(5.0)
            assert 0.5 * lease_ms / 1000 < t_gone - t_stop < 3.0 * lease_ms / 1000
    finally:
        cm.__exit__(None, None, None)


def test_two_routers_with_auth_relay_between_hosts(tmp_path):
    """Multi-host shape on one host: client A -> router A <- router B <- client B, usrpwd auth."""
    creds = tmp_path / "users.txt"
    creds.write_text("hostA:pwA\nhostB:pwB\nship:shippw\n")
    port_a, port_b = free_tcp_port(), free_tcp_port()
    cfg_a = BusConfig(listen=[f"tcp/127.0.0.1:{port_a}"],
                      auth=UserPassword(user="hostA", password="pwA"), credentials_file=creds)
    cfg_b = BusConfig(listen=[f"tcp/127.0.0.1:{port_b}"], routers=[f"tcp/127.0.0.1:{port_a}"],
                      auth=UserPassword(user="hostB", password="pwB"), credentials_file=creds)
    ship = UserPassword(user="ship", password="shippw")
    got: list[bytes] = []
    with open_router(cfg_a), open_router(cfg_b):
        ca = cfg_a.model_copy(update={"auth": ship})
        cb = cfg_b.model_copy(update={"auth": ship})
        with open_client(ca.client_zenoh_config()) as sa, \
                open_client(cb.client_zenoh_config()) as sb, \
                SwarmBus(sa, SWARM) as bus_a, SwarmBus(sb, SWARM) as bus_b:
            bus_b.subscribe_mavlink(5, got.append)
            deadline = time.monotonic() + 5.0
            i = 0
            while not got and time.monotonic() < deadline:
                bus_a.publish_mavlink(5, b"hello-%d" % i)
                i += 1
                time.sleep(0.02)
            assert got and got[0].startswith(b"hello-")
            bus_a.put_formation_set(b"fs")
            assert _eventually(bus_b.get_formation_set, b"fs")
        bad = cfg_a.model_copy(update={"auth": UserPassword(user="ship", password="wrong")})
        with pytest.raises(zenoh.ZError):
            with open_client(bad.model_copy(update={"connect_timeout_ms": 0})):
                pass
        with pytest.raises(zenoh.ZError):
            with open_client(client_config(f"tcp/127.0.0.1:{port_a}", connect_timeout_ms=0)):
                pass


def test_router_served_from_a_spawned_process_routes_between_clients():
    stop, ready = SPAWN.Event(), SPAWN.Event()
    ep = f"tcp/127.0.0.1:{free_tcp_port()}"
    p = SPAWN.Process(target=serve_router, args=(ep, stop), kwargs={"ready": ready})
    p.start()
    try:
        assert ready.wait(15.0)
        with open_client(ep) as a, open_client(ep) as b, SwarmBus(a, SWARM) as ga, \
                SwarmBus(b, SWARM) as gb:
            ga.put_formation_set(b"from-a")
            ga.close()  # only the router's store can answer now
            assert _eventually(gb.get_formation_set, b"from-a")
    finally:
        stop.set()
        p.join(10.0)
    assert p.exitcode == 0
