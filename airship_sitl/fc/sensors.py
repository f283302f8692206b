"""Simulated horizontal obstacle sensor, reported as OBSTACLE_DISTANCE.

The sensor sees vertical cylinders (world obstacles from the scenario, and the other airships,
modelled as cylinders of radius `airship_radius_m` and height 2 * radius around their centre)
in a horizontal plane at the airship's altitude. It reports 72 sectors of 5 degrees in the body
frame (MAV_FRAME_BODY_FRD, sector 0 centred on the nose, clockwise), each the exact range along
the sector's centre ray to the nearest cylinder wall, in cm; `max_distance + 1` means nothing
within range (MAVLink convention). A cylinder the airship is inside of reads as `min_distance`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Mapping, Sequence, Union

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mav

N_SECTORS = 72
INCREMENT_DEG = 360.0 / N_SECTORS


@dataclass(frozen=True)
class Cylinder:
    """Vertical cylinder: centre (n, e) m in local NED, radius m, vertical extent d_top..d_bottom
    (NED down, m; top is the more negative). Infinite extent by default."""

    n_m: float
    e_m: float
    radius_m: float
    d_top_m: float = -math.inf
    d_bottom_m: float = math.inf

    def __post_init__(self) -> None:
        if not (math.isfinite(self.n_m) and math.isfinite(self.e_m)):
            raise ValueError(f"obstacle centre ({self.n_m}, {self.e_m}) not finite")
        if not (math.isfinite(self.radius_m) and self.radius_m > 0):
            raise ValueError(f"obstacle radius {self.radius_m} must be > 0")
        if not self.d_top_m <= self.d_bottom_m:
            raise ValueError(f"obstacle d_top {self.d_top_m} > d_bottom {self.d_bottom_m}")


class ObstacleSensor:
    """Ray-casts the sector centre rays against cylinders."""

    def __init__(
        self,
        obstacles: Sequence[Cylinder] = (),
        *,
        range_m: float = 100.0,
        min_range_m: float = 0.2,
        airship_radius_m: float = 5.0,
    ) -> None:
        self.obstacles = tuple(obstacles)
        self.range_m = float(range_m)
        self.min_range_m = float(min_range_m)
        self.airship_radius_m = float(airship_radius_m)
        self._others: dict[int, tuple[float, float, float]] = {}
        self._others_src: Callable[[], Mapping[int, Sequence[float]]] | None = None
        ang = np.radians(np.arange(N_SECTORS) * INCREMENT_DEG)
        self._cos, self._sin = np.cos(ang), np.sin(ang)

    def set_other_airships(
        self, positions: Union[Mapping[int, Sequence[float]], Callable[[], Mapping[int, Sequence[float]]]]
    ) -> None:
        """Positions (id -> p_ned m) of the other airships; replaces the previous set. A callable
        is called (once) only when the sensor next looks: the positions of a swarm are read every
        tick but needed only at the sensor's rate."""
        if callable(positions):
            self._others_src = positions
            return
        self._others_src = None
        self._others = {int(k): (float(v[0]), float(v[1]), float(v[2])) for k, v in positions.items()}

    def _other_positions(self) -> dict[int, tuple[float, float, float]]:
        if self._others_src is not None:
            src, self._others_src = self._others_src, None
            self.set_other_airships(src())
        return self._others

    def ranges_m(self, p_ned: Sequence[float], yaw_rad: float) -> np.ndarray:
        """Range per body sector (m); inf = nothing within range_m."""
        out = np.full(N_SECTORS, np.inf)
        cw, sw = math.cos(yaw_rad), math.sin(yaw_rad)
        # world direction of each body sector ray
        dn = cw * self._cos - sw * self._sin
        de = sw * self._cos + cw * self._sin
        d_m = float(p_ned[2])
        cyl = [(c.n_m, c.e_m, c.radius_m) for c in self.obstacles if c.d_top_m <= d_m <= c.d_bottom_m]
        r = self.airship_radius_m
        cyl += [(p[0], p[1], r) for p in self._other_positions().values() if abs(p[2] - d_m) <= 2 * r]
        if not cyl:
            return out
        # all cylinders at once, row k = cylinder k: the same arithmetic per element as one by one
        c = np.array(cyl)
        on, oe, r2 = c[:, 0] - p_ned[0], c[:, 1] - p_ned[1], c[:, 2] ** 2
        dist2 = on * on + oe * oe
        inside = dist2 <= r2
        if inside.any():
            out[:] = self.min_range_m
            keep = ~inside
            on, oe, r2, dist2 = on[keep], oe[keep], r2[keep], dist2[keep]
        if on.size:
            b = dn[None, :] * on[:, None] + de[None, :] * oe[:, None]   # centre projected on each ray
            disc = b * b - (dist2 - r2)[:, None]
            hit = (disc >= 0) & (b > 0)
            t = np.where(hit, b - np.sqrt(np.maximum(disc, 0.0)), np.inf)
            out = np.minimum(out, t.min(axis=0))
        out[out > self.range_m] = np.inf
        return out

    def message(self, p_ned: Sequence[float], yaw_rad: float, time_usec: int):
        """OBSTACLE_DISTANCE for the current pose."""
        r = self.ranges_m(p_ned, yaw_rad)
        max_cm = int(self.range_m * 100)
        min_cm = int(self.min_range_m * 100)
        dist = [max_cm + 1 if not math.isfinite(v) else max(min_cm, min(max_cm, int(round(v * 100)))) for v in r]
        return mav.MAVLink_obstacle_distance_message(
            time_usec, mav.MAV_DISTANCE_SENSOR_LASER, dist, int(INCREMENT_DEG), min_cm, max_cm,
            INCREMENT_DEG, 0.0, mav.MAV_FRAME_BODY_FRD)
