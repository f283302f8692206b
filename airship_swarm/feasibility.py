"""Can the scenario's formation fly its mission in its wind? Checked when the scenario is read.

With the scenario's mean wind at formation altitude (its shear law; turbulence aside), the lead's
limits (its model's u_max_mps) and its controller parameters (v_reserve_mps: the airspeed the
lead keeps for its followers), each leg and each corner of the lead's mission is flown on paper
as the lead's module flies it (autopilot.lead_route, autopilot.turn_plan):

- a leg the wind leaves the lead less than MIN_GROUND_MPS over ground is refused (the formation
  cannot make it good); one on which the lead flies slower than its cruise, to keep the reserve,
  is a warning with the numbers;
- a corner whose turn no radius lets the formation fly within its airships' limits is refused;
  one the legs leave too little room for (flown slower than MIN_TURN_SHARE of the leg speed) is a
  warning;
- a mission that at these speeds needs more than the run's success.max_sim_duration_s is a
  warning.

Each finding names its key (mission.items[n], wind, success.max_sim_duration_s).
docs/scenarios.md, "Feasibility".
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mav

from airship_common.mavlink_ids import MAV_CMD_FORMATION_SWITCH
from airship_common.navigation import Leg, corner_radius_fit, ground_speed_band, wrap_pi
from airship_sitl.environment.shear import ShearWind
from autopilot.turn_plan import TurnLimits, formation_offsets, plan_turn

MIN_GROUND_MPS = 0.5
"""Least ground speed (m/s) on a leg the lead must be able to make good."""
MIN_TURN_SHARE = 0.5
"""A corner flown slower than this share of the leg speed is warned about."""


@dataclass(frozen=True)
class Finding:
    """One result: loc (key path), message, error (True: the scenario is refused)."""

    loc: tuple
    message: str
    error: bool = False


def wind_at_formation(scenario) -> tuple[float, float]:
    """The mean wind (m/s, north/east) at the formation's altitude."""
    w = scenario.wind
    shear = ShearWind(w.W20_mps, w.from_deg, z0_m=w.z0_m, category=w.z0_category, law=w.shear_law,
                      origin_agl_m=scenario.origin.agl_m)
    h = scenario.formation_altitude_agl_m - scenario.origin.agl_m
    v = shear.wind_ned((0.0, 0.0, -h), 0.0)
    return float(v[0]), float(v[1])


