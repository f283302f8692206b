"""The lead's turn windows and the followers' turn transients (docs/report.md, "Turn windows").

A corner of the mission (a waypoint whose turn |turn_rad| >= MIN_TURN_DEG) opens a window on the
lead's actual track:

- it **begins** at the last sample, at or before the lead reaches the corner (legs.WaypointTime)
  and not before the previous corner's window ended, at which the lead's smoothed ground course
  (course.ground_course) is within the start tolerance of the incoming leg's course: the
  scenario's bearing bound (success.bearing_error_max_deg), searched back at most TURN_LEAD_S
  from the last sample within TURN_COURSE_TOLERANCE_DEG. The formation's frame (the lead's
  path course) turns on its fly-by arc before the lead's own course follows; with the start at
  15 deg, followers exactly on their turning places showed 8.6 deg of bearing error against the
  incoming leg before the window opened (v5_square);
- it **ends** at the first sample from the corner on, before the next waypoint is reached, from
  which for TURN_DWELL_S the course is within TURN_COURSE_TOLERANCE_DEG of the outgoing leg's
  course and the lead within the corner's acceptance radius of the outgoing leg's line (it has
  settled on that leg). If it never does, the window is unsettled and ends where the next
  corner's window begins (or at the end of the mission).

The tolerance lies above the wander of the smoothed course on flown straight legs: within
10.5 deg of the leg's course on paper_fig8 (Dryden turbulence, its obstacle avoided), within
5.5 deg on an established leg in a 1 m/s crosswind with turbulence, within 2 deg in calm air;
so turbulence neither holds a window open nor moves its start. A window opens only at a corner,
so none opens on a straight mission.
Formation errors are not judged in a window nor for success.turn_settle_s after it; each
follower's transient is reported instead (FollowerTurn).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from airship_common.tlog import TrackSeries
from airship_swarm.report.course import COURSE_SMOOTHING_S, GroundCourse, wrap_pi
from airship_swarm.report.legs import Leg, WaypointTime

MIN_TURN_DEG = 10.0
"""Smallest |course change| (deg) at a waypoint that opens a turn window."""

TURN_COURSE_TOLERANCE_DEG = 15.0
"""How close (deg) the smoothed ground course must be to a leg's course to count as on it."""

TURN_LEAD_S = 20.0
"""How far back (s) from where its course is TURN_COURSE_TOLERANCE_DEG off the incoming leg a
turn window's start may move to where it is within the bearing bound: a turn at the formation
rate (3 deg/s) needs 5 s for 15 deg and the lead's course lags its path's a few s more, so a
weave of the course on the leg cannot move the start further."""

def start_tolerance_deg(bearing_error_max_deg: float) -> float:
    """The turn-start tolerance (deg) of a scenario whose bearing bound is bearing_error_max_deg:
    that bound, at most TURN_COURSE_TOLERANCE_DEG."""
    return min(TURN_COURSE_TOLERANCE_DEG, bearing_error_max_deg)


TURN_DWELL_S = 10.0
"""How long (s) the lead must stay on the outgoing leg for a window to end."""

SETTLE_DWELL_S = 10.0
"""How long (s) a follower's errors must stay within the bounds to count as settled."""


@dataclass(frozen=True)
class FollowerTurn:
    """One follower through one turn window.

    leader_id: its leader at the window's start. peak_distance_pct, peak_bearing_deg: largest
    |e_l| (% of l_d) and |e_b| (deg) from the window's start to turn_settle_s after its end, or
    to the next window's start if that comes first (None without samples). settling_time_s:
    from the window's end to the first sample from which |e_l| and |e_b| stay within the
    scenario's bounds for SETTLE_DWELL_S, all before the next event (the next window, formation
    switch, final approach or the end of the errors); None if they do not. settled_at_s: that
    sample's time."""

    follower_id: int
    leader_id: int | None
    samples: int
    peak_distance_pct: float | None
    peak_bearing_deg: float | None
    settling_time_s: float | None
    settled_at_s: float | None


@dataclass(frozen=True)
class TurnWindow:
    """The lead's turn at waypoint ``waypoint`` (module docstring); times are sim s.

    turn_deg: the planned course change (> 0 right). t_corner_s, corner_source: when the lead
    reached the corner and how that is known (legs.WaypointTime). t_start_s, t_end_s: the window.
    settled: the lead settled on the outgoing leg (else t_end_s is where the next window begins,
    or the mission's end). course_change_deg: the lead's smoothed course (unwrapped) at the end
    of the dwell that closed the window (at t_end_s when unsettled) minus half a smoothing width
    before t_start_s; course_swept_deg: the range (max - min) of that course in between.
    followers: each follower's transient."""

    index: int
    waypoint: int
    seq: int
    turn_deg: float
    t_corner_s: float
    corner_source: str
    t_start_s: float
    t_end_s: float
    settled: bool
    course_change_deg: float
    course_swept_deg: float
    followers: tuple[FollowerTurn, ...] = ()


