"""What an `airship-sitl` process takes from its swarm when it runs in one: the shared wind field
(from the scenario's environment file, seeded identically in every process) and, for the
simulated obstacle sensor, the other airships' positions from their MAVLink frames on Zenoh."""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import common as mav

from airship_common.bus import SwarmBus
from airship_common.config import load_yaml_model
from airship_sitl.environment.config import WindConfig, build_environment
from airship_sitl.fc.geo import LocalFrame


def load_environment(path: str | Path, airship_id: int, tau_max: np.ndarray):
    """(WindField, BodyDisturbance) of this airship from an environment file (WindConfig keys)."""
    cfg = load_yaml_model(path, WindConfig)
    return build_environment(cfg, airship_id, tau_max)


class OtherAirships:
    """Latest local-NED position of every other airship, from the swarm's position frames."""

    def __init__(self, bus: SwarmBus, own_id: int, frame: LocalFrame) -> None:
        self.own_id = own_id
        self.frame = frame
        self._lock = threading.Lock()
        self._raw: dict[int, tuple[float, float, float]] = {}
        self._parsers: dict[int, mav.MAVLink] = {}
        self._sub = bus.subscribe_all_mavlink(self._on_frames)

    def _on_frames(self, sysid: int, frames: bytes) -> None:
        if sysid == self.own_id:
            return
        parser = self._parsers.get(sysid)
        if parser is None:
            parser = self._parsers[sysid] = mav.MAVLink(None)
            parser.robust_parsing = True
        for msg in parser.parse_buffer(frames) or []:
            if msg.get_type() == "GLOBAL_POSITION_INT":
                with self._lock:
                    self._raw[sysid] = (msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3)

    def positions_ned(self) -> dict[int, tuple[float, float, float]]:
        with self._lock:
            raw = dict(self._raw)
        return {k: self.frame.to_ned(*v) for k, v in raw.items()}

    def close(self) -> None:
        self._sub.close()
