"""What an `airship-sitl` process takes from its swarm when it runs in one: the shared wind field
(from the scenario's environment file, seeded identically in every process) and, for the
simulated obstacle sensor, the other airships' true positions (the world that comes with each
lockstep tick); what it gives its swarm: its own true position with each ack (`truth_payload`)."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Callable

import numpy as np

from airship_common.sim_world import Geodetic, pack_truth, unpack_world
from airship_common.config import load_yaml_model
from airship_sitl.environment.config import WindConfig, build_environment
from airship_sitl.fc.geo import GeoPoint, LocalFrame

log = logging.getLogger(__name__)


def load_environment(path: str | Path, airship_id: int, tau_max: np.ndarray):
    """(WindField, BodyDisturbance) of this airship from an environment file (WindConfig keys)."""
    cfg = load_yaml_model(path, WindConfig)
    return build_environment(cfg, airship_id, tau_max)


class OtherAirships:
    """Local-NED positions of the other airships, from the world payloads that come with the
    lockstep ticks (airship_common.sim_world; gathered by the launcher's airship_swarm.world
    relay from every SITL's ack). Outside a lockstep swarm no other airship is seen."""

    def __init__(self, own_id: int, frame: LocalFrame) -> None:
        self.own_id = own_id
        self.frame = frame
        self._payload: bytes | None = None
        self._world: tuple[int, dict[int, Geodetic]] | None = None
        self._ned: dict[int, tuple[int, tuple[float, float, float]]] = {}
        self.malformed = 0

    def offer(self, payload: bytes) -> None:
        """The world payload that came with the current tick (empty: none did; the same object
        again, as while the clock is held: nothing new)."""
        if not payload or payload is self._payload:
            return
        self._payload = payload
        try:
            stamp, positions = unpack_world(payload)
        except ValueError as exc:
            self.malformed += 1
            log.warning("ignoring the tick's world: %s", exc)
            return
        positions.pop(self.own_id, None)
        self._world = (stamp, positions)

    def positions_ned(self) -> dict[int, tuple[float, float, float]]:
        """Local-NED position (m) of every other airship in the newest world."""
        return self.snapshot()()

    def snapshot(self) -> Callable[[], dict[int, tuple[float, float, float]]]:
        """The newest world (in lockstep the one of the tick before, which came with this tick);
        the returned callable converts it to local NED (m) when called, so a caller that needs
        it only sometimes pays only then."""
        if self._world is None:
            return dict
        stamp, positions = self._world
        return lambda: self._to_ned(stamp, positions)

    def _to_ned(self, stamp: int, positions: dict[int, Geodetic]) -> dict[int, tuple[float, float, float]]:
        out = {}
        for k, geo in positions.items():
            cached = self._ned.get(k)
            if cached is None or cached[0] != stamp:
                cached = self._ned[k] = (stamp, self.frame.to_ned(*geo))
            out[k] = cached[1]
        return out


def truth_payload(sysid: int, geo: GeoPoint) -> bytes:
    """This SITL's true position for its ack (the world relay's input)."""
    return pack_truth(sysid, (geo.lat_deg, geo.lon_deg, geo.alt_m))
