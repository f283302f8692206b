"""WGS-84 geodetic <-> local NED about an origin, exact (via ECEF), in scalar math.

pymap3d gives the same results (the tests compare to 1e-9 deg and 1 mm) but costs about 1 ms a
conversion on scalars through numpy; the flight controller converts its position for telemetry
at every stream tick of every airship, which made geodesy the largest single cost of a SITL
process. Both directions here cost a few microseconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

A_M = 6378137.0                      # WGS-84 semi-major axis
F = 1.0 / 298.257223563              # flattening
E2 = F * (2.0 - F)                   # first eccentricity squared


def geodetic_to_ecef(lat_deg: float, lon_deg: float, alt_m: float) -> tuple[float, float, float]:
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)
    s, c = math.sin(lat), math.cos(lat)
    N = A_M / math.sqrt(1.0 - E2 * s * s)
    return ((N + alt_m) * c * math.cos(lon), (N + alt_m) * c * math.sin(lon), (N * (1.0 - E2) + alt_m) * s)


def ecef_to_geodetic(x: float, y: float, z: float) -> tuple[float, float, float]:
    """Fixed-point iteration on the latitude; converged to < 1e-12 rad near the surface."""
    lon = math.atan2(y, x)
    p = math.hypot(x, y)
    lat = math.atan2(z, p * (1.0 - E2))
    h = 0.0
    for _ in range(5):
        s = math.sin(lat)
        N = A_M / math.sqrt(1.0 - E2 * s * s)
        h = p / math.cos(lat) - N
        lat_new = math.atan2(z, p * (1.0 - E2 * N / (N + h)))
        if abs(lat_new - lat) < 1e-14:
            lat = lat_new
            break
        lat = lat_new
    s = math.sin(lat)
    N = A_M / math.sqrt(1.0 - E2 * s * s)
    h = p / math.cos(lat) - N
    return math.degrees(lat), math.degrees(lon), h


@dataclass(frozen=True)
class NedFrame:
    """Local NED frame anchored at (lat0_deg, lon0_deg, alt0_m AMSL)."""

    lat0_deg: float
    lon0_deg: float
    alt0_m: float

    def __post_init__(self) -> None:
        lat, lon = math.radians(self.lat0_deg), math.radians(self.lon0_deg)
        sl, cl, so, co = math.sin(lat), math.cos(lat), math.sin(lon), math.cos(lon)
        # Rows: north, east, down unit vectors in ECEF.
        object.__setattr__(self, "_R", ((-sl * co, -sl * so, cl), (-so, co, 0.0), (-cl * co, -cl * so, -sl)))
        object.__setattr__(self, "_o", geodetic_to_ecef(self.lat0_deg, self.lon0_deg, self.alt0_m))

    def to_ned(self, lat_deg: float, lon_deg: float, alt_m: float) -> tuple[float, float, float]:
        x, y, z = geodetic_to_ecef(lat_deg, lon_deg, alt_m)
        ox, oy, oz = self._o  # type: ignore[attr-defined]
        dx, dy, dz = x - ox, y - oy, z - oz
        R = self._R  # type: ignore[attr-defined]
        return (R[0][0] * dx + R[0][1] * dy + R[0][2] * dz,
                R[1][0] * dx + R[1][1] * dy + R[1][2] * dz,
                R[2][0] * dx + R[2][1] * dy + R[2][2] * dz)

    def to_geodetic(self, n_m: float, e_m: float, d_m: float) -> tuple[float, float, float]:
        R = self._R  # type: ignore[attr-defined]
        ox, oy, oz = self._o  # type: ignore[attr-defined]
        x = ox + R[0][0] * n_m + R[1][0] * e_m + R[2][0] * d_m
        y = oy + R[0][1] * n_m + R[1][1] * e_m + R[2][1] * d_m
        z = oz + R[0][2] * n_m + R[1][2] * e_m + R[2][2] * d_m
        return ecef_to_geodetic(x, y, z)
