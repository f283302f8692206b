"""Turns a formation can fly: the lead's fly-by radius and turn speed at a corner of its mission,
from the formation set, the airships' limits and the wind.

A formation turning rigidly with its lead (course rate omega = v / R about a centre R to the
inside of the lead's track) moves each airship's place at the speed omega rho_k, rho_k the
place's distance from the centre (docs/navigation.md section 6, nav. 15). In the lead's path frame
(x forward, y to the right) a place at (x_k, y_k) has, for a right turn (lam = +1, centre (0, R))
or a left one (lam = -1, centre (0, -R)),

    rho_k = sqrt(x_k^2 + (R - lam y_k)^2),     v_k = v rho_k / R.

The plan keeps every place within what its airship can fly:
- speed: each place's v rho_k / R within the ground speed its airship makes good, with v_reserve
  of airspeed left to correct errors, in the directions the place moves through the turn in the
  wind w (nav. 16; without a wind vector, in its worst direction: v_a_max - v_reserve - |w|) (A);
- the turn's centre outside the formation: R >= inner_ratio * max_k(lam y_k), so no place turns
  about itself or backs up (B);
- the turn rate: v / R <= rate_share * r_max, the rest of the yaw-rate authority left to the
  feedback (C).
The radius is the smallest on which the lead can fly the best speed A and C allow on any radius
up to what the legs leave room for (airship_common.navigation.corner_radius_fit), the leg speed
at most, if that radius is no wider than WIDE_M; else the smallest within SPEED_SHARE of that
speed (not below WIDE_M): against the wind a slower turn rather than a circle. What B cannot
meet is reported (TurnPlan.feasible False).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Optional

from airship_common.navigation import ground_speed_band
from autopilot.formation import FormationMatrix


WIDE_M = 150.0
"""The widest fly-by radius (m) flown for the sake of full speed ..."""
SPEED_SHARE = 0.8
"""... beyond it, the smallest radius that allows this share of the best turn speed."""


@dataclass(frozen=True)
class TurnLimits:
    """What the airships can fly (SI): v_a_max_mps the airspeed ceiling, v_reserve_mps the
    airspeed kept for corrections in the turn (ControllerParams.v_reserve_mps: with 0.3 m/s the
    outer follower of a line abreast flew the turn at its ceiling, 10 % behind its place, on
    line_zigzag), r_max_radps the yaw-rate limit, rate_share the
    share of it a planned turn may use, inner_ratio the least R over the largest inside offset,
    wind_mps the wind's speed."""

    v_a_max_mps: float = 4.0
    v_reserve_mps: float = 0.6
    r_max_radps: float = math.radians(6.0)
    rate_share: float = 0.5
    inner_ratio: float = 1.25
    wind_mps: float = 0.0
    wind_ne_mps: Optional[tuple[float, float]] = None
    """The wind vector (m/s, north/east), when known: each place is checked in the directions it
    flies (plan_turn); wind_mps then only sets v_place_max_mps."""

    @property
    def v_place_max_mps(self) -> float:
        """The ground speed (m/s) a follower's place may ask for in the worst wind direction."""
        return self.v_a_max_mps - self.v_reserve_mps - self.wind_mps


@dataclass(frozen=True)
class TurnPlan:
    """radius_m (m) and speed_mps (m/s, the lead's ground speed on the arc); feasible: all of
    A-C hold; limit names what set the plan ("formation": the places' speeds, "rate", "inner",
    "speed": slowed below the leg speed, "legs": slowed and as wide as the legs allow,
    "straight"); v_place_mps: the fastest place's speed in the turn (m/s)."""

    radius_m: float
    speed_mps: float
    feasible: bool
    limit: str
    v_place_mps: float


def formation_offsets(matrices: Iterable[FormationMatrix]) -> list[tuple[float, float]]:
    """Every follower's place (x forward, y right, m) relative to the lead in the lead's path
    frame, composed down the leader chains (FormationMatrix validates that they end at the lead),
    for each matrix given: the places of a rigid formation, every airship on its leader's course."""
    out: list[tuple[float, float]] = []
    for m in matrices:
        for i in m.ids:
            x = y = 0.0
            for j in m.chain_to_lead(i):
                row = m.row(j)
                if row.is_lead:
                    break
                x -= row.l_d_m * math.cos(row.dgamma_d_rad)
                y += row.l_d_m * math.sin(row.dgamma_d_rad)
            if not m.row(i).is_lead:
                out.append((x, y))
    return out


