"""autopilot.turn_plan and autopilot.lead_route (docs/navigation.md section 6): turns sized for
the formation, the lead's route, its speed ahead of a turn and its hold at the end."""

from __future__ import annotations

import math

import pytest

from airship_common.navigation import ground_speed_band
from autopilot import presets
from autopilot.formation import FormationMatrix
from autopilot.lead_route import Hold, LeadNavigator, RoutePoint
from autopilot.states import Target
from autopilot.turn_plan import TurnLimits, formation_offsets, formation_reach, plan_turn

LINE = FormationMatrix.from_rows([
    {"id": 1, "leader": 0, "l_d_m": 5.0, "dgamma_d_deg": 0.0, "dh_m": 40.0},
    {"id": 2, "leader": 1, "l_d_m": 30.0, "dgamma_d_deg": 90.0, "dh_m": 0.0},
    {"id": 3, "leader": 1, "l_d_m": 30.0, "dgamma_d_deg": -90.0, "dh_m": 0.0}])
V5 = FormationMatrix.from_rows([
    {"id": 1, "leader": 0, "l_d_m": 5.0, "dgamma_d_deg": 0.0, "dh_m": 50.0},
    {"id": 2, "leader": 1, "l_d_m": 30.0, "dgamma_d_deg": -45.0, "dh_m": 0.0},
    {"id": 3, "leader": 1, "l_d_m": 30.0, "dgamma_d_deg": 45.0, "dh_m": 0.0},
    {"id": 4, "leader": 2, "l_d_m": 30.0, "dgamma_d_deg": -45.0, "dh_m": 0.0},
    {"id": 5, "leader": 3, "l_d_m": 30.0, "dgamma_d_deg": 45.0, "dh_m": 0.0}])


def test_places_are_composed_down_the_leader_chains() -> None:
    off = sorted(formation_offsets([V5]))
    h = 30.0 / math.sqrt(2.0)
    want = sorted([(-h, -h), (-h, h), (-2 * h, -2 * h), (-2 * h, 2 * h)])
    assert [c for p in off for c in p] == pytest.approx([c for p in want for c in p])
    assert formation_reach(off, 5.0) == pytest.approx((2 * h + 5.0, 2 * h + 5.0))
    assert formation_reach(formation_offsets([presets.column(3, 30.0, 100.0)]), 5.0) == (0.0, 0.0)


def test_a_line_turns_on_the_radius_that_keeps_its_outer_follower_under_its_limit() -> None:
    """nav. 15 in calm air: the outer follower 30 m out at (v_a_max - 0.6) = 3.4 m/s while the
    lead flies 2.5 m/s: R = 30 * 2.5 / (3.4 - 2.5) = 83.3 m, at full speed."""
    for theta in (math.radians(90.0), math.radians(-120.0)):
        plan = plan_turn(theta, formation_offsets([LINE]), 2.5, TurnLimits())
        assert plan.radius_m == pytest.approx(83.3, rel=0.03)
        assert plan.speed_mps == pytest.approx(2.5) and plan.feasible
        assert plan.v_place_mps <= 3.4 + 1e-6


def test_short_legs_slow_the_turn_rather_than_overspeed_the_followers() -> None:
    plan = plan_turn(math.radians(90.0), formation_offsets([LINE]), 2.5, TurnLimits(), radius_cap_m=40.0)
    assert plan.radius_m == pytest.approx(40.0)
    assert plan.speed_mps < 2.5 and plan.v_place_mps <= 3.4 + 1e-6
    assert plan.limit == "legs"


def test_against_the_wind_the_turn_is_checked_in_the_directions_the_places_fly() -> None:
    """nav. 16: a right turn from north to east into 1.4 m/s from the east. Every place's speed
    stays within what its airship makes good in the directions it flies through the turn."""
    w = (0.0, -1.4)
    lim = TurnLimits(wind_mps=1.4, wind_ne_mps=w)
    off = formation_offsets([V5])
    plan = plan_turn(math.radians(90.0), off, 2.5, lim, radius_cap_m=250.0, chi_in_rad=0.0)
    assert plan.feasible and plan.speed_mps < 2.5 and plan.radius_m <= 150.0 + 1e-6
    lam, r, v = 1, plan.radius_m, plan.speed_mps
    for x, y in off + [(0.0, 0.0)]:
        d_x, d_y = x, y - lam * r
        vx, vy = -lam / r * d_y * v, lam / r * d_x * v
        for k in range(13):
            chi = math.atan2(vy, vx) + lam * math.radians(90.0) * k / 12
            _lo, hi = ground_speed_band(chi, *w, 0.0, 3.4)
            assert math.hypot(vx, vy) <= hi + 1e-6
    # the same turn away from that wind is flown faster
    away = plan_turn(math.radians(90.0), off, 2.5, TurnLimits(wind_mps=1.4, wind_ne_mps=(0.0, 1.4)),
                     radius_cap_m=250.0, chi_in_rad=0.0)
    assert away.speed_mps > plan.speed_mps


def _nav() -> LeadNavigator:
    pts = (RoutePoint(1, (500.0, 0.0, -40.0)), RoutePoint(2, (500.0, 500.0, -40.0)),
           RoutePoint(3, (0.0, 500.0, -40.0)))
    return LeadNavigator(pts, stop_m=5.0)


def _cruise(_chi: float) -> float:
    return 2.5


def test_the_lead_flies_its_first_leg_from_where_it_set_out_and_slows_for_the_turn() -> None:
    nav = _nav()
    t = nav.command(1, (0.0, -10.0, -40.0), 2.5, _cruise, LINE, [LINE], None)
    assert isinstance(t, Target) and not t.final
    leg_course = math.atan2(10.0, 500.0)             # from where it set out, (0, -10)
    assert nav.track_course_rad == pytest.approx(leg_course)
    plan = nav.plan(1)
    assert plan is not None and plan.radius_m == pytest.approx(83.3, rel=0.03)
    off = nav.command(1, (100.0, -20.0, -40.0), 2.5, _cruise, LINE, [LINE], None)
    assert off.course_rad > leg_course               # 18 m left of the leg: back to it
    near = nav.command(1, (500.0 - 83.3 - 5.0, -10.0, -40.0), 2.5, _cruise, LINE, [LINE], None)
    assert near.speed_mps <= 2.5
    on_arc = nav.command(1, (480.0, 10.0, -40.0), 2.5, _cruise, LINE, [LINE], None)
    assert on_arc.course_rate_radps > 0.0          # the arc's rate, fed forward


def test_the_lead_holds_its_stop_point_once_there_or_past_it() -> None:
    nav = _nav()
    nav.command(1, (0.0, 0.0, -40.0), 2.5, _cruise, LINE, [LINE], None)
    t = nav.command(3, (400.0, 500.0, -40.0), 2.5, _cruise, LINE, [LINE], None)   # last leg, south
    assert isinstance(t, Target) and t.final
    past = nav.command(3, (-20.0, 498.0, -40.0), 0.4, _cruise, LINE, [LINE], None)
    assert isinstance(past, Hold)
    assert past.p_ned_m == pytest.approx((5.0, 500.0, -40.0))     # 5 m short, along the leg
    again = nav.command(3, (3.0, 502.0, -40.0), 0.4, _cruise, LINE, [LINE], None)
    assert again == past
