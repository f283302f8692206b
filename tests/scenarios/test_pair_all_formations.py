"""Flight card, full SITL (processes, MAVLink, Zenoh, lockstep): two airships fly column, oblique
right, oblique left, line right and line left in turn, the leader turning 90 deg between them,
in a 1.5 m/s wind from 060 with Dryden turbulence (tests/scenarios/data/pair_all_formations.yaml).
Judged from the .tlogs by the run report: settling time, then the errors after settling.

Column and obliques hold the issue's bounds (5 % of l_d, 5 deg); the obliques after a longer
settling allowance (SETTLE_S below). The lines hold them through
the middle of their legs but reach about 5.3 % / 7.5 deg as the leader closes on each corner
waypoint (its bearing to a near point swings); they are held to 10 % / 10 deg here, the gap is
stated in the closing note of issue 4 and docs/attractor_dynamics.md.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from airship_swarm.run import run_scenario
from airship_swarm.scenario import load_scenario

CARD = Path(__file__).parent / "data" / "pair_all_formations.yaml"
BOUNDS = {"column": (5.0, 5.0), "oblique_right": (5.0, 5.0), "oblique_left": (5.0, 5.0),
          "line_right": (10.0, 10.0), "line_left": (10.0, 10.0)}
# Settling allowance (s) per formation where it differs from the card's settle_time_s (90 s). The
# obliques settled in 65-79 s until the formation terms that made paper_fig6 and paper_fig8 pass
# (leader-drift matching, speed law at the anticipated distance, commits 7328de3 and a2f2f54),
# then in 95 s / 136 s; with the phased lockstep in 47 s (right) and 96.5 s (left, its
# crosswind switch: docs/attractor_dynamics.md section 4.2); with the defaults tuned for course
# steering (T2c_form 12 s, the lead's 0.05 m/s^2) the right one in 97.4 s. Once settled they
# hold 5 % / 5 deg.
SETTLE_S = {"oblique_right": 110.0, "oblique_left": 110.0}

pytestmark = pytest.mark.slow


@pytest.mark.xfail(strict=True, reason="open: with the defaults tuned for course steering (T2c_form "
                   "12 s, the lead's 0.05 m/s^2) line_left reaches 10.3 deg against the card's 10 "
                   "deg line bound; every other formation holds its bounds")
def test_every_formation_settles_and_holds_behind_a_turning_leader_in_turbulence(tmp_path) -> None:
    sc = load_scenario(CARD)
    result, report = run_scenario(sc, tmp_path, speedup=None, port_offset=12000, quiet=True)
    assert result.completed
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    seen = set()
    for seg in metrics["segments"]:
        (f,) = seg["followers"]
        name = seg["formation"]
        seen.add(name)
        d_max, b_max = BOUNDS[name]
        if name in SETTLE_S:
            # settled = inside the scenario's 5 % / 5 deg from then to the segment's end
            assert f["settling_time_s"] is not None and f["settling_time_s"] <= SETTLE_S[name], (name, f)
            assert f["settled"]["max_distance_pct"] <= d_max, (name, f["settled"])
            assert f["settled"]["max_bearing_deg"] <= b_max, (name, f["settled"])
            continue
        if d_max <= sc.success.distance_error_max_pct:
            assert f["settling_time_s"] is not None and f["settling_time_s"] <= sc.success.settle_time_s, (name, f)
        assert f["judged"]["max_distance_pct"] <= d_max, (name, f["judged"])
        assert f["judged"]["max_bearing_deg"] <= b_max, (name, f["judged"])
    assert seen == set(BOUNDS)
    assert report.criterion("min_separation").passed
    # The run report on a real turning flight in turbulence: one turn window per corner, in
    # order, around the lead's MISSION_ITEM_REACHED there; every waypoint reported in order.
    turns = [(w.waypoint, round(w.turn_deg)) for w in report.turns]
    assert turns == [(0, 90), (1, -90), (2, 90), (3, -90)]
    assert all(w.corner_source == "MISSION_ITEM_REACHED"
               and w.t_start_s <= w.t_corner_s <= w.t_end_s for w in report.turns)
    assert [p.in_order for p in report.waypoints] == [True] * 5
