"""The formation module's swarm transport over real Zenoh sessions (a router and two clients on
loopback): a follower waits for its leader's position sample of the current tick, the wait ends
when the leader's presence goes and is bounded in wall time (autopilot/transport.py)."""

from __future__ import annotations

import random
import threading
import time
from collections.abc import Iterator

import pytest
import zenoh

from airship_common.bus import SwarmBus, stamp_of
from airship_common.zenoh_config import free_tcp_port, open_client, open_router
from autopilot.module import ModuleConfig
from autopilot.transport import FormationTransport

SWARM = "test-module-transport"
LEADER, FOLLOWER = 1, 2


@pytest.fixture
def pair() -> Iterator[tuple[FormationTransport, FormationTransport]]:
    """(leader's, follower's) transports, each on its own client session; the follower watches
    and follows the leader, whose presence it has seen."""
    for _ in range(5):
        ep = f"tcp/127.0.0.1:{free_tcp_port()}"
        try:
            router_cm = open_router(ep)
            router_cm.__enter__()
        except zenoh.ZError:
            continue
        break
    else:
        raise RuntimeError("could not start a router")
    try:
        with open_client(ep) as s_lead, open_client(ep) as s_fol:
            bus_l, bus_f = SwarmBus(s_lead, SWARM), SwarmBus(s_fol, SWARM)
            lead, fol = FormationTransport(bus_l, LEADER), FormationTransport(bus_f, FOLLOWER)
            fol.watch([LEADER])
            fol.follow(LEADER)
            deadline = time.monotonic() + 5.0
            while not fol.present(LEADER) and time.monotonic() < deadline:
                time.sleep(0.01)
            assert fol.present(LEADER)
            # The subscription reached the router once a sample published now arrives.
            while time.monotonic() < deadline:
                lead.publish_own(b"", -10)
                if fol.wait_sample(LEADER, -10, 0.1) == "got":
                    break
            # Samples keep their order: once this one is here, every earlier one is too.
            lead.publish_own(b"", -5)
            assert fol.wait_sample(LEADER, -5, 2.0) == "got"
            fol.take()
            try:
                yield lead, fol
            finally:
                for t, b in ((fol, bus_f), (lead, bus_l)):
                    try:
                        t.close()
                    except zenoh.ZError:
                        pass
                    b.close()
    finally:
        router_cm.__exit__(None, None, None)


def test_follower_acts_on_exactly_the_leaders_sample_of_its_own_tick(pair) -> None:
    lead, fol = pair
    rng = random.Random(5)
    got: dict[int, bytes] = {}
    for k in range(60):
        stamp = stamp_of(k * 0.1)
        delay = rng.uniform(0.0, 0.004)
        # The leader publishes in its own work phase, a little before or after the follower
        # starts to wait; empty frames mean "nothing new" and still end the wait.
        payload = b"" if k % 7 == 3 else bytes([k]) * 40
        pub = threading.Timer(delay, lead.publish_own, (payload, stamp))
        pub.start()
        assert fol.wait_sample(LEADER, stamp, 2.0) == "got"
        samples = fol.take_samples(LEADER, stamp)
        pub.join()
        assert [s for s, _ in samples] == [stamp], (k, samples)
        got[k] = samples[0][1]
    assert all(got[k] == (b"" if k % 7 == 3 else bytes([k]) * 40) for k in got)
    # Nothing was left behind for the next tick's read.
    assert fol.take()[0] == {}


def test_samples_of_later_ticks_stay_queued(pair) -> None:
    lead, fol = pair
    for k in (1, 2, 3):
        lead.publish_own(bytes([k]), stamp_of(k * 0.1))
    assert fol.wait_sample(LEADER, stamp_of(0.3), 2.0) == "got"
    assert [s for s, _ in fol.take_samples(LEADER, stamp_of(0.2))] == [100, 200]
    left = fol.take()[0]
    assert [s for s, _ in left[LEADER]] == [300]


def test_wait_is_bounded_in_wall_time_when_the_leader_is_silent(pair) -> None:
    _lead, fol = pair
    t0 = time.monotonic()
    assert fol.wait_sample(LEADER, stamp_of(1.0), 0.2) == "timeout"
    assert 0.19 <= time.monotonic() - t0 < 1.0