def _on_leg(leg: Leg, course: GroundCourse, track: TrackSeries, near_m: float | None,
            tolerance_deg: float = TURN_COURSE_TOLERANCE_DEG) -> np.ndarray:
    """Per lead sample: course within tolerance_deg of the leg's (and within near_m of its
    line when given)."""
    tol = math.radians(tolerance_deg)
    ok = np.abs(wrap_pi(course.course_rad - leg.course_rad)) <= tol
    if near_m is not None:
        ok &= np.abs(leg.cross_track_m(track.p_ned_m)) <= near_m
    return ok


def _first_dwell(t: np.ndarray, ok: np.ndarray, i0: int, i1: int, dwell_s: float) -> int | None:
    """First index i in [i0, i1) from which ok holds at every sample up to t[i] + dwell_s (and
    the samples reach that far)."""
    i = i0
    n = t.size
    while i < i1:
        if not ok[i]:
            i += 1
            continue
        j = i
        while j + 1 < n and ok[j + 1] and t[j + 1] <= t[i] + dwell_s + 1e-9:
            j += 1
        if t[j] >= t[i] + dwell_s - 1e-9:
            return i
        i = j + 1
    return None


def turn_windows(legs: Sequence[Leg], times: Sequence[WaypointTime], course: GroundCourse,
                 track: TrackSeries, t_from_s: float, t_to_s: float,
                 start_tolerance_deg: float = TURN_COURSE_TOLERANCE_DEG) -> tuple[TurnWindow, ...]:
    """The lead's turn windows (module docstring) between t_from_s (mission start) and t_to_s
    (mission end, else the lead's last sample); start_tolerance_deg: the start tolerance (deg,
    at most TURN_COURSE_TOLERANCE_DEG)."""
    t = track.t_s
    out: list[TurnWindow] = []
    lo = t_from_s              # no window begins before this
    pending: dict | None = None  # an unsettled window waiting for the next one's start

    def close(fields: dict, t_end: float) -> None:
        # Measured from half a smoothing width before the start (the average does not see the
        # turn yet) to the end of the dwell that closed the window (on the outgoing leg).
        a = max(fields["t_start_s"] - 0.5 * COURSE_SMOOTHING_S, float(t[0]))
        b = min(t_end + TURN_DWELL_S, float(t[-1])) if fields["settled"] else t_end
        sel = (t >= a) & (t <= b)
        c = course.course_rad[sel]
        swept = float(np.ptp(c)) if c.size else 0.0
        c0, c1 = course.at(np.array([a, b]))
        out.append(TurnWindow(index=len(out), t_end_s=t_end,
                              course_change_deg=math.degrees(float(c1 - c0)),
                              course_swept_deg=math.degrees(swept), **fields))

    for k, leg in enumerate(legs[:-1]):
        wt = times[k]
        if wt.t_s is None:
            break  # never got there: no later corner either
        t_c = wt.t_s
        if leg.turn_rad is None or abs(leg.turn_rad) < math.radians(MIN_TURN_DEG):
            lo = max(lo, t_c)
            continue
        nxt = legs[k + 1]
        on_in = _on_leg(leg, course, track, None)
        before = np.flatnonzero((t >= lo) & (t <= t_c) & on_in)
        t_start = float(t[before[-1]]) if before.size else lo
        tight = _on_leg(leg, course, track, None, start_tolerance_deg)
        near = np.flatnonzero((t >= max(lo, t_start - TURN_LEAD_S)) & (t <= t_start) & tight)
        if near.size:
            t_start = float(t[near[-1]])
        if pending is not None:
            close(pending, t_start)
            pending = None
        t_next = times[k + 1].t_s if times[k + 1].t_s is not None else t_to_s
        on_out = _on_leg(nxt, course, track, leg.acceptance_radius_m)
        i0 = int(np.searchsorted(t, max(t_c, t_start), side="left"))
        i1 = int(np.searchsorted(t, t_next, side="left"))
        i_end = _first_dwell(t, on_out, i0, i1, TURN_DWELL_S)
        fields = {"waypoint": k, "seq": wt.seq, "turn_deg": math.degrees(leg.turn_rad),
                  "t_corner_s": t_c, "corner_source": wt.source, "t_start_s": t_start,
                  "settled": i_end is not None}
        if i_end is not None:
            close(fields, float(t[i_end]))
            lo = float(t[i_end])
        else:
            pending = fields
            lo = max(lo, t_c)
    if pending is not None:
        close(pending, max(t_to_s, pending["t_start_s"]))
    return tuple(out)


