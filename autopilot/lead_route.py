"""The lead's mission flown over ground: legs between its waypoints, fly-by turns sized for the
formation, the speed planned for them, and the hold at the end.

The vehicle sequences the mission (MISSION_CURRENT); the lead's formation module asks
`LeadNavigator.command` each tick what to fly toward the current waypoint:

- a `Target` for the attractor dynamics whose course is the path follower's
  (airship_common.navigation: the leg from the previous waypoint, or from where the lead set out,
  with the fly-by arcs at both its ends), and whose speed is the leg's, lowered ahead of a turn
  to the turn's planned speed (autopilot.turn_plan) over `ramp_m`;
- or, once the lead has come within `hold_radius_m` of its stop point along the last leg (the
  last waypoint, the lead row's stop distance short of it along the leg), or past it, a hold
  point: the module then has the vehicle hold it against the wind.

A corner's turn is planned while the lead flies the leg toward it, with the formations active at
the corner (the one flown and the one a formation switch right after the waypoint brings), the
wind estimate and the leg speeds; from `ramp_m` before its arc it stays fixed until the corner
is passed, so the arc the lead is on does not move under it. docs/navigation.md section 6.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Optional

from airship_common.navigation import PathGains, Route, corner_radius_fit, wrap_pi
from autopilot.formation import FormationMatrix
from autopilot.states import Target
from autopilot.turn_plan import TurnLimits, TurnPlan, formation_offsets, plan_turn


@dataclass(frozen=True)
class RoutePoint:
    """A nav waypoint of the lead's mission: seq (mission sequence number), p_ned_m (m),
    speed_mps (the mission's speed from a DO_CHANGE_SPEED before it, None = cruise) and
    formation_after (the formation index a switch item right after it selects, None = no switch)."""

    seq: int
    p_ned_m: tuple[float, float, float]
    speed_mps: Optional[float] = None
    formation_after: Optional[int] = None


@dataclass(frozen=True)
class Hold:
    """Hold this point (m, NED) against the wind: the lead has arrived."""

    p_ned_m: tuple[float, float, float]


@dataclass
class LeadNavigator:
    """See the module docstring. points: the mission's nav waypoints in order; stop_m: the lead
    row's stop distance; gains: the path follower's; limits: the turn planner's."""

    points: tuple[RoutePoint, ...]
    stop_m: float
    gains: PathGains = field(default_factory=PathGains)
    limits: TurnLimits = field(default_factory=TurnLimits)
    ramp_m: float = 60.0
    hold_radius_m: float = 3.0
    corner_share: float = 0.5
    _start_ne: Optional[tuple[float, float]] = field(default=None, init=False)
    _plans: dict[int, TurnPlan] = field(default_factory=dict, init=False)
    _holding: Optional[Hold] = field(default=None, init=False)
    _k: Optional[int] = field(default=None, init=False)
    _frozen: bool = field(default=False, init=False)
    track_course_rad: Optional[float] = field(default=None, init=False)
    """The track's course (rad) where the lead is (the path's tangent), after `command`; the
    formation's frame, which the lead's module passes down the leader chain."""
    track_rate_radps: float = field(default=0.0, init=False)
    """Its rate (rad/s) along the path at the lead's ground speed."""

    def route(self) -> Optional[Route]:
        """The route (start + waypoints, planned radii), None before the lead set out."""
        if self._start_ne is None:
            return None
        pts = (self._start_ne,) + tuple((p.p_ned_m[0], p.p_ned_m[1]) for p in self.points)
        radii = [0.0] * len(pts)
        for k, plan in self._plans.items():
            radii[k] = plan.radius_m if math.isfinite(plan.radius_m) else 0.0
        return Route(pts, tuple(radii))

    @property
    def holding(self) -> bool:
        """The lead holds its stop point (it arrived)."""
        return self._holding is not None

    def plan(self, k: int) -> Optional[TurnPlan]:
        """The turn planned at route point k (1 = the first waypoint), if any."""
        return self._plans.get(k)

    def command(self, seq: int, p_ned_m: Sequence[float], v_g_mps: float,
                leg_speed: Callable[[float], float], active: FormationMatrix,
                formations: Sequence[FormationMatrix],
                wind_ne_mps: Optional[tuple[float, float]]) -> Optional[Target | Hold]:
        """What to fly toward mission item seq (the vehicle's current item) from p_ned_m at
        ground speed v_g_mps; leg_speed(chi): the ground speed (m/s) the lead flies on a leg of
        course chi (its cruise, lowered where the wind leaves too little airspeed);
        active/formations: the formation flown and the uploaded set; wind_ne_mps: the wind
        estimate (m/s, north/east). None when seq is beyond the route (after the last waypoint:
        the hold, if the lead arrived)."""
        ahead = [i for i, p in enumerate(self.points) if p.seq >= seq]
        if not ahead:
            return self._holding
        k = ahead[0] + 1                        # route index of the current waypoint
        if self._start_ne is None:
            self._start_ne = (float(p_ned_m[0]), float(p_ned_m[1]))
        if self._k != k:
            self._k = k
            self._holding = None
            self._frozen = False
        if self._holding is not None:
            return self._holding
        if not self._frozen:
            self._plans.pop(k, None)
            self._plan_corner(k, leg_speed, active, formations, wind_ne_mps)
        route = self.route()
        assert route is not None
        leg = route.leg(k)
        last = k == len(route.points_ne) - 1
        cmd = route.command(k, p_ned_m, v_g_mps, self.gains)
        self.track_course_rad = cmd.path_course_rad
        self.track_rate_radps = cmd.chi_dot_radps
        wp = self.points[k - 1]
        v_leg = leg_speed(leg.course_rad)
        speed = v_leg if wp.speed_mps is None else min(v_leg, wp.speed_mps)
        s, _ = leg.along_cross(p_ned_m)
        before = self._plans.get(k - 1)
        corner_in = route.corner(k - 1)
        if before is not None and corner_in is not None and s < corner_in.lead_in_m:
            speed = min(speed, before.speed_mps)
        after = self._plans.get(k)
        corner_out = route.corner(k)
        if after is not None and corner_out is not None:
            to_arc = leg.length_m - corner_out.lead_in_m - s
            # Fixed from the ramp on: the arc the lead is about to fly does not move under it.
            self._frozen = self._frozen or to_arc <= self.ramp_m
            ramp = after.speed_mps + max(0.0, to_arc) / self.ramp_m * max(0.0, speed - after.speed_mps)
            speed = min(speed, ramp)
        if last and s >= leg.length_m - self.stop_m - self.hold_radius_m:
            # At (or past) the stop point: hold it; the speed law, which slows with the distance
            # to the waypoint, would speed up again past it.
            self._holding = Hold(self._stop_point(leg.course_rad, wp.p_ned_m))
            return self._holding
        return Target(wp.p_ned_m, final=last, speed_mps=speed, course_rad=cmd.chi_rad,
                      course_rate_radps=cmd.chi_dot_radps)

    def _stop_point(self, chi_rad: float, p_ned_m: tuple[float, float, float]
                    ) -> tuple[float, float, float]:
        return (p_ned_m[0] - self.stop_m * math.cos(chi_rad),
                p_ned_m[1] - self.stop_m * math.sin(chi_rad), p_ned_m[2])

    def _plan_corner(self, k: int, leg_speed: Callable[[float], float], active: FormationMatrix,
                     formations: Sequence[FormationMatrix],
                     wind_ne_mps: Optional[tuple[float, float]]) -> None:
        """Plan the turn at route point k (the current waypoint) unless it is the last."""
        route = self.route()
        assert route is not None
        if not 1 <= k < len(route.points_ne) - 1 or k in self._plans:
            return
        leg_in, leg_out = route.leg(k), route.leg(k + 1)
        theta = wrap_pi(leg_out.course_rad - leg_in.course_rad)
        after = self.points[k - 1].formation_after
        mats = [active] + ([formations[after]] if after is not None and 0 <= after < len(formations) else [])
        w = wind_ne_mps or (0.0, 0.0)
        limits = TurnLimits(self.limits.v_a_max_mps, self.limits.v_reserve_mps,
                            self.limits.r_max_radps, self.limits.rate_share, self.limits.inner_ratio,
                            math.hypot(w[0], w[1]), w)
        cap = corner_radius_fit(theta, math.inf, leg_in.length_m, leg_out.length_m, self.corner_share)
        v_leg = min(leg_speed(leg_in.course_rad), leg_speed(leg_out.course_rad))
        for m in (self.points[k - 1].speed_mps, self.points[k].speed_mps):
            if m is not None:
                v_leg = min(v_leg, m)
        self._plans[k] = plan_turn(theta, formation_offsets(mats), v_leg, limits, cap,
                                   leg_in.course_rad)


def route_points(items: dict[int, object], nav_commands: set[int], to_ned: Callable,
                 change_speed: int, formation_switch: int) -> tuple[RoutePoint, ...]:
    """The nav waypoints of a downloaded mission (seq -> MISSION_ITEM_INT) in order, as
    RoutePoints; `to_ned(item)` gives an item's position (m, NED) or None when it has none."""
    out: list[RoutePoint] = []
    speed: Optional[float] = None
    for seq in sorted(items):
        it = items[seq]
        if it.command == change_speed and it.param2 > 0:
            speed = float(it.param2)
        elif it.command == formation_switch and out:
            last = out[-1]
            out[-1] = RoutePoint(last.seq, last.p_ned_m, last.speed_mps, int(round(it.param1)))
        elif it.command in nav_commands:
            p = to_ned(it)
            if p is not None:
                out.append(RoutePoint(seq, p, speed))
    return tuple(out)