def test_wait_ends_when_the_leaders_presence_goes(pair) -> None:
    lead, fol = pair
    threading.Timer(0.1, lead.bus.withdraw_presence, (LEADER,)).start()
    t0 = time.monotonic()
    assert fol.wait_sample(LEADER, stamp_of(1.0), 5.0) == "gone"
    assert time.monotonic() - t0 < 2.0
    assert not fol.present(LEADER)
    # Gone already: no wait at all.
    t0 = time.monotonic()
    assert fol.wait_sample(LEADER, stamp_of(1.1), 5.0) == "gone"
    assert time.monotonic() - t0 < 0.05


def test_module_config_rejects_an_unknown_sync_mode() -> None:
    with pytest.raises(ValueError, match="leader_sync"):
        ModuleConfig(airship_id=2, leader_sync="newest")
    with pytest.raises(ValueError, match="leader_wait_s"):
        ModuleConfig(airship_id=2, leader_wait_s=0.0)


def test_every_airships_samples_arrive_with_their_stamps(pair) -> None:
    lead, fol = pair
    got: list[tuple[int, bytes, int | None]] = []
    done = threading.Event()

    def on_sample(sysid: int, frames: bytes, stamp: int | None) -> None:
        got.append((sysid, frames, stamp))
        if frames == b"last":
            done.set()

    sub = fol.bus.subscribe_all_mavlink_stamped(on_sample)
    try:
        deadline = time.monotonic() + 5.0
        while not got and time.monotonic() < deadline:   # until the subscription is in place
            lead.publish_own(b"", -1)
            time.sleep(0.02)
        lead.publish_own(b"abc", 4200)
        lead.bus.publish_mavlink(LEADER, b"unstamped")
        lead.bus.publish_mavlink(LEADER, b"last", 4300)
        assert done.wait(2.0)
    finally:
        sub.close()
    tail = [g for g in got if g[1] != b""]
    assert tail == [(LEADER, b"abc", 4200), (LEADER, b"unstamped", None), (LEADER, b"last", 4300)]


def test_take_before_a_tick_holds_back_what_peers_sent_in_it(pair) -> None:
    """Modules of one lockstep phase run concurrently: a fast leader's sample and formation switch
    of tick k may arrive before a slow follower reads its inputs of tick k. Both wait for the
    next tick's read, so every run reads the same thing."""
    lead, fol = pair
    lead.publish_own(b"k1", stamp_of(0.1))
    lead.publish_own(b"k2", stamp_of(0.2))
    lead.announce_switch(1, 1, stamp_of(0.1))
    lead.announce_switch(2, 2, stamp_of(0.2))
    assert fol.wait_sample(LEADER, stamp_of(0.2), 2.0) == "got"
    deadline = time.monotonic() + 2.0
    while len(fol._active) < 2 and time.monotonic() < deadline:
        time.sleep(0.01)
    samples, _sets, actives, _presence = fol.take(before=stamp_of(0.2))
    assert [f for _s, f in samples[LEADER]] == [b"k1"]
    assert actives == [(1, 1)]
    samples, _sets, actives, _presence = fol.take(before=stamp_of(0.3))
    assert [f for _s, f in samples[LEADER]] == [b"k2"]
    assert actives == [(2, 2)]


