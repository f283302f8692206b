"""What an `airship-sitl` process takes from its swarm when it runs in one: the shared wind field
(from the scenario's environment file, seeded identically in every process) and, for the
simulated obstacle sensor, the other airships' positions from their MAVLink frames on Zenoh."""

from __future__ import annotations

import struct
import threading
from pathlib import Path
from typing import Callable

import numpy as np

from airship_common.bus import STAMPLESS, SwarmBus
from airship_common.config import load_yaml_model
from airship_sitl.environment.config import WindConfig, build_environment
from airship_sitl.fc.geo import LocalFrame


def load_environment(path: str | Path, airship_id: int, tau_max: np.ndarray):
    """(WindField, BodyDisturbance) of this airship from an environment file (WindConfig keys)."""
    cfg = load_yaml_model(path, WindConfig)
    return build_environment(cfg, airship_id, tau_max)


_GPI_ID = 33
_GPI = struct.Struct("<IiiiihhhH")   # GLOBAL_POSITION_INT payload, MAVLink 2 field order


def newest_global_position(frames: bytes) -> tuple[int, float, float, float] | None:
    """(time_boot_ms, lat_deg, lon_deg, alt_m) of the last GLOBAL_POSITION_INT in a run of
    MAVLink 2 frames, read straight from the frame layout. The frames come from a formation
    module that already CRC-checked them on its vehicle link, and this runs for every other
    airship's every sample in every SITL process: a full pymavlink parse here made the swarm's
    cost grow with N^2 (benchmarks/README.md)."""
    out = None
    i, n = 0, len(frames)
    while i + 12 <= n:
        if frames[i] != 0xFD:
            i += 1
            continue
        length = frames[i + 1]
        signed = frames[i + 2] & 0x01
        msgid = frames[i + 7] | (frames[i + 8] << 8) | (frames[i + 9] << 16)
        end = i + 10 + length + 2 + (13 if signed else 0)
        if end > n:
            break
        if msgid == _GPI_ID:
            payload = frames[i + 10:i + 10 + length].ljust(_GPI.size, b"\0")
            t, lat, lon, alt = _GPI.unpack_from(payload)[:4]
            out = (t, lat * 1e-7, lon * 1e-7, alt * 1e-3)
        i = end
    return out


class OtherAirships:
    """Latest local-NED position of every other airship, from the swarm's position frames."""

    def __init__(self, bus: SwarmBus, own_id: int, frame: LocalFrame) -> None:
        self.own_id = own_id
        self.frame = frame
        self._lock = threading.Lock()
        self._raw: dict[int, list[tuple[int, tuple[int, float, float, float]]]] = {}
        self._ned: dict[int, tuple[int, tuple[float, float, float]]] = {}
        self._sub = bus.subscribe_all_mavlink_stamped(self._on_frames)

    def _on_frames(self, sysid: int, frames: bytes, stamp: int | None) -> None:
        if sysid == self.own_id:
            return
        g = newest_global_position(frames)
        if g is not None:
            with self._lock:
                hist = self._raw.setdefault(sysid, [])
                hist.append((STAMPLESS if stamp is None else stamp, g))
                del hist[:-4]

    def positions_ned(self) -> dict[int, tuple[float, float, float]]:
        """Newest local-NED position (m) of every other airship heard from."""
        return self.snapshot()()

    def snapshot(self, before_ms: int | None = None) -> Callable[[], dict[int, tuple[float, float, float]]]:
        """The newest samples as of now; the returned callable converts them to local NED (m)
        when called, so a caller that needs them only sometimes pays only then."""
        with self._lock:
            raw = {}
            for k, hist in self._raw.items():
                ok = [g for st, g in hist if before_ms is None or st < before_ms]
                if ok:
                    raw[k] = ok[-1]
        return lambda: self._to_ned(raw)

    def _to_ned(self, raw: dict[int, tuple[int, float, float, float]]) -> dict[int, tuple[float, float, float]]:
        out = {}
        for k, (t, lat, lon, alt) in raw.items():
            cached = self._ned.get(k)
            if cached is None or cached[0] != t:
                cached = self._ned[k] = (t, self.frame.to_ned(lat, lon, alt))
            out[k] = cached[1]
        return out

    def close(self) -> None:
        self._sub.close()
