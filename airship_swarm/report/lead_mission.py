"""The lead's mission as flown: its legs, when it reached each waypoint, its smoothed ground
course and its turn windows, computed once per report (legs.py, course.py, turns.py)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from airship_common.tlog import FlightLog, TrackSeries
from airship_swarm.report.course import GroundCourse, ground_course
from airship_swarm.report.legs import Leg, WaypointTime, mission_legs, waypoint_times
from airship_swarm.report.turns import TurnWindow, start_tolerance_deg, turn_windows
from airship_swarm.scenario import Scenario


@dataclass(frozen=True)
class LeadMission:
    """legs: the mission's legs; times: when the lead reached each leg's waypoint; course: the
    lead's smoothed ground course; windows: its turn windows (without follower data)."""

    legs: tuple[Leg, ...]
    times: tuple[WaypointTime, ...]
    course: GroundCourse
    windows: tuple[TurnWindow, ...]

    @property
    def last_leg_from_s(self) -> float | None:
        """When the lead began its last leg (reached the waypoint before the last); None if it
        never did. For a one-leg mission: None as well (the caller uses the mission start)."""
        return self.times[-2].t_s if len(self.times) > 1 else None


def lead_mission(scenario: Scenario, lead: FlightLog, reached: dict[int, float], seq_offset: int,
                 t_from_s: float, t_to_s: float) -> LeadMission:
    """The lead's flown mission. reached: FC seq -> first MISSION_ITEM_REACHED (sim s);
    t_from_s, t_to_s: the mission's start and end (else the lead's last sample)."""
    start = lead.track.p_ned_at(np.array([t_from_s]))[0]
    legs = mission_legs(scenario, (float(start[0]), float(start[1])) if np.isfinite(start[0]) else None)
    times = waypoint_times(legs, lead, reached, seq_offset, t_from_s, t_to_s)
    course = ground_course(lead.track)
    windows = turn_windows(legs, times, course, lead.track, t_from_s, t_to_s,
                           start_tolerance_deg(scenario.success.bearing_error_max_deg))
    return LeadMission(legs, times, course, windows)


def final_approach_s(scenario: Scenario, track: TrackSeries, lm: LeadMission,
                     start_s: float) -> float | None:
    """First sim time (s), on the lead's last leg (from its start: the mission start for a
    one-leg mission), at which the lead is within success.ignore_errors_final_approach_m
    (horizontal) of its final waypoint; None without that key or when it never is."""
    r = scenario.success.ignore_errors_final_approach_m
    if r is None or not len(track):
        return None
    t_from = start_s if len(lm.times) < 2 else lm.last_leg_from_s
    if t_from is None:
        return None
    tn, te, _ = scenario.final_target_ned_m()
    p = track.p_ned_m
    within = np.flatnonzero((np.hypot(p[:, 0] - tn, p[:, 1] - te) <= r) & (track.t_s >= t_from))
    return float(track.t_s[within[0]]) if within.size else None
