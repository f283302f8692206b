"""The run report's numbers, computed from the airships' .tlog files only (docs/report.md).

Pure analysis: :func:`analyse` takes the scenario and one :class:`airship_common.tlog.FlightLog`
per airship and returns a :class:`Report`; files are written by ``airship_swarm.report``.

Symbols (paper Sec. 3, autopilot/formation.py): for a follower F of leader L in the active
formation row (l_d, dgamma_d, dh),

    l      = horizontal distance F -> L                       (m)
    gamma  = NED bearing from F to L, atan2(e_L - e_F, n_L - n_F) (rad, clockwise from north)
    e_l    = l - l_d                                           distance error (m)
    e_b    = wrap((psi_L - gamma) - dgamma_d)                  bearing error (rad, (-pi, pi])
    e_h    = (h_F - h_L) - dh                                  altitude error (m)

In formation F flies the leader's heading psi_L and sees L at gamma = psi_L - dgamma_d, so
e_b = 0 exactly on the slot's bearing line. With success.bearing_reference "course" psi_L is the
leader's smoothed ground course instead (course.course_or_heading); with "track" the course of
the lead's current leg, for every leader (the formation's frame, legs.track_course_at). Errors are evaluated at the
follower's samples with the leader's position and heading interpolated linearly to those
instants.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as _mav

from airship_common.mavlink_ids import GCS_SYSTEM_ID, MAV_CMD_FORMATION_SWITCH
from airship_common.tlog import (
    MSG_MISSION_CURRENT,
    MSG_MISSION_ITEM_REACHED,
    MSG_STATUSTEXT,
    FlightLog,
    TrackSeries,
)
from airship_swarm.report.course import course_or_heading, ground_course, wrap_pi
from airship_swarm.report.criterion import Criterion
from airship_swarm.report.cross_track import (
    LegCrossTrack,
    lead_cross_track,
    lead_cross_track_criterion,
)
from airship_swarm.report.lead_mission import final_approach_s, lead_mission
from airship_swarm.report.legs import Leg, track_course_at
from airship_swarm.report.obstacles import (
    ObstacleClearance,
    away_from_obstacles,
    clearances,
    hull_half_length_m,
)
from airship_swarm.report.turns import (
    TurnWindow,
    excluded_intervals,
    follower_turns,
)
from airship_swarm.report.waypoints import WaypointPass, waypoint_passes, waypoints_criterion
from airship_swarm.scenario import Scenario
from autopilot.formation import FormationRow

_NAV_WAYPOINT = _mav.MAV_CMD_NAV_WAYPOINT
_FORMATION_TEXT = re.compile(r"formation switch\s+(-?\d+)", re.IGNORECASE)
_COMPLETE_TEXT = re.compile(r"mission complete", re.IGNORECASE)
_NAV_COMMANDS = frozenset({16, 17, 18, 19, 20, 21, 22, 31})


# ------------------------------------------------------------------------------------------------
# Result types
# ------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ErrorStats:
    """Formation errors over a set of samples; None when the set is empty.

    samples: number of follower samples. Distance error e_l (m and % of l_d), bearing error e_b
    (deg), altitude error e_h (m): RMS and maximum of the absolute value."""

    samples: int
    rms_distance_m: float | None = None
    max_distance_m: float | None = None
    rms_distance_pct: float | None = None
    max_distance_pct: float | None = None
    rms_bearing_deg: float | None = None
    max_bearing_deg: float | None = None
    rms_altitude_m: float | None = None
    max_altitude_m: float | None = None

    @classmethod
    def of(cls, e_l: np.ndarray, e_b: np.ndarray, e_h: np.ndarray, l_d_m: float) -> ErrorStats:
        n = int(e_l.shape[0])
        if n == 0:
            return cls(0)

        def rms(x: np.ndarray) -> float:
            return float(np.sqrt(np.mean(np.square(x))))

        def mx(x: np.ndarray) -> float:
            return float(np.max(np.abs(x)))

        return cls(
            samples=n,
            rms_distance_m=rms(e_l),
            max_distance_m=mx(e_l),
            rms_distance_pct=100.0 * rms(e_l) / l_d_m,
            max_distance_pct=100.0 * mx(e_l) / l_d_m,
            rms_bearing_deg=math.degrees(rms(e_b)),
            max_bearing_deg=math.degrees(mx(e_b)),
            rms_altitude_m=rms(e_h),
            max_altitude_m=mx(e_h),
        )


@dataclass(frozen=True)
class FollowerSegment:
    """One follower during one formation segment.

    leader_id, l_d_m, dgamma_d_deg, dh_m: its row of the segment's formation.
    t_start_s, t_end_s: the segment (sim s). samples: follower samples with a leader sample
    around them.
    settling_time_s: time (s) from the segment start to the first sample from which e_l and e_b
    both stay within the scenario's tolerances until the segment end (None: never settled);
    settled_at_s the sim time of that sample.
    whole: errors over the whole segment; settled: from settled_at_s on (None-valued when never
    settled); judged: over the samples the success criteria judge (after the settle allowance,
    away from obstacles; judged_from_s is the first of them, None if none).
    distance_ok / bearing_ok: the judged samples are all within tolerance (True when none).
    """

    follower_id: int
    leader_id: int
    l_d_m: float
    dgamma_d_deg: float
    dh_m: float
    t_start_s: float
    t_end_s: float
    samples: int
    settling_time_s: float | None
    settled_at_s: float | None
    whole: ErrorStats
    settled: ErrorStats
    judged: ErrorStats
    judged_from_s: float | None
    distance_ok: bool
    bearing_ok: bool


@dataclass(frozen=True)
class Segment:
    """The time during which one formation was active: from mission start or a switch reached
    by the lead, to the next switch or the mission's end (sim s)."""

    index: int
    formation_index: int
    formation_name: str
    t_start_s: float
    t_end_s: float
    followers: tuple[FollowerSegment, ...]