def _rho_ratio(offsets: list[tuple[float, float]], radius_m: float, lam: int) -> float:
    """max_k rho_k / R (>= 1 with the lead at the origin, nav. 15)."""
    worst = radius_m
    for x, y in offsets:
        worst = max(worst, math.hypot(x, radius_m - lam * y))
    return worst / radius_m


def _speed_ratio(offsets: list[tuple[float, float]], radius_m: float, lam: int, theta_rad: float,
                 chi_in_rad: Optional[float], limits: TurnLimits, samples: int = 12) -> float:
    """max over the places and the turn of (place speed) / (the ground speed its airship can make
    good in the place's direction), for a lead speed of 1 m/s (nav. 16). Without the turn's
    course or a wind vector, the worst wind direction (v_place_max_mps)."""
    w = limits.wind_ne_mps
    if chi_in_rad is None or w is None:
        return _rho_ratio(offsets, radius_m, lam) / max(limits.v_place_max_mps, 1e-9)
    v_a = limits.v_a_max_mps - limits.v_reserve_mps
    worst = 0.0
    for x, y in offsets + [(0.0, 0.0)]:
        d_x, d_y = x, y - lam * radius_m          # from the turn's centre, lead frame
        omega = lam / radius_m                    # per m/s of lead speed
        v_x, v_y = -omega * d_y, omega * d_x
        speed = math.hypot(v_x, v_y)
        alpha = math.atan2(v_y, v_x)
        for k in range(samples + 1):
            chi = chi_in_rad + alpha + lam * abs(theta_rad) * k / samples
            _lo, hi = ground_speed_band(chi, w[0], w[1], 0.0, v_a)
            worst = max(worst, speed / max(hi, 1e-9))
    return worst


def plan_turn(theta_rad: float, offsets: list[tuple[float, float]], v_leg_mps: float,
              limits: TurnLimits, radius_cap_m: float = math.inf,
              chi_in_rad: Optional[float] = None) -> TurnPlan:
    """The fly-by radius and speed for a turn of theta_rad (positive right) from the course
    chi_in_rad flown by a formation whose places are `offsets` (formation_offsets) at leg speed
    v_leg_mps, no larger than radius_cap_m (module docstring). With chi_in_rad and the wind
    vector in `limits`, each place's speed is checked against what its airship makes good in the
    directions it flies through the turn (nav. 16); otherwise against the worst direction."""
    lam = 1 if theta_rad >= 0.0 else -1
    if abs(theta_rad) < 1e-3:
        return TurnPlan(math.inf, v_leg_mps, True, "straight", v_leg_mps)
    inside = max([lam * y for _, y in offsets] + [0.0])
    r_inner = limits.inner_ratio * inside
    r_max_turn = limits.rate_share * limits.r_max_radps

    def ratio(r: float) -> float:
        return _speed_ratio(offsets, r, lam, theta_rad, chi_in_rad, limits)

    def v_max(r: float) -> float:
        """The fastest the lead may fly a turn of radius r."""
        return max(0.0, min(v_leg_mps, r_max_turn * r, 1.0 / max(ratio(r), 1e-9)))

    r_lo = max(r_inner, 1.0)
    r_hi = max(radius_cap_m if math.isfinite(radius_cap_m) else 1e4, r_lo)
    v_best = v_max(r_hi)

    def smallest(share: float) -> float:
        r = r_lo
        while r < r_hi:
            if v_max(r) >= share * v_best:
                return r
            r *= 1.02
        return r_hi

    # Full speed where a radius up to WIDE_M gives it; else the smallest radius within
    # SPEED_SHARE of the best speed: a slower turn rather than a circle for the last few cm/s.
    radius = smallest(0.999)
    if radius > WIDE_M:
        radius = max(smallest(SPEED_SHARE), min(WIDE_M, r_hi))
    v = v_max(radius)
    if v >= v_leg_mps - 1e-9:
        limit = "rate" if v_leg_mps / radius >= r_max_turn * (1.0 - 1e-6) else (
            "inner" if radius <= r_lo * 1.0001 else "formation")
    else:
        limit = "legs" if radius >= r_hi * 0.9999 else "speed"
    feasible = radius >= r_inner - 1e-6 and v > 0.0
    return TurnPlan(radius, v, feasible, limit, v * _rho_ratio(offsets, radius, lam))


def formation_reach(offsets: list[tuple[float, float]], hull_m: float) -> tuple[float, float]:
    """(left, right) (m): how far the formation's places reach to the lead's left and right
    beyond its centre, each widened by a hull half-width hull_m (0 on a side with no place)."""
    left = max([-y + hull_m for _, y in offsets if y < 0.0] + [0.0])
    right = max([y + hull_m for _, y in offsets if y > 0.0] + [0.0])
    return left, right