def excluded_intervals(windows: Sequence[TurnWindow], settle_s: float) -> list[tuple[float, float]]:
    """(from, to) sim s over which formation errors are not judged: each window and settle_s
    after it."""
    return [(w.t_start_s, w.t_end_s + settle_s) for w in windows]


def _settled_from(t: np.ndarray, ok: np.ndarray, t0: float, t_stop: float) -> int | None:
    """First index of a sample at or after t0 from which ok holds for SETTLE_DWELL_S, the dwell
    ending before t_stop."""
    i0 = int(np.searchsorted(t, t0 - 1e-9, side="left"))
    i1 = int(np.searchsorted(t, t_stop, side="left"))
    within = ok.copy()
    within[i1:] = False  # nothing after the next event counts
    return _first_dwell(t, within, i0, i1, SETTLE_DWELL_S)


class FollowerErrors(Protocol):
    """A follower's errors over time (analysis.ErrorSeries): sim s, % of l_d, deg."""

    t_s: np.ndarray
    distance_pct: np.ndarray
    bearing_deg: np.ndarray


def follower_turns(windows: Sequence[TurnWindow], errors: Mapping[int, FollowerErrors],
                   leaders: Mapping[int, Sequence[tuple[float, float, int]]],
                   events_s: Sequence[float], tol_distance_pct: float, tol_bearing_deg: float,
                   settle_s: float) -> tuple[TurnWindow, ...]:
    """The windows with each follower's transient (FollowerTurn) filled in.

    errors: follower id -> its ErrorSeries (analysis.ErrorSeries: t_s, distance_pct,
    bearing_deg). leaders: follower id -> [(t_start, t_end, leader id)] of its segments.
    events_s: sim times after which a settling is no longer looked for (formation switches,
    final approach, mission end); the next window's start is one too."""
    out = []
    starts = [w.t_start_s for w in windows]
    for j, w in enumerate(windows):
        stops = [s for s in list(events_s) + starts[j + 1:] if s > w.t_end_s]
        t_stop = min(stops, default=math.inf)
        t_peak = min([w.t_end_s + settle_s, *starts[j + 1:j + 2]])  # not into the next turn
        recs = []
        for fid in sorted(errors):
            es = errors[fid]
            t = es.t_s
            if t.size == 0:
                continue
            sel = (t >= w.t_start_s) & (t < t_peak)
            ok = (np.abs(es.distance_pct) <= tol_distance_pct) & \
                 (np.abs(es.bearing_deg) <= tol_bearing_deg)
            i = _settled_from(t, ok, w.t_end_s, min(t_stop, float(t[-1]) + 1e-6))
            leader = next((lid for a, b, lid in leaders.get(fid, ()) if a <= w.t_start_s < b), None)
            any_ = bool(sel.any())
            recs.append(FollowerTurn(
                follower_id=fid,
                leader_id=leader,
                samples=int(np.count_nonzero(sel)),
                peak_distance_pct=float(np.max(np.abs(es.distance_pct[sel]))) if any_ else None,
                peak_bearing_deg=float(np.max(np.abs(es.bearing_deg[sel]))) if any_ else None,
                settling_time_s=None if i is None else float(t[i] - w.t_end_s),
                settled_at_s=None if i is None else float(t[i]),
            ))
        out.append(dataclasses.replace(w, followers=tuple(recs)))
    return tuple(out)


def turn_line(w: TurnWindow) -> str:
    """One line per turn for the printed report."""
    head = (f"turn {w.index} at waypoint {w.waypoint} (t {w.t_corner_s:.1f} s): planned "
            f"{w.turn_deg:+.0f} deg, lead {w.course_change_deg:+.0f} deg in "
            f"{w.t_start_s:.1f}-{w.t_end_s:.1f} s" + ("" if w.settled else " (never settled on "
                                                      "the next leg)"))
    parts = []
    for f in w.followers:
        if f.peak_distance_pct is None:
            continue
        st = ("never settled" if f.settling_time_s is None
              else f"settled {f.settling_time_s:.1f} s after")
        parts.append(f"A{f.follower_id} peak {f.peak_distance_pct:.1f} % / "
                     f"{f.peak_bearing_deg:.1f} deg, {st}")
    return head + ("; " + "; ".join(parts) if parts else "")

