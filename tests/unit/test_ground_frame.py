"""The formation dynamics over ground (autopilot.ground_frame, autopilot.estimation,
docs/navigation.md sections 5-9): states into course space and references back through the wind
triangle, the leader's course tracker, the lead's formation-wide obstacle repeller, and the
feasibility check of a scenario."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from airship_common.navigation import wind_triangle
from airship_swarm.scenario import ScenarioError, load_scenario
from autopilot.controller import FormationController, FormationReferences, Obstacle, OwnState, Target
from autopilot.dynamics import heading as hd
from autopilot.dynamics import speed as sp
from autopilot.estimation import CourseTracker, WindEstimator
from autopilot.formation import FormationRow
from autopilot import ground_frame as gf

REPO = Path(__file__).resolve().parents[2]


def test_the_own_state_enters_as_its_course_and_ground_speed() -> None:
    """nav. 13: heading 30 deg crabbing, ground velocity north at 2.5 m/s."""
    own = OwnState((0.0, 0.0, -40.0), math.radians(30.0), 2.2, 40.0, (2.5, 0.0, 0.0), 2.9)
    g = gf.ground_own(own, None)
    assert g.psi_rad == pytest.approx(0.0) and g.u_mps == pytest.approx(2.5)
    assert g.drift_ne_mps() == pytest.approx((0.0, 0.0))
    slow = OwnState((0.0, 0.0, -40.0), 1.0, 0.1, 40.0, (0.1, 0.1, 0.0), 1.4)
    assert gf.ground_own(slow, 0.3).psi_rad == pytest.approx(0.3)   # below 0.5 m/s: the state


def test_a_sensed_obstacle_stays_where_it_is_in_course_space() -> None:
    own = OwnState((10.0, 0.0, -40.0), math.radians(90.0), 2.0, 40.0, (2.0, 0.0, 0.0), 2.5)
    ob = gf.fixed_obstacles(own, [Obstacle.seen(math.radians(-90.0), 50.0, 5.0, 1.5)])[0]
    assert ob.p_ned_m == pytest.approx((60.0, 0.0, -40.0))   # dead ahead of the heading's left
    assert ob.closing_mps == 1.5


@pytest.mark.parametrize("wind", [(0.0, 0.0), (0.0, -1.3), (-1.0, 0.6)])
def test_references_are_made_good_over_ground(wind: tuple[float, float]) -> None:
    """nav. 14: the heading and forward speed out are nav. 1's for the course and speed in; the
    rates fed forward carry the course-space ones."""
    ref = FormationReferences(math.radians(20.0), 2.4, 40.0, 0.02, 0.0, 0.05)
    out = gf.air_references(ref, wind, 0.5, 4.0, 4.0, math.radians(6.0))
    av = wind_triangle(math.radians(20.0), 2.4, *wind, 0.5, 4.0)
    assert out.psi_d_rad == pytest.approx(av.psi_rad) and out.u_d_mps == pytest.approx(av.u_mps)
    ahead = wind_triangle(math.radians(20.0) + 0.1 * 0.02, 2.4 + 0.1 * 0.05, *wind, 0.5, 4.0)
    assert out.r_ff_radps == pytest.approx((ahead.psi_rad - av.psi_rad) / 0.1)


def test_the_wind_estimate_settles_on_a_steady_wind() -> None:
    est = WindEstimator(10.0)
    for k in range(600):
        psi = 0.3 * math.sin(0.01 * k)
        v = (2.5 * math.cos(psi) + 0.4, 2.5 * math.sin(psi) - 1.2, 0.0)
        w = est.update(0.1, v, psi, 2.5)
    assert w == pytest.approx((0.4, -1.2), abs=1e-6)


def test_the_leader_course_tracker_follows_a_steady_turn_without_lag() -> None:
    """nav. 12: a leader turning at 0.02 rad/s; after the transient the estimate is on its
    course and its rate, and a +-5 deg jitter at 2 s comes out under 1.5 deg."""
    trk = CourseTracker(3.0)
    worst, rates = 0.0, []
    for k in range(1500):
        t = 0.1 * k
        chi = 0.02 * t
        jitter = math.radians(5.0) * math.sin(2.0 * math.pi * t / 2.0)
        est = trk.update(0.1, (2.5 * math.cos(chi + jitter), 2.5 * math.sin(chi + jitter)), chi)
        if t > 60.0:
            worst = max(worst, abs(hd.wrap(est - chi)))
            rates.append(trk.rate_radps)
    assert sum(rates) / len(rates) == pytest.approx(0.02, abs=0.001)
    assert math.degrees(worst) < 1.5


def test_the_lead_passes_an_obstacle_on_the_side_that_keeps_its_formation_clear() -> None:
    """heading.footprint_repeller: an obstacle 3 m right of the track, 120 m ahead; alone the
    lead's repeller sends it left (the short way); with its formation reaching 47 m to its right,
    right; with it reaching left, left."""
    def course_after(reach: tuple[float, float]) -> float:
        c = FormationController(FormationRow(0, 5.0, 0.0, 40.0), airship_id=1)
        c.footprint_m = reach
        own = OwnState((0.0, 0.0, -40.0), 0.0, 2.5, 40.0, (2.5, 0.0, 0.0), 2.5)
        rock = Obstacle(radius_m=15.0, p_ned_m=(120.0, 3.0, -40.0), closing_mps=2.5)
        ref = None
        for _ in range(100):
            ref = c.step(0.1, own, Target((1000.0, 0.0, -40.0), final=False, course_rad=0.0), [rock])
        return ref.psi_d_rad

    assert course_after((0.0, 0.0)) < 0.0
    assert course_after((0.0, 47.0)) > 0.0
    assert course_after((47.0, 0.0)) < 0.0


def _scenario(tmp_path: Path, wind: str, name: str = "paper_fig7") -> Path:
    text = (REPO / "configs" / "scenarios" / f"{name}.yaml").read_text()
    lines = []
    for line in text.splitlines():
        if line.startswith("  W20_mps:"):
            lines.append(wind)
            continue
        if line.startswith("  from_deg:"):
            continue
        if line.startswith("  max_sim_duration_s:"):
            line = "  max_sim_duration_s: 600.0"
        lines.append(line.replace("model: as800.yaml", f"model: {REPO / 'configs' / 'airships' / 'as800.yaml'}"))
    p = tmp_path / f"{name}.yaml"
    p.write_text("\n".join(lines) + "\n")
    return p


def test_a_headwind_that_slows_the_lead_is_warned_about_with_its_numbers(tmp_path: Path) -> None:
    s = load_scenario(_scenario(tmp_path, "  W20_mps: 1.1\n  from_deg: 0"))
    legs = [w for w in s.warnings if "mission.items[0].waypoint" in w]
    assert legs and "1.88 m/s over ground, not 2.5" in legs[0] and "1.52 m/s from 0 deg" in legs[0]
    assert any("success.max_sim_duration_s" in w for w in s.warnings)


def test_a_wind_the_formation_cannot_fly_is_refused_naming_the_key(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError) as err:
        load_scenario(_scenario(tmp_path, "  W20_mps: 2.9\n  from_deg: 0"))
    assert "mission.items[0].waypoint" in str(err.value) and "less than 0.5" in str(err.value)


def test_a_calm_scenario_has_nothing_to_warn_about(tmp_path: Path) -> None:
    assert load_scenario(REPO / "configs" / "scenarios" / "paper_fig7.yaml").warnings == ()


def test_a_heading_held_at_the_leash_flies_the_asked_velocity_along_it() -> None:
    """Tailwind 1.5 m/s from the south, course asked due south (into the wind) at 1 m/s: the
    triangle asks heading 180 deg (2.5 m/s through the air, 1 m/s forward over ground), the hull
    faces north. Leashed to 60 deg off its heading, the forward speed is the asked ground
    velocity's component along the held heading (here pointing away: zero), not the triangle's
    forward speed flown sideways."""
    ref = FormationReferences(math.pi, 1.0, 40.0, 0.0, 0.0, 0.0)
    wind = (1.5, 0.0)
    free = gf.air_references(ref, wind, 0.5, 4.0, 4.0, math.radians(6.0))
    assert abs(free.psi_d_rad) == pytest.approx(math.pi) and free.u_d_mps == pytest.approx(1.0)
    held = gf.air_references(ref, wind, 0.5, 4.0, 4.0, math.radians(6.0), 0.0, math.radians(60.0))
    assert abs(held.psi_d_rad) == pytest.approx(math.radians(60.0))
    assert held.u_d_mps == 0.0
    # Asked 70 deg from the hull, held 60 deg from it: the component of the ground velocity
    # asked along the held heading, weighed by how far the hull still has to turn.
    ref = FormationReferences(math.radians(90.0), 2.0, 40.0, 0.0, 0.0, 0.0)
    held = gf.air_references(ref, (0.0, 0.0), 0.5, 4.0, 4.0, math.radians(6.0), math.radians(20.0),
                             math.radians(60.0))
    assert held.psi_d_rad == pytest.approx(math.radians(80.0))
    assert held.u_d_mps == pytest.approx(2.0 * math.cos(math.radians(10.0))
                                         * sp.alignment_factor(math.radians(70.0)))
    # 120 deg still to turn: it turns without going.
    held = gf.air_references(ref, (0.0, 0.0), 0.5, 4.0, 4.0, math.radians(6.0), math.radians(-30.0),
                             math.radians(60.0))
    assert held.psi_d_rad == pytest.approx(math.radians(30.0)) and held.u_d_mps == 0.0
    # Within the leash nothing changes.
    near = gf.air_references(ref, (0.0, 0.0), 0.5, 4.0, 4.0, math.radians(6.0), math.radians(80.0),
                             math.radians(60.0))
    assert near.psi_d_rad == pytest.approx(math.radians(90.0)) and near.u_d_mps == pytest.approx(2.0)
