"""Turns a formation can fly: the lead's fly-by radius and turn speed at a corner of its mission,
from the formation set, the airships' limits and the wind.

A formation turning rigidly with its lead (course rate omega = v / R about a centre R to the
inside of the lead's track) moves each airship's place at the speed omega rho_k, rho_k the
place's distance from the centre (docs/navigation.md section 6, eq. 15). In the lead's path frame
(x forward, y to the right) a place at (x_k, y_k) has, for a right turn (lam = +1, centre (0, R))
or a left one (lam = -1, centre (0, -R)),

    rho_k = sqrt(x_k^2 + (R - lam y_k)^2),     v_k = v rho_k / R.

The plan keeps every place within what its airship can fly:
- outer speed: v rho_max / R <= v_a_max - v_reserve - |w|, the ground speed an airship makes good
  in the worst direction of the wind w with v_reserve of airspeed left to correct errors (A);
- the turn's centre outside the formation: R >= inner_ratio * max_k(lam y_k), so no place turns
  about itself or backs up (B);
- the turn rate: v / R <= rate_share * r_max, the rest of the yaw-rate authority left to the
  feedback (C).
The radius is the smallest meeting A-C at the leg speed, capped by what the legs leave room for
(airship_common.navigation.corner_radius_fit); where the cap binds, the turn speed is lowered
until A and C hold. What B cannot meet is reported (TurnPlan.feasible False).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

from autopilot.formation import FormationMatrix


@dataclass(frozen=True)
class TurnLimits:
    """What the airships can fly (SI): v_a_max_mps the airspeed ceiling, v_reserve_mps the
    airspeed kept for corrections in the turn, r_max_radps the yaw-rate limit, rate_share the
    share of it a planned turn may use, inner_ratio the least R over the largest inside offset,
    wind_mps the wind's speed."""

    v_a_max_mps: float = 4.0
    v_reserve_mps: float = 0.3
    r_max_radps: float = math.radians(6.0)
    rate_share: float = 0.5
    inner_ratio: float = 1.25
    wind_mps: float = 0.0

    @property
    def v_place_max_mps(self) -> float:
        """The ground speed (m/s) a follower's place may ask for in the worst wind direction."""
        return self.v_a_max_mps - self.v_reserve_mps - self.wind_mps


@dataclass(frozen=True)
class TurnPlan:
    """radius_m (m) and speed_mps (m/s, the lead's ground speed on the arc); feasible: all of
    A-C hold; limit names what set the plan ("formation", "rate", "inner", "legs", "straight");
    v_place_mps: the fastest place's speed in the turn (m/s)."""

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
    """max_k rho_k / R (>= 1 with the lead at the origin, eq. 15)."""
    worst = radius_m
    for x, y in offsets:
        worst = max(worst, math.hypot(x, radius_m - lam * y))
    return worst / radius_m


def plan_turn(theta_rad: float, offsets: list[tuple[float, float]], v_leg_mps: float,
              limits: TurnLimits, radius_cap_m: float = math.inf) -> TurnPlan:
    """The fly-by radius and speed for a turn of theta_rad (positive right) flown by a formation
    whose places are `offsets` (formation_offsets) at leg speed v_leg_mps, no larger than
    radius_cap_m (module docstring)."""
    lam = 1 if theta_rad >= 0.0 else -1
    if abs(theta_rad) < 1e-3:
        return TurnPlan(math.inf, v_leg_mps, True, "straight", v_leg_mps)
    inside = max([lam * y for _, y in offsets] + [0.0])
    r_inner = limits.inner_ratio * inside
    v_place = limits.v_place_max_mps
    r_max_turn = limits.rate_share * limits.r_max_radps

    def ok(r: float, v: float) -> bool:
        return v / r <= r_max_turn * (1.0 + 1e-9) and v * _rho_ratio(offsets, r, lam) <= v_place * (1.0 + 1e-9)

    r_need = max(r_inner, v_leg_mps / r_max_turn, 1.0)
    if not ok(r_need, v_leg_mps):
        lo, hi = r_need, r_need
        while not ok(hi, v_leg_mps) and hi < 1e5:
            lo, hi = hi, 2.0 * hi
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if ok(mid, v_leg_mps) else (mid, hi)
        r_need = hi
    limit = "formation" if r_need > max(r_inner, v_leg_mps / r_max_turn) + 1e-6 else (
        "inner" if r_inner >= v_leg_mps / r_max_turn else "rate")
    radius = min(r_need, radius_cap_m)
    v = v_leg_mps
    if radius < r_need:
        limit = "legs"
        v = min(v_leg_mps, r_max_turn * radius, v_place / _rho_ratio(offsets, radius, lam))
        v = max(v, 0.0)
    feasible = radius >= r_inner - 1e-6 and v_place > 0.0
    return TurnPlan(radius, v, feasible, limit, v * _rho_ratio(offsets, radius, lam))
