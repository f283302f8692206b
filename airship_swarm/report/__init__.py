"""The report of an ``airship-swarm run``: metrics.json and plots from the airships' .tlog files.

``build_report(scenario, tlog_dir, out_dir)`` reads ``tlog_dir/airship-<id>.tlog`` for every
airship of the scenario, computes the formation errors per follower and formation segment, the
separation between airships, the clearance to obstacles, the lead's arrival and mission timeline,
judges the scenario's success criteria, and writes ``out_dir/metrics.json`` and the plots
``plan.png``, ``side.png``, ``errors.png``. Only the tlogs are trusted: nothing is taken from the
processes' own opinion of how they flew. Definitions and the metrics.json schema: docs/report.md.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

from airship_common.tlog import FlightLog, read_flight_log
from airship_swarm.report import course, turns, waypoints
from airship_swarm.report.analysis import (
    AirshipData,
    Criterion,
    ErrorSeries,
    ErrorStats,
    FollowerSegment,
    LeadResult,
    MissionEvent,
    MissionTimeline,
    ObstacleClearance,
    Report,
    Segment,
    Separation,
    analyse,
)
from airship_swarm.report.course import wrap_pi
from airship_swarm.report.legs import Leg, mission_legs
from airship_swarm.report.obstacles import cylinder_clearance_m
from airship_swarm.report.turns import turn_line
from airship_swarm.scenario import Scenario

__all__ = [
    "AirshipData",
    "Criterion",
    "ErrorSeries",
    "ErrorStats",
    "FollowerSegment",
    "LeadResult",
    "MissionEvent",
    "MissionTimeline",
    "ObstacleClearance",
    "Report",
    "Segment",
    "Separation",
    "METRICS_FILE",
    "PLOT_FILES",
    "SCHEMA_VERSION",
    "analyse",
    "build_report",
    "cylinder_clearance_m",
    "load_flight_logs",
    "report_to_dict",
    "tlog_path",
    "turn_line",
    "write_metrics",
    "wrap_pi",
]

SCHEMA_VERSION = 1
"""Version of the metrics.json layout (docs/report.md); bumped on any incompatible change."""

METRICS_FILE = "metrics.json"
PLOT_FILES = {"plan": "plan.png", "side": "side.png", "errors": "errors.png"}


_TURN_RULE = {
    "course_smoothing_s": course.COURSE_SMOOTHING_S,
    "min_course_speed_mps": course.MIN_COURSE_SPEED_MPS,
    "min_turn_deg": turns.MIN_TURN_DEG,
    "course_tolerance_deg": turns.TURN_COURSE_TOLERANCE_DEG,
    "start_lead_s": turns.TURN_LEAD_S,
    "lead_dwell_s": turns.TURN_DWELL_S,
    "follower_dwell_s": turns.SETTLE_DWELL_S,
    "orbit_margin_deg": waypoints.ORBIT_MARGIN_DEG,
    "orbit_window_s": waypoints.ORBIT_WINDOW_S,
}
"""The constants of the turn-window and orbit rules (docs/report.md), as metrics.json gives them."""


def tlog_path(tlog_dir: str | Path, airship_id: int) -> Path:
    """Where ``airship-swarm run`` leaves airship ``airship_id``'s tlog."""
    return Path(tlog_dir) / f"airship-{airship_id}.tlog"


def load_flight_logs(scenario: Scenario, tlog_dir: str | Path) -> dict[int, FlightLog]:
    """Read every airship's tlog found in tlog_dir (missing files are left out)."""
    origin = (scenario.origin.lat_deg, scenario.origin.lon_deg, scenario.origin.alt_m)
    logs = {}
    for aid in scenario.airship_ids:
        p = tlog_path(tlog_dir, aid)
        if p.is_file():
            logs[aid] = read_flight_log(p, origin, sysid=aid)
    return logs