def test_a_follower_starts_its_tick_when_its_leaders_sample_of_the_tick_came(pair) -> None:
    """Flight card (autopilot/module.py, step 1): follower module 2 on a real UDP vehicle link and
    the pair's Zenoh sessions, its leader 1 in step. Stimulus: tick 0.2 s, the vehicle's
    GLOBAL_POSITION_INT already in the module's socket. Until the leader's sample of the tick is
    out the module has neither read its vehicle nor published; within 2 s of the leader's sample
    the follower's own sample of the tick is out, carrying the vehicle's frame as sent."""
    import socket

    from pymavlink.dialects.v20 import common as mav

    from autopilot.formation_set import FormationSet
    from autopilot.module import FormationModule
    from autopilot.presets import column
    from autopilot.vehicle import VehicleLink

    lead, fol = pair
    lead.watch([FOLLOWER])
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline:   # the leader side's subscription reached the router
        fol.publish_own(b"", -10)
        if lead.wait_sample(FOLLOWER, -10, 0.1) == "got":
            break
    lead.take()
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    vehicle = VehicleLink(f"udpin:127.0.0.1:{port}", FOLLOWER)
    module = FormationModule(ModuleConfig(airship_id=FOLLOWER), vehicle, fol)
    fol.bus.put_formation_set(FormationSet.build("card", [("column", column(2, 30.0, 50.0))]).to_json())
    lead.publish_own(b"", stamp_of(0.1))
    deadline = time.monotonic() + 5.0
    while module.status.leader_id != LEADER and time.monotonic() < deadline:
        module.read_inputs(0.1)
        time.sleep(0.01)
    assert module.status.leader_id == LEADER
    module.tick(0.1)   # tick 0.1: the leader's sample of 0.1 was stamped in it, so it is held back
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    link = mav.MAVLink(None, srcSystem=FOLLOWER, srcComponent=1)
    frame = bytes(mav.MAVLink_global_position_int_message(200, 473977418, 85455940, 550000, 50000,
                                                          100, 0, 0, 9000).pack(link))
    sender.sendto(frame, ("127.0.0.1", port))
    try:
        done = threading.Event()
        worker = threading.Thread(target=lambda: (module.read_inputs(0.2), done.set()), daemon=True)
        worker.start()
        assert not done.wait(0.3), "the follower read its inputs without its leader's sample"
        assert vehicle.own.gpi is None, "the vehicle was read before the leader's sample came"
        assert lead.wait_sample(FOLLOWER, stamp_of(0.2), 0.05) == "timeout"
        lead.publish_own(b"", stamp_of(0.2))
        assert done.wait(2.0)
        assert lead.wait_sample(FOLLOWER, stamp_of(0.2), 2.0) == "got"
        got = [b for st, b in lead.take_samples(FOLLOWER, stamp_of(0.2)) if st == stamp_of(0.2)]
        assert got == [frame]
        assert vehicle.own.gpi is not None and vehicle.own.gpi.time_boot_ms == 200
    finally:
        sender.close()
        vehicle.close()


def test_the_vehicles_position_frames_go_on_as_received_newest_of_each_type() -> None:
    """VehicleLink.receive on a real UDP socket: of two datagrams, the newest GLOBAL_POSITION_INT
    and ATTITUDE of the vehicle (sysid 2) are taken by their headers, byte for byte; another
    system's frame and non-position messages are not; nothing is decoded until poll()."""
    import socket

    from pymavlink.dialects.v20 import common as mav

    from autopilot.vehicle import VehicleLink

    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    vehicle = VehicleLink(f"udpin:127.0.0.1:{port}", FOLLOWER)
    own, other = mav.MAVLink(None, srcSystem=FOLLOWER, srcComponent=1), mav.MAVLink(None, srcSystem=7, srcComponent=1)

    def gpi(link, ms: int) -> bytes:
        return bytes(mav.MAVLink_global_position_int_message(ms, 473977418, 85455940, 550000, 50000,
                                                             0, 0, 0, 0).pack(link))

    att = bytes(mav.MAVLink_attitude_message(100, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0).pack(own))
    hb = bytes(mav.MAVLink_heartbeat_message(mav.MAV_TYPE_AIRSHIP, mav.MAV_AUTOPILOT_PX4, 0, 0, 0, 3).pack(own))
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sender.sendto(gpi(own, 100) + att + hb, ("127.0.0.1", port))
        sender.sendto(gpi(own, 200) + gpi(other, 300), ("127.0.0.1", port))
        vehicle.receive()   # (loopback: a datagram is in the socket once sendto returned)
        assert vehicle.own.gpi is None and vehicle.heartbeat is None
        assert vehicle.take_position_frames() == gpi(own, 200) + att
        assert vehicle.poll() == 4
        assert vehicle.own.gpi.time_boot_ms == 200 and vehicle.heartbeat is not None
        assert vehicle.take_position_frames() == b""
    finally:
        sender.close()
        vehicle.close()