@dataclass(frozen=True)
class MissionEvent:
    """A mission event of the lead: kind "start", "item_reached", "formation_switch",
    "complete"; seq as the FC numbers it; formation_index for switches; t_s sim time."""

    kind: str
    t_s: float
    seq: int | None = None
    formation_index: int | None = None


@dataclass(frozen=True)
class MissionTimeline:
    """The lead's mission in sim time. start_s: the earlier of the first MISSION_CURRENT with
    state ACTIVE and the first MISSION_ITEM_REACHED (else the lead's first sample; start_source
    says which). end_s: mission completed (last item reached,
    "mission complete" or MISSION_CURRENT state COMPLETE), None if never. seq_offset: FC seq minus
    the index in scenario.mission_plan().items (1 when the FC keeps home in slot 0: ArduPilot)."""

    start_s: float
    start_source: str
    end_s: float | None
    completed: bool
    duration_s: float | None
    seq_offset: int
    events: tuple[MissionEvent, ...]
    final_approach_s: float | None = None
    """First sim time at which the lead is within success.ignore_errors_final_approach_m
    (horizontal) of its final waypoint; formation errors are not judged from then on. None when
    the criterion is not set or the lead never got that close."""


@dataclass(frozen=True)
class Separation:
    """Smallest 3-D distance (m) between airship centres: overall and per pair, with the time.
    min_hull_gap_m: the smallest over pairs of (pair minimum - half of each hull length), a
    conservative gap between the hulls (negative: they may have touched)."""

    min_m: float | None
    t_s: float | None
    ids: tuple[int, int] | None
    pairs: tuple[tuple[int, int, float, float], ...]  # (a, b, min_m, t_s)
    min_hull_gap_m: float | None = None


@dataclass(frozen=True)
class LeadResult:
    """The lead and its final target (the mission's last waypoint). Distances are horizontal (m):
    at the lead's last sample (final, judged against lead_target_radius_m), at mission end, and
    the smallest over the flight."""

    lead_id: int
    target_ned_m: tuple[float, float, float]
    final_distance_m: float | None
    end_distance_m: float | None
    min_distance_m: float | None
    reached: bool


@dataclass(frozen=True)
class AirshipData:
    """What was read from one airship's tlog."""

    id: int
    tlog: str | None
    samples: int
    t_first_s: float | None
    t_last_s: float | None
    max_gap_s: float | None
    psi_source: str
    bad_frames: int
    truncated_tail_bytes: int


@dataclass(frozen=True)
class ErrorSeries:
    """One follower's errors over the flight, for the plots: per sample t_s, segment index, e_l in
    % of l_d, e_b (deg), e_h (m), judged mask."""

    follower_id: int
    t_s: np.ndarray
    segment: np.ndarray
    distance_pct: np.ndarray
    bearing_deg: np.ndarray
    altitude_m: np.ndarray
    judged: np.ndarray


