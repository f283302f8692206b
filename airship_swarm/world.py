"""The swarm's world relay: every SITL's true position of a tick, handed to every SITL with the
next tick.

Each SITL acknowledges tick k with its true position at t_k (airship_common.sim_world truth
payload); the lockstep master hands the payloads to ``on_ack`` before the ack counts, and asks
``tick_payload`` for what goes with the "sitl" phase's tick k+1: the world of tick k. The SITLs'
obstacle sensors see the other airships in it, one message per SITL and tick with the tick it
needs anyway, instead of N-1 position samples each (N^2 in the swarm; benchmarks/README.md,
capacity).
"""

from __future__ import annotations

import logging
import threading

from airship_common.bus import stamp_of
from airship_common.sim_world import Geodetic, pack_world, unpack_truth

log = logging.getLogger(__name__)

STALE_TICKS = 20
"""A SITL whose newest truth is this many ticks older than the world's tick is left out (it
stopped, or left the run)."""


class WorldRelay:
    """Keeps the newest truth of every SITL; builds the world payload of each SITL tick."""

    def __init__(self, quantum_s: float, phase: str = "sitl", stale_ticks: int = STALE_TICKS) -> None:
        self.quantum_s = float(quantum_s)
        self.phase = phase
        self.stale_ticks = int(stale_ticks)
        self._lock = threading.Lock()
        self._latest: dict[int, tuple[int, Geodetic]] = {}
        self.malformed = 0

    def on_ack(self, name: str, k: int, payload: bytes) -> None:
        """A participant's ack payload of tick k (LockstepMaster ``on_ack_payload``)."""
        try:
            sysid, geo = unpack_truth(payload)
        except ValueError as exc:
            self.malformed += 1
            log.warning("%s: %s", name, exc)
            return
        with self._lock:
            self._latest[sysid] = (k, geo)

    def world(self, k: int) -> dict[int, Geodetic]:
        """Newest true position of every airship as of tick k (none older than stale_ticks)."""
        with self._lock:
            return {sysid: geo for sysid, (kt, geo) in self._latest.items()
                    if k - self.stale_ticks < kt <= k}

    def tick_payload(self, phase: str, k: int) -> bytes:
        """What goes with ``phase``'s tick k (LockstepMaster ``tick_payload``): for the SITLs the
        world of tick k-1, stamped with that tick."""
        if phase != self.phase:
            return b""
        return pack_world(stamp_of((k - 1) * self.quantum_s), self.world(k - 1))
