"""Mean wind: the MIL-F-8785C logarithmic shear profile, and calm air.

Two laws (docs/environment.md, "Mean wind"):

* ``"mil"`` -- MIL-F-8785C / MathWorks "Wind Shear Model", written consistently in SI::

      u_w(h) = W20 * ln(h / z0) / ln(6.096 / z0)                                   (MIL-F-8785C)
      z0 = 0.04572 m (0.15 ft, Category C) or 0.6096 m (2.0 ft, other phases)
      h clamped to [0.914, 304.8] m (3 ft .. 1000 ft)

  W20 is the wind measured at 20 ft = 6.096 m, so u_w(6.096 m) = W20 exactly.

* ``"paper_eq14"`` -- Bicho et al. eq. (14) exactly as printed::

      u_w(z) = W6 * ln(z / z0) / ln(20 / z0),   1 <= z <= 300 m                     (paper eq. 14)
      z0 = 0.0045 m (Category C) or 0.18 m (other)

  The printed form takes the 20 of "20 ft" as metres and the z0 values match neither 0.15 ft nor
  2.0 ft, so at the measurement height 6 m it returns only about 0.86 W6. It exists to reproduce
  the paper, not as a wind model.

Altitude h is above ground: h = origin_agl_m + h_up, with h_up = -p_ned[2] the altitude above the
scenario origin. Direction ``from_deg`` is where the wind comes FROM, clockwise from north, so the
air moves toward ``-[cos psi_w, sin psi_w, 0]`` in NED (airship_model.md section 1).
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np

FT_M = 0.3048
MIL_H_REF_M = 20.0 * FT_M  # 6.096 m, the height at which W20 is measured
MIL_H_MIN_M = 3.0 * FT_M  # 0.9144 m
MIL_H_MAX_M = 1000.0 * FT_M  # 304.8 m
MIL_Z0_M = {"C": 0.15 * FT_M, "other": 2.0 * FT_M}  # 0.04572 m, 0.6096 m
PAPER_H_REF_M = 20.0  # the printed ln(20/z0), read in metres
PAPER_H_MIN_M = 1.0
PAPER_H_MAX_M = 300.0
PAPER_Z0_M = {"C": 0.0045, "other": 0.18}

ShearLaw = Literal["mil", "paper_eq14"]
Z0Category = Literal["C", "other"]


def shear_constants(law: ShearLaw) -> tuple[float, float, float]:
    """(h_ref_m, h_min_m, h_max_m) of a shear law."""
    if law == "mil":
        return MIL_H_REF_M, MIL_H_MIN_M, MIL_H_MAX_M
    if law == "paper_eq14":
        return PAPER_H_REF_M, PAPER_H_MIN_M, PAPER_H_MAX_M
    raise ValueError(f"unknown shear law {law!r} (expected 'mil' or 'paper_eq14')")


def default_z0_m(law: ShearLaw, category: Z0Category) -> float:
    """Surface roughness length z0 (m) of a law for a flight-phase category ('C' or 'other')."""
    table = MIL_Z0_M if law == "mil" else PAPER_Z0_M
    if category not in table:
        raise ValueError(f"unknown z0 category {category!r} (expected 'C' or 'other')")
    return table[category]


def shear_speed_mps(h_agl_m, W20_mps: float, z0_m: float, law: ShearLaw = "mil"):
    """Mean wind speed u_w (m/s) at height h_agl_m above ground (m, scalar or array).

    MIL-F-8785C log law in SI form (law="mil") or the paper's printed eq. (14)
    (law="paper_eq14"); h is clamped to the law's validity range. W20_mps is the wind at the
    law's reference height (6.096 m for "mil"; the paper calls it W6 and divides by ln(20/z0)).
    """
    h_ref, h_min, h_max = shear_constants(law)
    h = np.clip(np.asarray(h_agl_m, dtype=float), h_min, h_max)
    u = W20_mps * np.log(h / z0_m) / math.log(h_ref / z0_m)
    return float(u) if u.ndim == 0 else u


def wind_axes_ned(from_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors (NED) of the wind's along axis (toward where it blows) and cross axis.

    The cross axis is the along axis turned 90 deg clockwise seen from above (to the right of the
    flow); with the down axis they form a right-handed triad (along, cross, down).
    """
    psi = math.radians(from_deg)
    along = np.array([-math.cos(psi), -math.sin(psi), 0.0])
    cross = np.array([-along[1], along[0], 0.0])
    return along, cross


class CalmAir:
    """No wind anywhere (indoor flights, tests)."""

    def wind_ned(self, p_ned_m: np.ndarray, t_s: float) -> np.ndarray:
        """(3,) zeros, m/s."""
        return np.zeros(3)


class ShearWind:
    """Steady, horizontally uniform mean wind whose speed follows a log shear law in height.

    wind_ned(p) = -u_w(h) [cos psi_w, sin psi_w, 0] with h = origin_agl_m - p_ned[2].
    """

    def __init__(
        self,
        W20_mps: float,
        from_deg: float,
        *,
        z0_m: float | None = None,
        category: Z0Category = "C",
        law: ShearLaw = "mil",
        origin_agl_m: float = 0.0,
    ) -> None:
        """W20_mps: wind at the law's reference height (m/s, >= 0); from_deg: direction the
        wind comes from, clockwise from north (deg); z0_m: roughness length (m), default from
        `category`; origin_agl_m: height of the scenario origin above ground (m)."""
        if not (W20_mps >= 0.0 and math.isfinite(W20_mps)):
            raise ValueError(f"W20_mps must be finite and >= 0, got {W20_mps}")
        self.law: ShearLaw = law
        self.h_ref_m, self.h_min_m, self.h_max_m = shear_constants(law)
        self.z0_m = float(z0_m) if z0_m is not None else default_z0_m(law, category)
        if not 0.0 < self.z0_m < self.h_min_m:
            raise ValueError(
                f"z0_m must lie in (0, {self.h_min_m}) m for law {law!r}, got {self.z0_m}"
            )
        self.W20_mps = float(W20_mps)
        self.from_deg = float(from_deg)
        self.origin_agl_m = float(origin_agl_m)
        self.e_along_ned, self.e_cross_ned = wind_axes_ned(self.from_deg)
        self._gain = self.W20_mps / math.log(self.h_ref_m / self.z0_m)
        self._ex, self._ey = float(self.e_along_ned[0]), float(self.e_along_ned[1])

    def speed_mps(self, h_agl_m: float) -> float:
        """Mean wind speed u_w (m/s) at height h_agl_m above ground (m)."""
        h = min(max(h_agl_m, self.h_min_m), self.h_max_m)
        return self._gain * math.log(h / self.z0_m)

    def wind_ned(self, p_ned_m: np.ndarray, t_s: float) -> np.ndarray:
        """(3,) mean air velocity (NED, m/s) at p_ned_m; independent of t_s."""
        h = min(max(self.origin_agl_m - float(p_ned_m[2]), self.h_min_m), self.h_max_m)
        u = self._gain * math.log(h / self.z0_m)
        return np.array((u * self._ex, u * self._ey, 0.0))
