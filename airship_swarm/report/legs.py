"""The legs of the lead's mission and when the lead reached each waypoint (docs/report.md, "Legs").

The nav waypoints of ``scenario.mission_plan()`` (MAV_CMD_NAV_WAYPOINT items with a position),
in order, in the local NED frame of the scenario origin. Leg k runs from waypoint k-1 to
waypoint k; leg 0 from where the lead was when its mission started (ArduPilot and PX4 fly a
mission's first leg from the position the mission began at; without a flight, the lead's start
position).
The turn at waypoint k is the signed course change from leg k to leg k+1 (> 0: to the right).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as _mav

from airship_common.tlog import MSG_MISSION_CURRENT, FlightLog
from airship_swarm.report.course import wrap_pi
from airship_swarm.scenario import Scenario
from ground_station.mission_files import GLOBAL_FRAMES, MAV_CMD_NAV_WAYPOINT, geodetic_to_local

_AMSL_FRAMES = (0, 5)  # MAV_FRAME_GLOBAL, MAV_FRAME_GLOBAL_INT: altitude AMSL


@dataclass(frozen=True)
class Leg:
    """Leg ``index`` of the lead's mission, from start_ne_m to waypoint ``index`` at end_ne_m
    (m, north/east of the origin).

    item_index: the waypoint's index in scenario.mission_plan().items. course_rad: direction of
    the leg (rad, clockwise from north; a leg shorter than 1 cm keeps the previous leg's).
    length_m: its length. acceptance_radius_m: the waypoint's (item param2, else the mission's
    default). turn_rad: signed course change at the waypoint onto the next leg, in [-pi, pi)
    (> 0 = right), None for the last leg."""

    index: int
    item_index: int
    start_ne_m: tuple[float, float]
    end_ne_m: tuple[float, float]
    course_rad: float
    length_m: float
    acceptance_radius_m: float
    turn_rad: float | None

    def cross_track_m(self, p_ned_m: np.ndarray) -> np.ndarray:
        """Signed horizontal distance (m) of points (n, >=2: north, east, ...) from the leg's
        line, > 0 to the right of its direction."""
        p = np.atleast_2d(np.asarray(p_ned_m, dtype=float))
        dn, de = p[:, 0] - self.start_ne_m[0], p[:, 1] - self.start_ne_m[1]
        return -dn * math.sin(self.course_rad) + de * math.cos(self.course_rad)


def _waypoint_ne(scenario: Scenario, it) -> tuple[float, float] | None:
    if it.command != MAV_CMD_NAV_WAYPOINT or it.frame not in GLOBAL_FRAMES:
        return None
    if it.x == 0 and it.y == 0:  # "the current position": no fixed point to fly a leg to
        return None
    if it.frame in _AMSL_FRAMES:
        n, e, _ = it.local_neu(scenario.origin.geo)
    else:  # relative/terrain altitude: the horizontal position does not depend on it
        n, e, _ = geodetic_to_local(scenario.origin.geo, it.lat_deg, it.lon_deg,
                                    scenario.origin.alt_m)
    return (n, e)


def mission_legs(scenario: Scenario,
                 start_ne_m: tuple[float, float] | None = None) -> tuple[Leg, ...]:
    """The legs of the lead's mission (module docstring); leg 0 from start_ne_m (m, north/east:
    the lead's position at the mission start), else from the lead's configured start."""
    start = scenario.airship(scenario.lead_id).start
    prev = start_ne_m if start_ne_m is not None else (start.north_m, start.east_m)
    raw: list[tuple[int, tuple[float, float], tuple[float, float], float]] = []
    for k, it in enumerate(scenario.mission_plan().items):
        ne = _waypoint_ne(scenario, it)
        if ne is None:
            continue
        r = it.param2 if math.isfinite(it.param2) and it.param2 > 0 else \
            scenario.mission.acceptance_radius_m
        raw.append((k, prev, ne, float(r)))
        prev = ne
    courses: list[float] = []
    for _, a, b, _ in raw:
        dn, de = b[0] - a[0], b[1] - a[1]
        if math.hypot(dn, de) < 0.01:
            courses.append(courses[-1] if courses else start.yaw_rad)
        else:
            courses.append(math.atan2(de, dn))
    legs = []
    for j, (k, a, b, r) in enumerate(raw):
        turn = float(wrap_pi(courses[j + 1] - courses[j])) if j + 1 < len(raw) else None
        legs.append(Leg(j, k, a, b, courses[j], math.dist(a, b), r, turn))
    return tuple(legs)


@dataclass(frozen=True)
class WaypointTime:
    """When the lead reached waypoint ``index`` (= the index of the leg ending there).

    seq: the item's seq as the lead's FC numbers it. reported_s: sim time of its
    MISSION_ITEM_REACHED (None: never reported). t_s: the time the report uses for the corner:
    reported_s; else the first MISSION_CURRENT naming a later item (or the mission COMPLETE) after
    the previous waypoint's time; else, when a later waypoint was reported (the lead went past),
    the lead's closest approach (horizontal) to it between the previous waypoint's time and the
    next reported one; else None. source says
    which: "MISSION_ITEM_REACHED", "MISSION_CURRENT", "closest approach", "none".
    closest_m: the lead's smallest horizontal distance to it over that stretch (m)."""

    index: int
    seq: int
    reported_s: float | None
    t_s: float | None
    source: str
    closest_m: float | None


