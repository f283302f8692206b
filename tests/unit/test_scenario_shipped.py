"""Every shipped scenario loads, matches the paper's figure it claims, and exposes SI views."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import pytest

from airship_common.mavlink_ids import MAV_CMD_FORMATION_SWITCH
from airship_swarm.scenario import AIRSHIP_MODELS_DIR, Scenario, load_scenario
from autopilot import presets
from ground_station.mission_files import read_mission

REPO = Path(__file__).resolve().parents[2]
SCENARIOS = sorted((REPO / "configs" / "scenarios").glob("*.yaml"))
MISSIONS = REPO / "configs" / "missions"


@pytest.fixture(scope="module")
def loaded() -> dict[str, Scenario]:
    return {p.stem: load_scenario(p) for p in SCENARIOS}


def test_the_three_paper_scenarios_ship() -> None:
    assert {"paper_fig6", "paper_fig7", "paper_fig8"} <= {p.stem for p in SCENARIOS}


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_shipped_scenario_loads_and_is_flyable(path: Path) -> None:
    s = load_scenario(path)
    assert s.source == path
    assert s.name == path.stem
    for a in s.airships:
        assert a.model.is_file() and a.model.parent == AIRSHIP_MODELS_DIR
    plan = s.mission_plan()
    speeds = [it.param2 for it in plan.items if it.command == 178]
    assert speeds and max(speeds) <= 4.0  # thruster-only altitude control saturates above ~5 m/s
    # Straight-line flight time at the slowest commanded speed fits the duration limit.
    pts = [(0.0, 0.0)] + [it.local_neu(s.origin.geo)[:2] for it in plan.items if it.command == 16]
    length_m = sum(math.dist(a, b) for a, b in itertools.pairwise(pts))
    assert length_m / min(speeds) < s.success.max_sim_duration_s <= 1500.0
    assert s.success.distance_error_max_pct == 5.0 and s.success.bearing_error_max_deg == 5.0
    n, e, d = s.final_target_ned_m()
    last = s.mission.items[-1].waypoint
    assert (n, e, -d) == pytest.approx((last.north_m, last.east_m, last.h_up_m), abs=0.02)


def test_fig7_switches_line_column_v_oblique_at_waypoints(loaded: dict[str, Scenario]) -> None:
    s = loaded["paper_fig7"]
    assert len(s.airships) == 3
    assert s.formation_names == ("line", "column", "v", "oblique_stepped")
    assert s.initial_formation_index == 0
    items = s.mission_plan().items
    kinds = [
        "wp" if it.command == 16 else "sw" if it.command == MAV_CMD_FORMATION_SWITCH else "spd"
        for it in items
    ]
    assert kinds == ["spd", "wp", "sw", "wp", "sw", "wp", "sw", "wp"]
    assert [int(it.param1) for it in items if it.command == MAV_CMD_FORMATION_SWITCH] == [1, 2, 3]
    # The same matrices as the formation module's presets for the paper's shapes.
    m = s.formation_matrices
    assert m[0] == presets.line(3, 30.0, 40.0, stop_distance_m=5.0)
    assert m[1] == presets.column(3, 30.0, 40.0, stop_distance_m=5.0)
    assert m[2] == presets.v_formation(3, 30.0, 40.0, stop_distance_m=5.0)
    assert m[3] == presets.oblique(3, 30.0, 40.0, stop_distance_m=5.0, side="right", dh_step_m=10.0)
    # "at different altitudes": every follower of the oblique flies above its leader.
    assert all(m[3][i].dh_m > 0 for i in (2, 3))


def test_fig6_is_the_papers_five_airship_matrix(loaded: dict[str, Scenario]) -> None:
    s = loaded["paper_fig6"]
    assert s.airship_ids == (1, 2, 3, 4, 5)
    assert s.formation_matrices[0] == presets.paper_fig6(30.0, 40.0, stop_distance_m=5.0)
    rows = s.formations[0].matrix
    assert rows[2].side == "left" and rows[3].side == "right"
    assert rows[4].leader_id == 2 and rows[4].kind == "column"
    assert rows[5].leader_id == 3 and rows[5].kind == "column"


def test_fig8_has_obstacle_in_front_of_target_and_wind(loaded: dict[str, Scenario]) -> None:
    s = loaded["paper_fig8"]
    assert s.wind.W20_mps > 0 and s.wind.turbulence == "dryden"
    # The wind's seed and origin height are the scenario's own.
    assert (s.wind.seed, s.wind.origin_agl_m) == (s.seed, s.origin.agl_m)
    for calm in ("paper_fig6", "paper_fig7"):
        assert loaded[calm].wind.W20_mps == 0.0 and loaded[calm].wind.turbulence == "none"
    assert len(s.obstacles) == 1
    ob = s.obstacles[0]
    n, e, _ = s.final_target_ned_m()
    # The obstacle blocks the straight line from the lead's start to the target.
    t = ob.north_m / n
    assert 0.0 < t < 1.0
    assert abs(ob.east_m - t * e) < ob.radius_m
    assert not ob.contains(n, e, 30.0)
    assert {r.kind for i, r in s.formations[0].matrix.items() if i != 1} == {"oblique"}


def test_si_views(loaded: dict[str, Scenario]) -> None:
    s = loaded["paper_fig8"]
    assert s.airships[0].start.p_ned_m == (0.0, 0.0, -30.0)
    assert s.success.bearing_error_max_rad == pytest.approx(math.radians(5.0))
    assert s.success.distance_error_max_fraction == pytest.approx(0.05)
    assert s.wind.from_deg == 0.0 and s.wind.W20_mps == 0.5
    assert s.simulation.physics_steps_per_formation_step == 5
    assert s.formations[0].rows[1].dgamma_d_rad == pytest.approx(math.pi / 4)
    home = s.mission_plan().home
    assert (home.lat_deg, home.lon_deg) == pytest.approx((41.4525, -8.2910))
    assert home.alt_m == pytest.approx(230.0, abs=1e-3)


@pytest.mark.parametrize("suffix", [".yaml", ".plan", ".txt"])
def test_example_mission_files_match_fig7(loaded: dict[str, Scenario], suffix: str) -> None:
    """configs/missions/ holds the Fig. 7 mission in the three formats; they are what the
    scenario uploads (regenerate with scripts in docs/scenarios.md if the scenario changes)."""
    assert read_mission(MISSIONS / f"paper_fig7{suffix}") == loaded["paper_fig7"].mission_plan()


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_every_formation_segment_leaves_a_judged_window(path: Path) -> None:
    """At cruise speed, each formation segment lasts longer than the settle allowance plus the
    part of it inside the final-approach exclusion, so every formation is judged at all."""
    s = load_scenario(path)
    plan = s.mission_plan()
    speed = min(it.param2 for it in plan.items if it.command == 178)
    pts: list[tuple[float, float]] = [(0.0, 0.0)]
    cuts = [0.0]  # along-track distance (m) where each formation segment starts
    along = 0.0
    for it in plan.items:
        if it.command == 16:
            p = it.local_neu(s.origin.geo)[:2]
            along += math.dist(pts[-1], p)
            pts.append(p)
        elif it.command == MAV_CMD_FORMATION_SWITCH:
            cuts.append(along)
    end = along - (s.success.ignore_errors_final_approach_m or 0.0)
    for start, stop in zip(cuts, cuts[1:] + [along]):
        judged_s = (min(stop, end) - start) / speed - s.success.settle_time_s
        assert judged_s >= 20.0, (path.stem, start, judged_s)
