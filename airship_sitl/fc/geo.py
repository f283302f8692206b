"""Local NED (m) <-> WGS-84 geodetic conversions about the scenario origin (airship_common.geodesy,
checked against pymap3d in tests/unit/test_geodesy.py)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from airship_common.geodesy import NedFrame


@dataclass(frozen=True)
class GeoPoint:
    """A WGS-84 point: latitude and longitude in degrees, altitude AMSL in metres."""

    lat_deg: float
    lon_deg: float
    alt_m: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.lat_deg) and -90.0 <= self.lat_deg <= 90.0):
            raise ValueError(f"latitude {self.lat_deg} deg outside [-90, 90]")
        if not (math.isfinite(self.lon_deg) and -180.0 <= self.lon_deg <= 180.0):
            raise ValueError(f"longitude {self.lon_deg} deg outside [-180, 180]")
        if not math.isfinite(self.alt_m):
            raise ValueError(f"altitude {self.alt_m} m is not finite")


class LocalFrame:
    """The local NED frame anchored at `origin` (its altitude is the NED z = 0 level)."""

    def __init__(self, origin: GeoPoint) -> None:
        self.origin = origin
        self._f = NedFrame(origin.lat_deg, origin.lon_deg, origin.alt_m)

    def to_geodetic(self, n_m: float, e_m: float, d_m: float) -> GeoPoint:
        """NED metres -> geodetic point."""
        return GeoPoint(*self._f.to_geodetic(n_m, e_m, d_m))

    def to_ned(self, lat_deg: float, lon_deg: float, alt_m: float) -> tuple[float, float, float]:
        """Geodetic point -> NED metres."""
        return self._f.to_ned(lat_deg, lon_deg, alt_m)