def waypoint_times(legs: Sequence[Leg], lead: FlightLog, reached: dict[int, float],
                   seq_offset: int, t_from_s: float, t_to_s: float) -> tuple[WaypointTime, ...]:
    """When the lead reached each leg's waypoint (WaypointTime). reached: FC seq -> sim time of
    its first MISSION_ITEM_REACHED; t_from_s..t_to_s: the stretch of the flight searched (the
    mission's start to its end, or the last sample)."""
    current = [(ev.t_s, int(ev.msg.seq), int(getattr(ev.msg, "mission_state", 0)))
               for ev in lead.events if ev.msg.get_msgId() == MSG_MISSION_CURRENT]
    track = lead.track
    out: list[WaypointTime] = []
    t_prev = t_from_s
    for j, leg in enumerate(legs):
        seq = leg.item_index + seq_offset
        rep = reached.get(seq)
        later = [reached[x.item_index + seq_offset] for x in legs[j + 1:]
                 if x.item_index + seq_offset in reached]
        t_next = later[0] if later else t_to_s
        sel = (track.t_s >= t_prev) & (track.t_s <= max(t_next, t_prev))
        closest = None
        t_close = None
        if np.any(sel):
            d = np.hypot(track.p_ned_m[sel, 0] - leg.end_ne_m[0],
                         track.p_ned_m[sel, 1] - leg.end_ne_m[1])
            i = int(np.argmin(d))
            closest, t_close = float(d[i]), float(track.t_s[sel][i])
        if rep is not None:
            t, src = rep, "MISSION_ITEM_REACHED"
        else:
            passed = [tc for tc, s, state in current if tc >= t_prev and
                      (s > seq or state == _mav.MISSION_STATE_COMPLETE)]
            if passed:
                t, src = passed[0], "MISSION_CURRENT"
            elif t_close is not None and later:
                t, src = t_close, "closest approach"
            else:
                t, src = None, "none"
        out.append(WaypointTime(j, seq, rep, t, src, closest))
        if t is not None:
            t_prev = max(t_prev, t)
    return tuple(out)



def track_course_at(legs: Sequence[Leg], times: Sequence[WaypointTime], t_s: np.ndarray) -> np.ndarray:
    """The course (rad) of the leg the lead flies at each sim time t_s: leg k from when it
    reached waypoint k-1 (the mission start for leg 0) until it reached waypoint k; after the
    last waypoint the last leg's; the formation's frame, as the lead's module lays its followers'
    places out on it (docs/navigation.md section 8)."""
    t = np.asarray(t_s, dtype=float)
    out = np.full(t.shape, legs[-1].course_rad if legs else np.nan)
    start = -np.inf
    for leg, wt in zip(legs, times):
        end = np.inf if wt.t_s is None else wt.t_s
        out[(t >= start) & (t < end)] = leg.course_rad
        if wt.t_s is None:
            break
        start = end
    return out