def check(scenario) -> list[Finding]:
    """Every finding for `scenario` (module docstring)."""
    lead = scenario.airship(scenario.lead_id)
    u_max = lead.airship_model.control.limits.u_max_mps
    params = scenario.controller.controller_params(scenario.lead_id)
    v_a_lead = min(u_max, params.v_max_mps) - params.v_reserve_mps
    w_n, w_e = wind_at_formation(scenario)
    w = math.hypot(w_n, w_e)
    cruise = scenario.mission.cruise_speed_mps or params.v_cruise_mps
    plan = scenario.mission_plan()
    origin = scenario.origin.geo
    points = [(lead.start.north_m, lead.start.east_m, None, scenario.initial_formation_index)]
    formation = scenario.initial_formation_index
    speed = cruise
    speeds = []
    for n, it in enumerate(plan.items):
        if it.command == mav.MAV_CMD_DO_CHANGE_SPEED and it.param2 > 0:
            speed = float(it.param2)
        elif it.command == MAV_CMD_FORMATION_SWITCH:
            formation = int(round(it.param1))
        elif it.command == mav.MAV_CMD_NAV_WAYPOINT:
            north, east, _ = it.local_neu(origin)
            points.append((north, east, _spec_index(scenario, n), formation))
            speeds.append(speed)
    out: list[Finding] = []
    where = f"{w:.2f} m/s from {scenario.wind.from_deg:g} deg at the formation's " \
            f"{scenario.formation_altitude_agl_m:g} m"
    leg_speed = []
    for k in range(1, len(points)):
        leg = Leg(points[k - 1][:2], points[k][:2])
        if leg.length_m < 1.0:
            leg_speed.append(speeds[k - 1])
            continue
        _lo, hi = ground_speed_band(leg.course_rad, w_n, w_e, params.v_a_min_mps, v_a_lead)
        v = min(speeds[k - 1], hi)
        leg_speed.append(v)
        loc = ("mission", "items", points[k][2], "waypoint")
        course = round(math.degrees(leg.course_rad)) % 360
        if hi < MIN_GROUND_MPS:
            out.append(Finding(loc, (
                f"the wind ({where}) leaves the lead {max(hi, 0.0):.2f} m/s over ground on the leg to "
                f"this waypoint (course {course:.0f} deg), less than {MIN_GROUND_MPS:g}: its "
                f"airspeed is at most {v_a_lead:.2f} m/s (u_max {u_max:g} less the followers' "
                f"reserve {params.v_reserve_mps:g})"), True))
        elif hi < speeds[k - 1] - 1e-6:
            out.append(Finding(loc, (
                f"the lead flies the leg to this waypoint (course {course:.0f} deg) at {hi:.2f} "
                f"m/s over ground, not {speeds[k - 1]:g}: the wind ({where}) leaves it "
                f"{v_a_lead:.2f} m/s of airspeed (u_max {u_max:g} less the followers' reserve "
                f"{params.v_reserve_mps:g})")))
    limits = TurnLimits(min(u_max, params.v_max_mps), params.v_reserve_mps, params.r_max_radps,
                        wind_mps=w,
                        wind_ne_mps=(w_n, w_e))
    duration = 0.0
    for k in range(1, len(points)):
        duration += Leg(points[k - 1][:2], points[k][:2]).length_m / max(leg_speed[k - 1], 0.1)
    for k in range(1, len(points) - 1):
        leg_in, leg_out = Leg(points[k - 1][:2], points[k][:2]), Leg(points[k][:2], points[k + 1][:2])
        if leg_in.length_m < 1.0 or leg_out.length_m < 1.0:
            continue
        theta = wrap_pi(leg_out.course_rad - leg_in.course_rad)
        if abs(theta) < math.radians(1.0):
            continue
        mats = [scenario.formation_matrices[points[k - 1][3]], scenario.formation_matrices[points[k][3]]]
        v_leg = min(leg_speed[k - 1], leg_speed[k])
        cap = corner_radius_fit(theta, math.inf, leg_in.length_m, leg_out.length_m)
        turn = plan_turn(theta, formation_offsets(mats), v_leg, limits, cap, leg_in.course_rad)
        loc = ("mission", "items", points[k][2], "waypoint")
        if not turn.feasible:
            out.append(Finding(loc, (
                f"no turn of {math.degrees(theta):.0f} deg here keeps the formation within its "
                f"airships' limits (radius {turn.radius_m:.0f} m at {turn.speed_mps:.2f} m/s)"), True))
        elif turn.speed_mps < MIN_TURN_SHARE * v_leg:
            out.append(Finding(loc, (
                f"the turn of {math.degrees(theta):.0f} deg here is flown at {turn.speed_mps:.2f} m/s "
                f"on a {turn.radius_m:.0f} m radius, under half the leg speed {v_leg:.2f}: "
                f"longer legs would let it fly wider and faster")))
        duration += turn.radius_m * abs(theta) * (1.0 / max(turn.speed_mps, 0.1) - 1.0 / max(v_leg, 0.1))
    limit = scenario.success.max_sim_duration_s
    if duration > limit:
        out.append(Finding(("success", "max_sim_duration_s"), (
            f"the mission needs about {duration:.0f} s at the speeds the wind ({where}) leaves, "
            f"more than {limit:g} s")))
    return out


def _spec_index(scenario, plan_index: int) -> int:
    """The index in the scenario's mission.items of the plan's item plan_index (the plan starts
    with a DO_CHANGE_SPEED for the cruise speed when one is set, then one item per entry)."""
    return max(plan_index - (1 if scenario.mission.cruise_speed_mps is not None else 0), 0)