@dataclass(frozen=True)
class Report:
    """The run report (docs/report.md). ``passed``: every criterion passed. ``turns``: the
    lead's turn windows with each follower's transient; ``lead_legs``: the lead's cross-track
    error per leg and ``legs`` their lines (leg 0 from the lead's position at the mission start);
    ``waypoints``: each waypoint reached / orbited. ``tracks`` and ``errors``
    carry the time series for the plots; they are not written to metrics.json."""

    scenario: str
    passed: bool
    criteria: tuple[Criterion, ...]
    segments: tuple[Segment, ...]
    mission: MissionTimeline
    separation: Separation
    obstacles: tuple[ObstacleClearance, ...]
    lead: LeadResult
    airships: tuple[AirshipData, ...]
    warnings: tuple[str, ...]
    turns: tuple[TurnWindow, ...] = ()
    lead_legs: tuple[LegCrossTrack, ...] = ()
    legs: tuple[Leg, ...] = ()
    waypoints: tuple[WaypointPass, ...] = ()
    tracks: Mapping[int, TrackSeries] = field(repr=False, default_factory=dict)
    errors: Mapping[int, ErrorSeries] = field(repr=False, default_factory=dict)
    metrics_path: Path | None = None
    plots: Mapping[str, Path] = field(default_factory=dict)

    def criterion(self, name: str) -> Criterion:
        for c in self.criteria:
            if c.name == name:
                return c
        raise KeyError(f"no criterion {name!r}; have {[c.name for c in self.criteria]}")

    @property
    def failed(self) -> tuple[str, ...]:
        """Names of the criteria that failed."""
        return tuple(c.name for c in self.criteria if not c.passed)


# ------------------------------------------------------------------------------------------------
# Mission timeline and segments
# ------------------------------------------------------------------------------------------------


def _timeline(scenario: Scenario, lead: FlightLog, warnings: list[str]) -> MissionTimeline:
    items = scenario.mission_plan().items
    n_items = len(items)
    # ArduPilot keeps home in mission slot 0 (docs/mavlink.md, "ArduPilot numbering"): its items
    # are numbered from 1. MISSION_CURRENT.total leaves home out (ArduPilot 4.4 on, this FC);
    # one more item is what older ArduPilot counted.
    offset = 1 if lead.autopilot == _mav.MAV_AUTOPILOT_ARDUPILOTMEGA else 0
    for ev in lead.events:
        if ev.msg.get_msgId() == MSG_MISSION_CURRENT and getattr(ev.msg, "total", 0) > 0:
            if int(ev.msg.total) - n_items not in (0, offset):
                warnings.append(
                    f"lead reports {ev.msg.total} mission items, the scenario plans {n_items}"
                )
            break
    last_nav = max(
        (k for k, it in enumerate(items) if it.command in _NAV_COMMANDS), default=n_items - 1
    )
    start_s: float | None = None
    end_s: float | None = None
    reached: dict[int, float] = {}
    texts: list[tuple[float, int]] = []
    events: list[MissionEvent] = []
    for ev in lead.events:
        mid = ev.msg.get_msgId()
        if mid == MSG_MISSION_CURRENT:
            state = int(getattr(ev.msg, "mission_state", 0))
            if start_s is None and state == _mav.MISSION_STATE_ACTIVE:
                start_s = ev.t_s
            if state == _mav.MISSION_STATE_COMPLETE and start_s is not None and end_s is None:
                end_s = ev.t_s
        elif mid == MSG_MISSION_ITEM_REACHED:
            seq = int(ev.msg.seq)
            if seq not in reached:
                reached[seq] = ev.t_s
        elif mid == MSG_STATUSTEXT:
            text = ev.msg.text if isinstance(ev.msg.text, str) else ev.msg.text.decode()
            m = _FORMATION_TEXT.search(text)
            if m:
                texts.append((ev.t_s, int(m.group(1))))
            elif _COMPLETE_TEXT.search(text) and end_s is None:
                end_s = ev.t_s
    first_t = float(lead.track.t_s[0]) if len(lead.track) else 0.0
    # MISSION_CURRENT is streamed (1 Hz) and sent at once only when the current item changes, so
    # its ACTIVE state can lag the start by a stream period; the first item reached (a leading
    # do-item is reached at the very first mission step) may tell the start earlier.
    first_reached = min(reached.values()) if reached else None
    source = "MISSION_CURRENT"
    if first_reached is not None and (start_s is None or first_reached < start_s):
        start_s = first_reached
        source = "MISSION_ITEM_REACHED"
    if start_s is None:
        start_s = first_t
        source = "first sample"
        warnings.append("no mission start in the lead's tlog (no MISSION_CURRENT with state "
                        "ACTIVE, no MISSION_ITEM_REACHED): segment 0 starts at its first sample")
    events.append(MissionEvent("start", start_s))
    switches: list[MissionEvent] = []
    for seq, t in sorted(reached.items(), key=lambda kv: kv[1]):
        k = seq - offset
        item = items[k] if 0 <= k < n_items else None
        events.append(MissionEvent("item_reached", t, seq))
        if item is not None and item.command == MAV_CMD_FORMATION_SWITCH:
            switches.append(MissionEvent("formation_switch", t, seq, int(item.param1)))
        if k == last_nav and (end_s is None or t < end_s):
            end_s = t
    if not switches and texts:
        warnings.append("formation switches taken from STATUSTEXT (no MISSION_ITEM_REACHED of a "
                        "formation-switch item)")
        switches = [MissionEvent("formation_switch", t, None, k) for t, k in texts]
    elif texts:
        by_text = [k for _, k in texts]
        by_seq = [s.formation_index for s in switches]
        if by_text != by_seq:
            warnings.append(f"formation switches disagree: MISSION_ITEM_REACHED maps to {by_seq}, "
                            f"STATUSTEXT says {by_text}; using MISSION_ITEM_REACHED")
    events.extend(switches)
    if end_s is not None:
        events.append(MissionEvent("complete", end_s))
    events.sort(key=lambda e: e.t_s)
    return MissionTimeline(
        start_s=start_s,
        start_source=source,
        end_s=end_s,
        completed=end_s is not None,
        duration_s=None if end_s is None else end_s - start_s,
        seq_offset=offset,
        events=tuple(events),
    )


