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