def build_report(
    scenario: Scenario,
    tlog_dir: str | Path,
    out_dir: str | Path,
    *,
    plots: bool = True,
    snapshot_every_s: float = 30.0,
) -> Report:
    """Read the tlogs in tlog_dir, analyse them against the scenario, write out_dir/metrics.json
    and (with plots=True) out_dir/plan.png, side.png, errors.png; snapshots of the formation in
    the plan view every snapshot_every_s seconds of sim time. Returns the Report with
    metrics_path and plots (name -> path) filled in; ``Report.passed`` is the run's verdict."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    report = analyse(scenario, load_flight_logs(scenario, tlog_dir))
    written: dict[str, Path] = {}
    if plots:
        from airship_swarm.report.plots import write_plots

        written = write_plots(report, scenario, out, snapshot_every_s=snapshot_every_s)
    report = dataclasses.replace(report, plots=written, metrics_path=out / METRICS_FILE)
    write_metrics(report, scenario, out / METRICS_FILE)
    return report


# ------------------------------------------------------------------------------------------------
# metrics.json
# ------------------------------------------------------------------------------------------------


def _clean(v: Any) -> Any:
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    if isinstance(v, dict):
        return {str(k): _clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_clean(x) for x in v]
    if isinstance(v, Path):
        return str(v)
    return v


def _leg_geometry(leg: Leg) -> dict[str, Any]:
    return {
        "start_ne_m": list(leg.start_ne_m),
        "end_ne_m": list(leg.end_ne_m),
        "course_deg": math.degrees(leg.course_rad),
        "length_m": leg.length_m,
        "turn_deg": None if leg.turn_rad is None else math.degrees(leg.turn_rad),
    }


def report_to_dict(report: Report, scenario: Scenario) -> dict[str, Any]:
    """The metrics.json document (schema: docs/report.md). SI units; angles in deg (key suffix
    _deg); times are sim seconds since the airships booted; non-finite numbers become null."""
    s = scenario.success
    obstacles = []
    for c in report.obstacles:
        ob = scenario.obstacles[c.index]
        obstacles.append(
            {
                "index": c.index,
                "name": c.name,
                "north_m": ob.north_m,
                "east_m": ob.east_m,
                "radius_m": ob.radius_m,
                "top_h_up_m": ob.top_h_up_m,
                "min_clearance_m": c.min_clearance_m,
                "min_hull_clearance_m": c.min_hull_clearance_m,
                "t_s": c.t_s,
                "airship_id": c.airship_id,
                "per_airship": [{"id": i, "min_clearance_m": v} for i, v in c.per_airship],
            }
        )
    segments = []
    for seg in report.segments:
        followers = []
        for f in seg.followers:
            d = dataclasses.asdict(f)
            for k in ("t_start_s", "t_end_s"):
                d.pop(k)
            followers.append(d)
        segments.append(
            {
                "index": seg.index,
                "formation_index": seg.formation_index,
                "formation": seg.formation_name,
                "t_start_s": seg.t_start_s,
                "t_end_s": seg.t_end_s,
                "duration_s": seg.t_end_s - seg.t_start_s,
                "followers": followers,
            }
        )
    sep = report.separation
    doc = {
        "schema": "airship-swarm/metrics",
        "schema_version": SCHEMA_VERSION,
        "scenario": report.scenario,
        "scenario_file": str(scenario.source) if scenario.source is not None else None,
        "passed": report.passed,
        "failed": list(report.failed),
        "criteria": [dataclasses.asdict(c) for c in report.criteria],
        "tolerances": {
            "distance_error_max_pct": s.distance_error_max_pct,
            "bearing_error_max_deg": s.bearing_error_max_deg,
            "settle_time_s": s.settle_time_s,
            "ignore_errors_near_obstacles_m": s.ignore_errors_near_obstacles_m,
            "ignore_errors_final_approach_m": s.ignore_errors_final_approach_m,
            "min_separation_m": s.min_separation_m,
            "min_obstacle_clearance_m": s.min_obstacle_clearance_m,
            "lead_target_radius_m": s.lead_target_radius_m,
            "max_sim_duration_s": s.max_sim_duration_s,
            "turn_settle_time_s": s.turn_settle_s,
            "bearing_reference": s.bearing_reference,
            "lead_cross_track_max_m": s.lead_cross_track_max_m,
            "leg_settle_time_s": s.leg_settle_time_s,
            "waypoints_passed": s.waypoints_passed,
        },
        "turn_rule": {**_TURN_RULE,
                      "start_tolerance_deg": turns.start_tolerance_deg(s.bearing_error_max_deg)},
        "mission": dataclasses.asdict(report.mission),
        "segments": segments,
        "separation": {
            "min_m": sep.min_m,
            "min_hull_gap_m": sep.min_hull_gap_m,
            "t_s": sep.t_s,
            "ids": list(sep.ids) if sep.ids is not None else None,
            "limit_m": s.min_separation_m,
            "pairs": [{"a": a, "b": b, "min_m": d, "t_s": t} for a, b, d, t in sep.pairs],
        },
        "obstacles": obstacles,
        "lead": dataclasses.asdict(report.lead),
        "turns": [dataclasses.asdict(w) for w in report.turns],
        "legs": [{**_leg_geometry(g), **dataclasses.asdict(x)}
                 for g, x in zip(report.legs, report.lead_legs)],
        "waypoints": [dataclasses.asdict(p) for p in report.waypoints],
        "airships": [dataclasses.asdict(a) for a in report.airships],
        "warnings": list(report.warnings),
        "plots": {k: p.name for k, p in report.plots.items()},
    }
    return _clean(doc)


def write_metrics(report: Report, scenario: Scenario, path: str | Path) -> Path:
    """Write the metrics.json document (sorted keys, 2-space indent) and return its path."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps(report_to_dict(report, scenario), indent=2, sort_keys=True, allow_nan=False)
    p.write_text(text + "\n", encoding="utf-8")
    return p