def _segment_bounds(
    scenario: Scenario, timeline: MissionTimeline, t_last_s: float
) -> list[tuple[int, float, float]]:
    """(formation index, t_start, t_end) of every segment."""
    bounds: list[tuple[int, float]] = [(scenario.initial_formation_index, timeline.start_s)]
    for ev in timeline.events:
        if ev.kind == "formation_switch" and ev.formation_index is not None:
            if timeline.end_s is not None and ev.t_s >= timeline.end_s:
                continue
            bounds.append((ev.formation_index, max(ev.t_s, timeline.start_s)))
    t_end = timeline.end_s if timeline.end_s is not None else t_last_s
    out = []
    for j, (k, t0) in enumerate(bounds):
        t1 = bounds[j + 1][1] if j + 1 < len(bounds) else t_end
        if t1 > t0:
            out.append((k, t0, t1))
    return out


# ------------------------------------------------------------------------------------------------
# Formation errors
# ------------------------------------------------------------------------------------------------


def formation_errors(fol: TrackSeries, led: TrackSeries, row: FormationRow, t0: float = -np.inf,
                     t1: float = np.inf) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(t, p_f, e_l, e_b, e_h) of a follower track against its leader's over t0 <= t < t1 (sim s),
    at the follower's samples where the leader's track covers them: its position p_f (m, NED),
    distance error e_l = l - l_d (m), bearing error e_b = wrap((psi_L - gamma) - dgamma_d) (rad)
    and altitude error e_h = h_F - (h_L + dh) (m); see the module docstring."""
    sel = (fol.t_s >= t0) & (fol.t_s < t1)
    t = fol.t_s[sel]
    p_f = fol.p_ned_m[sel]
    p_l = led.p_ned_at(t)
    psi_l = led.psi_at(t)
    ok_rows = np.isfinite(p_l[:, 0]) & np.isfinite(psi_l)
    t, p_f, p_l, psi_l = t[ok_rows], p_f[ok_rows], p_l[ok_rows], psi_l[ok_rows]
    dn = p_l[:, 0] - p_f[:, 0]
    de = p_l[:, 1] - p_f[:, 1]
    gamma = np.arctan2(de, dn)
    e_l = np.hypot(dn, de) - row.l_d_m
    e_b = wrap_pi((psi_l - gamma) - row.dgamma_d_rad)
    e_h = (-p_f[:, 2] - (-p_l[:, 2])) - row.dh_m
    return t, p_f, e_l, e_b, e_h


def _follower_segment(
    scenario: Scenario,
    tracks: Mapping[int, TrackSeries],
    formation_index: int,
    seg_index: int,
    follower_id: int,
    t0: float,
    t1: float,
    final_approach_s: float | None,
    excluded: Sequence[tuple[float, float]] = (),
) -> tuple[FollowerSegment, ErrorSeries] | None:
    """One follower in one formation segment; errors are not judged over the ``excluded``
    (from, to) sim-s intervals (the lead's turn windows and the allowance after them)."""
    crit = scenario.success
    matrix = scenario.formation_matrices[formation_index]
    row = matrix[follower_id]
    fol = tracks.get(follower_id)
    led = tracks.get(row.leader_id)
    if fol is None or led is None:
        return None
    t, p_f, e_l, e_b, e_h = formation_errors(fol, led, row, t0, t1)

    tol_l = crit.distance_error_max_fraction * row.l_d_m
    tol_b = crit.bearing_error_max_rad
    within = (np.abs(e_l) <= tol_l) & (np.abs(e_b) <= tol_b)

    settled_idx: int | None = None
    if t.size and within[-1]:
        bad = np.flatnonzero(~within)
        settled_idx = int(bad[-1]) + 1 if bad.size else 0

    judged = t >= t0 + crit.settle_time_s
    if final_approach_s is not None:
        judged &= t < final_approach_s
    for a, b in excluded:
        judged &= (t < a) | (t >= b)
    chain = [aid for aid in matrix.chain_to_lead(follower_id) if aid in tracks]
    judged &= away_from_obstacles(
        scenario, t, [p_f if aid == follower_id else tracks[aid].p_ned_at(t) for aid in chain])

    def stats(mask: np.ndarray | slice) -> ErrorStats:
        return ErrorStats.of(e_l[mask], e_b[mask], e_h[mask], row.l_d_m)

    settled = stats(slice(settled_idx, None)) if settled_idx is not None else ErrorStats(0)
    jd = stats(judged)
    fs = FollowerSegment(
        follower_id=follower_id,
        leader_id=row.leader_id,
        l_d_m=row.l_d_m,
        dgamma_d_deg=math.degrees(row.dgamma_d_rad),
        dh_m=row.dh_m,
        t_start_s=t0,
        t_end_s=t1,
        samples=int(t.size),
        settling_time_s=None if settled_idx is None else float(t[settled_idx] - t0),
        settled_at_s=None if settled_idx is None else float(t[settled_idx]),
        whole=stats(slice(None)),
        settled=settled,
        judged=jd,
        judged_from_s=float(t[judged][0]) if np.any(judged) else None,
        distance_ok=bool(np.all(np.abs(e_l[judged]) <= tol_l)),
        bearing_ok=bool(np.all(np.abs(e_b[judged]) <= tol_b)),
    )
    series = ErrorSeries(
        follower_id=follower_id,
        t_s=t,
        segment=np.full(t.shape, seg_index),
        distance_pct=100.0 * e_l / row.l_d_m,
        bearing_deg=np.degrees(e_b),
        altitude_m=e_h,
        judged=judged,
    )
    return fs, series


def _concat_series(parts: Sequence[ErrorSeries]) -> ErrorSeries:
    return ErrorSeries(
        follower_id=parts[0].follower_id,
        t_s=np.concatenate([p.t_s for p in parts]),
        segment=np.concatenate([p.segment for p in parts]),
        distance_pct=np.concatenate([p.distance_pct for p in parts]),
        bearing_deg=np.concatenate([p.bearing_deg for p in parts]),
        altitude_m=np.concatenate([p.altitude_m for p in parts]),
        judged=np.concatenate([p.judged for p in parts]),
    )


# ------------------------------------------------------------------------------------------------
# Separation, clearance, lead
# ------------------------------------------------------------------------------------------------


def _separation(tracks: Mapping[int, TrackSeries]) -> Separation:
    ids = sorted(i for i, tr in tracks.items() if len(tr))
    pairs: list[tuple[int, int, float, float]] = []
    for j, a in enumerate(ids):
        for b in ids[j + 1 :]:
            best = (math.inf, math.nan)
            for x, y in ((a, b), (b, a)):  # both sample sets: no sample-phase blind spot
                tx = tracks[x]
                py = tracks[y].p_ned_at(tx.t_s)
                d = np.linalg.norm(py - tx.p_ned_m, axis=1)
                if np.any(np.isfinite(d)):
                    k = int(np.nanargmin(d))
                    if d[k] < best[0]:
                        best = (float(d[k]), float(tx.t_s[k]))
            if math.isfinite(best[0]):
                pairs.append((a, b, best[0], best[1]))
    if not pairs:
        return Separation(None, None, None, ())
    a, b, d, t = min(pairs, key=lambda p: p[2])
    return Separation(d, t, (a, b), tuple(pairs))


def _lead(scenario: Scenario, track: TrackSeries | None, timeline: MissionTimeline) -> LeadResult:
    target = scenario.final_target_ned_m()
    radius = scenario.success.lead_target_radius_m
    if track is None or not len(track):
        return LeadResult(scenario.lead_id, target, None, None, None, False)
    d = np.hypot(track.p_ned_m[:, 0] - target[0], track.p_ned_m[:, 1] - target[1])
    end_d = None
    if timeline.end_s is not None:
        p = track.p_ned_at(np.array([timeline.end_s]))[0]
        if np.isfinite(p[0]):
            end_d = float(math.hypot(p[0] - target[0], p[1] - target[1]))
    final = float(d[-1])
    return LeadResult(
        lead_id=scenario.lead_id,
        target_ned_m=tuple(float(x) for x in target),  # type: ignore[arg-type]
        final_distance_m=final,
        end_distance_m=end_d,
        min_distance_m=float(np.min(d)),
        reached=final <= radius,
    )


# ------------------------------------------------------------------------------------------------
# Criteria and the whole report
# ------------------------------------------------------------------------------------------------


def _criteria(
    scenario: Scenario,
    segments: Sequence[Segment],
    timeline: MissionTimeline,
    sep: Separation,
    clear: Sequence[ObstacleClearance],
    lead: LeadResult,
    airships: Sequence[AirshipData],
    turns: Sequence[TurnWindow] = (),
) -> list[Criterion]:
    s = scenario.success
    out: list[Criterion] = []

    missing = [a.id for a in airships if a.samples == 0]
    out.append(
        Criterion(
            "telemetry",
            not missing,
            float(len(airships) - len(missing)),
            float(len(airships)),
            "airships",
            ">=",
            "every airship's tlog has GLOBAL_POSITION_INT samples"
            + (f"; none for airship(s) {missing}" if missing else ""),
        )
    )

    followers = sorted({f.follower_id for seg in segments for f in seg.followers})
    expected = sorted(i for i in scenario.airship_ids if i != scenario.lead_id)
    never = [
        i
        for i in expected
        if not any(
            f.judged.samples for seg in segments for f in seg.followers if f.follower_id == i
        )
    ]
    for name, key, unit, limit, ok_attr in (
        ("distance_error", "max_distance_pct", "% of l_d", s.distance_error_max_pct, "distance_ok"),
        ("bearing_error", "max_bearing_deg", "deg", s.bearing_error_max_deg, "bearing_ok"),
    ):
        worst: tuple[float, FollowerSegment, Segment] | None = None
        bad: list[str] = []
        for seg in segments:
            for f in seg.followers:
                v = getattr(f.judged, key)
                if v is not None and (worst is None or v > worst[0]):
                    worst = (v, f, seg)
                if not getattr(f, ok_attr):
                    bad.append(f"airship {f.follower_id} in segment {seg.index} "
                               f"({seg.formation_name}): {v:.3g} {unit}")
        detail = (
            f"max |error| once settled (after {s.settle_time_s:g} s of each segment"
            + (f", not within {s.ignore_errors_near_obstacles_m:g} m of an obstacle"
               if s.ignore_errors_near_obstacles_m is not None and scenario.obstacles else "")
            + (f", not once the lead is within {s.ignore_errors_final_approach_m:g} m of its "
               "final waypoint" if s.ignore_errors_final_approach_m is not None else "")
            + (f", not in the lead's {len(turns)} turn window(s) nor {s.turn_settle_s:g} s after "
               "each" if turns else "")
            + ")"
        )
        if worst is not None:
            detail += (f"; worst: airship {worst[1].follower_id} in segment {worst[2].index} "
                       f"({worst[2].formation_name})")
        if bad:
            detail += "; exceeded by " + "; ".join(bad)
        if never:
            detail += ("; never judged (no samples after the settle allowance"
                       + (" outside the turn windows" if turns else "")
                       + f"): airship(s) {never}")
        if not followers and expected:
            detail += "; no follower data"
        out.append(
            Criterion(
                name,
                not bad and not never,
                None if worst is None else worst[0],
                limit,
                unit,
                "<=",
                detail,
            )
        )

    sep_detail = "3-D distance between airship centres"
    if sep.ids is not None:
        sep_detail += f"; closest: airships {sep.ids[0]} and {sep.ids[1]} at t = {sep.t_s:.1f} s"
    out.append(
        Criterion(
            "min_separation",
            sep.min_m is not None and sep.min_m >= s.min_separation_m,
            sep.min_m,
            s.min_separation_m,
            "m",
            ">=",
            sep_detail,
        )
    )

    out.append(
        Criterion(
            "lead_target",
            lead.reached,
            lead.final_distance_m,
            s.lead_target_radius_m,
            "m",
            "<=",
            f"horizontal distance of airship {lead.lead_id} at its last sample to the final "
            f"waypoint (N {lead.target_ned_m[0] + 0.0:.1f}, E {lead.target_ned_m[1] + 0.0:.1f})",
        )
    )

    done = timeline.end_s is not None and timeline.end_s <= s.max_sim_duration_s
    out.append(
        Criterion(
            "mission_completed",
            done,
            timeline.end_s,
            s.max_sim_duration_s,
            "s",
            "<=",
            "sim time at which the lead completed its mission"
            + ("" if timeline.completed else "; the mission never completed"),
        )
    )

    if s.min_obstacle_clearance_m is not None and scenario.obstacles:
        vals = [(c.min_clearance_m, c) for c in clear if c.min_clearance_m is not None]
        worst_c = min(vals, key=lambda v: v[0]) if vals else None
        detail = "distance from an airship centre to the obstacle surface"
        if worst_c is not None:
            c = worst_c[1]
            detail += (f"; closest: airship {c.airship_id} to obstacle {c.index}"
                       f"{f' ({c.name})' if c.name else ''} at t = {c.t_s:.1f} s")
        out.append(
            Criterion(
                "obstacle_clearance",
                worst_c is not None and worst_c[0] >= s.min_obstacle_clearance_m,
                None if worst_c is None else worst_c[0],
                s.min_obstacle_clearance_m,
                "m",
                ">=",
                detail,
            )
        )
    return out


def analyse(scenario: Scenario, logs: Mapping[int, FlightLog]) -> Report:
    """The report of one run from one FlightLog per airship id (missing airships fail the
    "telemetry" criterion). Pure: reads and writes no files."""
    warnings: list[str] = []
    tracks = {aid: log.track for aid, log in logs.items()}
    airships = []
    for aid in scenario.airship_ids:
        log = logs.get(aid)
        tr = log.track if log is not None else None
        n = len(tr) if tr is not None else 0
        airships.append(
            AirshipData(
                id=aid,
                tlog=str(log.path) if log is not None else None,
                samples=n,
                t_first_s=tr.t_span_s[0] if n else None,
                t_last_s=tr.t_span_s[1] if n else None,
                max_gap_s=tr.max_gap_s if n else None,
                psi_source=tr.psi_source if tr is not None else "none",
                bad_frames=log.stats.bad_frames if log is not None else 0,
                truncated_tail_bytes=log.stats.truncated_tail_bytes if log is not None else 0,
            )
        )
        if log is None:
            warnings.append(f"no tlog for airship {aid}")
        elif n and tr is not None and tr.max_gap_s > 2.0:
            warnings.append(f"airship {aid}: position samples up to {tr.max_gap_s:.2f} s apart "
                            "(sim time); errors between samples are interpolated")
        foreign = [i for i in (log.other_sysids if log is not None else ()) if i != GCS_SYSTEM_ID]
        if foreign and log is not None:
            # The GCS's own frames (sysid 255) are recorded too, as received; anything else is odd.
            warnings.append(f"{log.path.name}: messages of other system ids {foreign} ignored")

    lead_log = logs.get(scenario.lead_id)
    if lead_log is None:
        lead_log = FlightLog.empty(scenario.lead_id)
    timeline = _timeline(scenario, lead_log, warnings)
    t_last = max((a.t_last_s for a in airships if a.t_last_s is not None), default=timeline.start_s)
    if len(lead_log.track):
        t_last = float(lead_log.track.t_s[-1])
    t_to = timeline.end_s if timeline.end_s is not None else t_last
    reached = {ev.seq: ev.t_s for ev in timeline.events
               if ev.kind == "item_reached" and ev.seq is not None}
    lm = lead_mission(scenario, lead_log, reached, timeline.seq_offset, timeline.start_s, t_to)
    fa = final_approach_s(scenario, lead_log.track, lm, timeline.start_s)
    if fa is not None:
        timeline = dataclasses.replace(timeline, final_approach_s=fa)
    excluded = excluded_intervals(lm.windows, scenario.success.turn_settle_s)
    err_tracks = tracks
    if scenario.success.bearing_reference == "course":
        err_tracks = {aid: dataclasses.replace(tr, psi_rad=course_or_heading(tr, ground_course(tr)))
                      for aid, tr in tracks.items()}
    elif scenario.success.bearing_reference == "track" and lm.legs:
        err_tracks = {aid: dataclasses.replace(tr, psi_rad=np.unwrap(track_course_at(lm.legs, lm.times, tr.t_s)))
                      for aid, tr in tracks.items()}

    segments: list[Segment] = []
    parts: dict[int, list[ErrorSeries]] = {}
    names = scenario.formation_names
    for j, (k, t0, t1) in enumerate(_segment_bounds(scenario, timeline, t_last)):
        if not 0 <= k < len(names):
            warnings.append(f"formation index {k} reached at t = {t0:.1f} s is not in the scenario")
            continue
        fsegs = []
        for fid in scenario.formation_matrices[k].ids:
            if fid == scenario.lead_id:
                continue
            got = _follower_segment(
                scenario, err_tracks, k, j, fid, t0, t1, timeline.final_approach_s, excluded
            )
            if got is not None:
                fsegs.append(got[0])
                parts.setdefault(fid, []).append(got[1])
        segments.append(Segment(j, k, names[k], t0, t1, tuple(fsegs)))
    errors = {fid: _concat_series(p) for fid, p in parts.items()}

    sep = _separation(tracks)
    if sep.pairs:
        gap = min(
            d - hull_half_length_m(scenario, a) - hull_half_length_m(scenario, b)
            for a, b, d, _ in sep.pairs
        )
        sep = dataclasses.replace(sep, min_hull_gap_m=gap)
    clear = clearances(scenario, tracks)
    lead = _lead(scenario, tracks.get(scenario.lead_id), timeline)
    leaders: dict[int, list[tuple[float, float, int]]] = {}
    for seg in segments:
        for f in seg.followers:
            leaders.setdefault(f.follower_id, []).append((seg.t_start_s, seg.t_end_s, f.leader_id))
    stops = [seg.t_start_s for seg in segments[1:]] + [t_to]
    if timeline.final_approach_s is not None:
        stops.append(timeline.final_approach_s)
    crit = scenario.success
    turns = follower_turns(lm.windows, errors, leaders, stops, crit.distance_error_max_pct,
                           crit.bearing_error_max_deg, crit.turn_settle_s)
    lead_legs = lead_cross_track(scenario, lm.legs, lm.times, lm.windows, lead_log.track,
                                 timeline.start_s, t_to)
    passes = waypoint_passes(lm.legs, lm.times, lm.windows, lm.course, timeline.start_s, t_to)
    crits = _criteria(scenario, segments, timeline, sep, clear, lead, airships, turns)
    crits += [c for c in (lead_cross_track_criterion(scenario, lead_legs),
                          waypoints_criterion(scenario, passes)) if c is not None]
    return Report(
        scenario=scenario.name,
        passed=all(c.passed for c in crits),
        criteria=tuple(crits),
        segments=tuple(segments),
        mission=timeline,
        separation=sep,
        obstacles=tuple(clear),
        lead=lead,
        airships=tuple(airships),
        warnings=tuple(warnings),
        turns=turns,
        lead_legs=lead_legs,
        legs=lm.legs,
        waypoints=passes,
        tracks=tracks,
        errors=errors,
    )
