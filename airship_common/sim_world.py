"""The simulator's ground truth exchanged at the lockstep ticks (simulator internal, not MAVLink).

Each SITL acknowledges tick k with its true position at t_k (``pack_truth``); the launcher's
world relay (airship_swarm.world) gathers them and sends every SITL, with its tick k+1, the world
of tick k (``pack_world``): what the simulated sensors see of the other airships. Geodetic
WGS-84, altitude AMSL, so processes with different local frames agree.
"""

from __future__ import annotations

import struct

Geodetic = tuple[float, float, float]
"""(latitude deg, longitude deg, altitude AMSL m)."""

TRUTH = struct.Struct("<Bddd")
"""One airship's truth: sysid, latitude (deg), longitude (deg), altitude AMSL (m)."""
WORLD_HEAD = struct.Struct("<qH")
"""World head: tick stamp (sim ms, airship_common.bus.stamp_of), count; then count x TRUTH."""


def pack_truth(sysid: int, geo: Geodetic) -> bytes:
    """A SITL's truth payload."""
    return TRUTH.pack(sysid, *geo)


def unpack_truth(payload: bytes) -> tuple[int, Geodetic]:
    """(sysid, geodetic) of a truth payload; ValueError if it is malformed."""
    try:
        sysid, lat, lon, alt = TRUTH.unpack(payload)
    except struct.error as exc:
        raise ValueError(f"malformed truth payload ({len(payload)} bytes): {exc}") from None
    return sysid, (lat, lon, alt)


def pack_world(stamp_ms: int, positions: dict[int, Geodetic]) -> bytes:
    """World payload of ``{sysid: geodetic}`` at tick ``stamp_ms``, in sysid order."""
    parts = [WORLD_HEAD.pack(int(stamp_ms), len(positions))]
    parts += [TRUTH.pack(sysid, *positions[sysid]) for sysid in sorted(positions)]
    return b"".join(parts)


def unpack_world(payload: bytes) -> tuple[int, dict[int, Geodetic]]:
    """(stamp_ms, {sysid: geodetic}) of a world payload; ValueError if it is malformed."""
    try:
        stamp, n = WORLD_HEAD.unpack_from(payload)
    except struct.error as exc:
        raise ValueError(f"malformed world payload: {exc}") from None
    if len(payload) != WORLD_HEAD.size + n * TRUTH.size:
        raise ValueError(f"malformed world payload: {len(payload)} bytes for {n} airships")
    return stamp, {sysid: (lat, lon, alt)
                   for sysid, lat, lon, alt in TRUTH.iter_unpack(payload[WORLD_HEAD.size:])}
