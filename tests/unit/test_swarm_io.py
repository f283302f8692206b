"""The simulator truth exchanged at the lockstep ticks: payload formats (airship_common.sim_world),
the launcher's world relay (airship_swarm.world) and a SITL's view of the other airships
(airship_sitl.swarm_io.OtherAirships)."""

from __future__ import annotations

import pytest

from airship_common.bus import stamp_of
from airship_common.sim_world import (TRUTH, WORLD_HEAD, pack_truth, pack_world, unpack_truth,
                                      unpack_world)
from airship_sitl.fc.geo import GeoPoint, LocalFrame
from airship_sitl.swarm_io import OtherAirships, truth_payload
from airship_swarm.world import WorldRelay

ORIGIN = GeoPoint(41.178, -8.596, 100.0)


def test_world_payload_round_trips_exactly_in_sysid_order() -> None:
    positions = {7: (41.1, -8.6, 120.25), 2: (41.2, -8.5, 99.0), 255: (-33.9, 151.2, 0.0)}
    payload = pack_world(12_300, positions)
    assert len(payload) == WORLD_HEAD.size + 3 * TRUTH.size
    stamp, got = unpack_world(payload)
    assert stamp == 12_300
    assert got == positions and list(got) == [2, 7, 255]
    assert unpack_world(pack_world(-5, {})) == (-5, {})
    assert unpack_truth(pack_truth(9, (1.5, 2.5, 3.5))) == (9, (1.5, 2.5, 3.5))


@pytest.mark.parametrize("payload", [b"", b"\x00" * 5, pack_world(1, {3: (1.0, 2.0, 3.0)})[:-1],
                                     pack_world(1, {3: (1.0, 2.0, 3.0)}) + b"\x00"])
def test_malformed_world_payload_is_an_error_that_says_so(payload: bytes) -> None:
    with pytest.raises(ValueError, match="malformed world payload"):
        unpack_world(payload)


def test_relay_hands_each_sitl_tick_the_world_of_the_tick_before() -> None:
    relay = WorldRelay(quantum_s=0.1, stale_ticks=3)
    frame = LocalFrame(ORIGIN)
    relay.on_ack("sitl-1", 4, truth_payload(1, frame.to_geodetic(0.0, 0.0, -10.0)))
    relay.on_ack("sitl-2", 4, truth_payload(2, frame.to_geodetic(100.0, 50.0, -20.0)))
    assert relay.tick_payload("autopilot", 5) == b""       # the modules get no world
    stamp, world = unpack_world(relay.tick_payload("sitl", 5))
    assert stamp == stamp_of(0.4) and set(world) == {1, 2}
    # Airship 2 stops acknowledging: after stale_ticks it is no longer in the world.
    for k in (5, 6):
        relay.on_ack("sitl-1", k, truth_payload(1, frame.to_geodetic(float(k), 0.0, -10.0)))
    assert set(unpack_world(relay.tick_payload("sitl", 7))[1]) == {1, 2}
    relay.on_ack("sitl-1", 7, truth_payload(1, frame.to_geodetic(7.0, 0.0, -10.0)))
    assert set(unpack_world(relay.tick_payload("sitl", 8))[1]) == {1}
    relay.on_ack("sitl-3", 7, b"\x00\x01")
    assert relay.malformed == 1 and set(relay.world(7)) == {1}


def test_other_airships_sees_the_newest_world_without_itself() -> None:
    frame = LocalFrame(ORIGIN)
    others = OtherAirships(1, frame)
    assert others.snapshot()() == {}

    def geo(n: float, e: float, d: float) -> tuple[float, float, float]:
        g = frame.to_geodetic(n, e, d)
        return g.lat_deg, g.lon_deg, g.alt_m

    w1 = pack_world(stamp_of(0.1), {1: geo(0.0, 0.0, -10.0), 2: geo(100.0, 50.0, -20.0)})
    others.offer(w1)
    at = others.snapshot()()
    assert set(at) == {2}, "its own position is not an other airship"
    assert at[2] == pytest.approx((100.0, 50.0, -20.0), abs=1e-6)
    held = others.snapshot()
    others.offer(pack_world(stamp_of(0.2), {1: geo(1.0, 0.0, -10.0), 2: geo(-30.0, 0.0, -20.0)}))
    assert others.snapshot()()[2] == pytest.approx((-30.0, 0.0, -20.0), abs=1e-6)
    assert held()[2] == pytest.approx((100.0, 50.0, -20.0), abs=1e-6), "a snapshot keeps its world"
    others.offer(b"\x01\x02")
    assert others.malformed == 1 and set(others.positions_ned()) == {2}
    others.offer(b"\x01\x02")                                # the same payload again: not re-read
    others.offer(b"")                                         # a tick without a world
    assert others.malformed == 1
