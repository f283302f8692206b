"""The run report's legs, turn windows, bearing reference, lead cross-track and waypoint criteria
against synthetic flights whose answers are known in closed form.

The lead flies straight legs joined by circular arcs at 2.5 m/s (analytic velocity, so its
smoothed ground course is the moving average of a known function); followers sit at errors
e_l(t), e_b(t) built into their positions exactly as the report defines them (l = l_d + e_l,
gamma = psi_L - dgamma_d - e_b). The flights are FlightLogs in memory with real pymavlink
mission messages (MISSION_CURRENT, MISSION_ITEM_REACHED) as the lead's events.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from airship_common.tlog import FlightLog, TimedEvent, TlogStats, TrackSeries
from airship_swarm.report import analyse, report_to_dict
from airship_swarm.report.course import COURSE_SMOOTHING_S, ground_course
from airship_swarm.report.legs import mission_legs
from airship_swarm.report.turns import TURN_COURSE_TOLERANCE_DEG
from airship_swarm.scenario import Scenario, load_scenario

DT = 0.1  # s between samples
V = 2.5  # m/s, the lead's ground speed
R = 20.0  # m, the lead's turn radius
L_D = 30.0  # m, every follower's l_d


# ------------------------------------------------------------------------------------------------
# The lead's path: straight legs and arcs at constant speed
# ------------------------------------------------------------------------------------------------


@dataclass
class Path2D:
    """A path from (0, 0) heading north: pieces ("line", length) or ("arc", radius, signed angle
    rad, > 0 right); at speed V from t = 0, then holding at its end."""

    pieces: list[tuple] = field(default_factory=list)

    def line(self, length_m: float) -> Path2D:
        self.pieces.append(("line", length_m))
        return self

    def arc(self, radius_m: float, angle_deg: float) -> Path2D:
        self.pieces.append(("arc", radius_m, math.radians(angle_deg)))
        return self

    def times(self) -> list[float]:
        """Start time of each piece and the end time."""
        out = [0.0]
        for p in self.pieces:
            out.append(out[-1] + (p[1] if p[0] == "line" else p[1] * abs(p[2])) / V)
        return out

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position (n, 2), velocity (n, 2) and course (n,) at times t."""
        pos = np.zeros((t.size, 2))
        vel = np.zeros((t.size, 2))
        crs = np.zeros(t.size)
        n0, e0, c0 = 0.0, 0.0, 0.0
        ts = self.times()
        done = np.zeros(t.size, dtype=bool)
        for k, p in enumerate(self.pieces):
            sel = (t >= ts[k]) & (t < ts[k + 1]) & ~done
            tau = t[sel] - ts[k]
            if p[0] == "line":
                pos[sel] = np.column_stack(
                    [n0 + V * tau * math.cos(c0), e0 + V * tau * math.sin(c0)]
                )
                vel[sel] = [V * math.cos(c0), V * math.sin(c0)]
                crs[sel] = c0
                n1, e1, c1 = n0 + p[1] * math.cos(c0), e0 + p[1] * math.sin(c0), c0
            else:
                r, ang = p[1], p[2]
                s = math.copysign(1.0, ang)
                cn, ce = n0 - s * r * math.sin(c0), e0 + s * r * math.cos(c0)  # centre
                c = c0 + s * V * tau / r
                pos[sel] = np.column_stack([cn + s * r * np.sin(c), ce - s * r * np.cos(c)])
                vel[sel] = np.column_stack([V * np.cos(c), V * np.sin(c)])
                crs[sel] = c
                c1 = c0 + ang
                n1, e1 = cn + s * r * math.sin(c1), ce - s * r * math.cos(c1)
            done |= sel
            n0, e0, c0 = n1, e1, c1
        pos[~done] = [n0, e0]
        crs[~done] = c0
        return pos, vel, crs


def smoothed_course_deg(path: Path2D, t: float) -> float:
    """The centred moving average of the analytic velocity over COURSE_SMOOTHING_S, by
    quadrature (independent of the report's sample-based average), as a course (deg)."""
    h = 0.5 * COURSE_SMOOTHING_S
    tt = np.linspace(t - h, t + h, 6001)
    _, v, _ = path.sample(tt)
    m = np.trapezoid(v, tt, axis=0)
    return math.degrees(math.atan2(m[1], m[0]))


def crossing(f: Callable[[float], float], a: float, b: float) -> float:
    """The root of f in [a, b] (f(a), f(b) of opposite signs) by bisection."""
    fa = f(a)
    for _ in range(80):
        m = 0.5 * (a + b)
        if (f(m) > 0) == (fa > 0):
            a, fa = m, f(m)
        else:
            b = m
    return 0.5 * (a + b)


def first_sample_at_or_after(t: float) -> float:
    return math.ceil(t / DT - 1e-9) * DT


def last_sample_at_or_before(t: float) -> float:
    return math.floor(t / DT + 1e-9) * DT


# ------------------------------------------------------------------------------------------------
# Scenario and flight
# ------------------------------------------------------------------------------------------------


def scenario_file(
    tmp: Path,
    waypoints: Sequence[tuple[float, float]],
    followers: Sequence[tuple[int, float]],
    success: str = "",
    name: str = "turns",
) -> Scenario:
    """A scenario: lead A1 at (0, 0) heading north, followers (id, dgamma_d_deg) of A1 at l_d
    30 m, the mission's waypoints at 40 m, calm air; extra success keys as YAML lines."""
    # each follower starts at its slot: l_d behind its leader along dgamma_d
    starts = "\n".join(
        f"  - {{id: {i}, model: as800.yaml, start: {{"
        f"north_m: {-L_D * math.cos(math.radians(g)):.3f}, "
        f"east_m: {L_D * math.sin(math.radians(g)):.3f}, h_up_m: 40.0, yaw_deg: 0.0}}}}"
        for i, g in followers
    )
    rows = "\n".join(
        f"      - {{id: {i}, leader: 1, l_d_m: {L_D}, dgamma_d_deg: {g}, dh_m: 0.0}}"
        for i, g in followers
    )
    items = "\n".join(
        f"    - waypoint: {{north_m: {n}, east_m: {e}, h_up_m: 40.0}}" for n, e in waypoints
    )
    text = f"""name: {name}
seed: 1
origin: {{lat_deg: 41.4525, lon_deg: -8.2910, alt_m: 200.0, agl_m: 0.0}}
airships:
  - {{id: 1, model: as800.yaml, start: {{north_m: 0.0, east_m: 0.0, h_up_m: 40.0, yaw_deg: 0.0}}}}
{starts}
formations:
  - name: f
    rows:
      - {{id: 1, leader: 0, l_d_m: 5.0, dgamma_d_deg: 0.0, dh_m: 40.0}}
{rows}
mission:
  acceptance_radius_m: 10.0
  items:
{items}
success:
  distance_error_max_pct: 5.0
  bearing_error_max_deg: 5.0
  settle_time_s: 20.0
  min_separation_m: 15.0
  lead_target_radius_m: 10.0
  max_sim_duration_s: 2000.0
{success}
"""
    p = tmp / f"{name}.yaml"
    p.write_text(text)
    return load_scenario(p)


ErrFn = Callable[[np.ndarray], np.ndarray]


def tri(tc: float, w_before: float, w_after: float, amp: float) -> ErrFn:
    """A triangle: amp at tc, zero at tc - w_before and tc + w_after."""

    def f(t: np.ndarray) -> np.ndarray:
        up = np.clip(1.0 - (tc - t) / w_before, 0.0, 1.0)
        down = np.clip(1.0 - (t - tc) / w_after, 0.0, 1.0)
        return amp * np.where(t <= tc, up, down)

    return f


def step(t0: float, t1: float, amp: float) -> ErrFn:
    return lambda t: np.where((t >= t0) & (t < t1), amp, 0.0)


def zero(t: np.ndarray) -> np.ndarray:
    return np.zeros_like(t)


def _track(
    sysid: int, t: np.ndarray, p_ne: np.ndarray, v_ne: np.ndarray, psi: np.ndarray
) -> TrackSeries:
    p = np.column_stack([p_ne, np.full(t.size, -40.0)])
    v = np.column_stack([v_ne, np.zeros(t.size)])
    return TrackSeries(sysid, t, p, -p[:, 2].copy(), np.unwrap(psi), v, "ATTITUDE")


def _msg(m, sysid: int = 1):
    m.pack(mav.MAVLink(None, srcSystem=sysid, srcComponent=1))
    return m


def flight(
    scn: Scenario,
    path: Path2D,
    reached: Sequence[float | None],
    t_log_end: float,
    errors: dict[int, tuple[ErrFn, ErrFn]],
    crab_deg: float = 0.0,
    current_after: dict[int, float] | None = None,
) -> dict[int, FlightLog]:
    """The FlightLogs: the lead on ``path`` (heading = course + crab_deg), each follower at its
    row's slot with errors (e_l m, e_b deg)(t). reached: when each waypoint's MISSION_ITEM_REACHED
    is sent (None: never); current_after: waypoint index -> time of a MISSION_CURRENT naming the
    next item (for waypoints whose MISSION_ITEM_REACHED is missing)."""
    t = np.round(np.arange(0.0, t_log_end + 1e-9, DT), 6)
    p, v, crs = path.sample(t)
    psi_l = crs + math.radians(crab_deg)
    logs = {}
    n = len(scn.mission_plan().items)
    evs = [(0.0, _msg(mav.MAVLink_mission_current_message(0, n, mav.MISSION_STATE_ACTIVE, 1)))]
    for k, tr in enumerate(reached):
        if tr is not None:
            evs.append((tr, _msg(mav.MAVLink_mission_item_reached_message(k))))
    for k, tc in (current_after or {}).items():
        evs.append(
            (tc, _msg(mav.MAVLink_mission_current_message(k + 1, n, mav.MISSION_STATE_ACTIVE, 1)))
        )
    events = tuple(TimedEvent(te, 0, m) for te, m in sorted(evs, key=lambda x: x[0]))
    logs[1] = FlightLog(Path("airship-1.tlog"), 1, _track(1, t, p, v, psi_l), events, TlogStats())
    matrix = scn.formation_matrices[0]
    for fid, (fl, fb) in errors.items():
        row = matrix[fid]
        g = psi_l - row.dgamma_d_rad - np.radians(fb(t))
        d = row.l_d_m + fl(t)
        pf = np.column_stack([p[:, 0] - d * np.cos(g), p[:, 1] - d * np.sin(g)])
        vf = np.gradient(pf, t, axis=0)
        logs[fid] = FlightLog(
            Path(f"airship-{fid}.tlog"), fid, _track(fid, t, pf, vf, psi_l), (), TlogStats()
        )
    return logs


# ------------------------------------------------------------------------------------------------
# Two corners: right 90 deg at C1 = (300, 0), left 90 deg at C2 = (300, 100), then north
# ------------------------------------------------------------------------------------------------

C1, C2, B = (300.0, 0.0), (300.0, 100.0), (500.0, 100.0)


def zig_path(first_turn_deg: float = 90.0, loop_after_m: float | None = None) -> Path2D:
    """North to 20 m before C1, first_turn_deg right at R (90: ends 20 m east of C1 on the
    C1-C2 line), east to 20 m before C2, 90 deg left, north to B; with loop_after_m, a full
    circle to the left that far along the first leg."""
    p = Path2D()
    if loop_after_m is not None:
        p.line(loop_after_m).arc(R, -360.0)
    p.line(C1[0] - R - (loop_after_m or 0.0)).arc(R, first_turn_deg)
    return p.line(C2[1] - 2 * R).arc(R, -90.0).line(B[0] - C1[0] - R)


def corner_times(path: Path2D) -> list[float]:
    """When the lead reaches each waypoint: the start of each corner's arc (loops are no
    corners), and the path's end."""
    ts = path.times()
    arcs = [
        ts[k]
        for k, p in enumerate(path.pieces)
        if p[0] == "arc" and not math.isclose(p[2], -2 * math.pi)
    ]
    return [*arcs, ts[-1]]


@dataclass(frozen=True)
class ZigTimes:
    arc1: float  # the lead starts turning at C1 (reaches its acceptance circle there)
    arc2: float
    arrive: float
    start0: float  # expected windows
    end0: float
    start1: float
    end1: float


def zig_times() -> ZigTimes:
    path = zig_path()
    ts = path.times()
    arc1, arc2, arrive = ts[1], ts[3], ts[5]
    tol = TURN_COURSE_TOLERANCE_DEG
    # The smoothed course reaches 90 - tol (within tol of the east leg) once the average has
    # turned far enough; the arc was entered at arc1 and the course is symmetric about its middle.
    t_on1 = crossing(
        lambda x: smoothed_course_deg(path, x) - (90.0 - tol),
        arc1,
        arc1 + R * math.pi / 2 / V + 3.0,
    )
    t_on2 = crossing(
        lambda x: smoothed_course_deg(path, x) - tol, arc2, arc2 + R * math.pi / 2 / V + 3.0
    )
    # A window starts where the smoothed course leaves the incoming leg by the scenario's bearing
    # bound (5 deg): half a smoothing width ahead of the arc the average starts to turn.
    b = 5.0
    t_off1 = crossing(lambda x: smoothed_course_deg(path, x) - b, arc1 - 3.0, arc1 + 3.0)
    t_off2 = crossing(lambda x: (90.0 - smoothed_course_deg(path, x)) - b, arc2 - 3.0, arc2 + 3.0)
    return ZigTimes(
        arc1,
        arc2,
        arrive,
        start0=last_sample_at_or_before(min(arc1, t_off1)),
        end0=first_sample_at_or_after(t_on1),
        start1=last_sample_at_or_before(min(arc2, t_off2)),
        end1=first_sample_at_or_after(t_on2),
    )


def zig_scenario(tmp: Path, success: str = "", waypoints=(C1, C2, B)) -> Scenario:
    return scenario_file(tmp, waypoints, [(2, 0.0), (3, 60.0), (4, -60.0)], success)


def zig_errors(zt: ZigTimes) -> dict[int, tuple[ErrFn, ErrFn]]:
    """A2 lags in the first turn: +6 m (20 % of l_d) at arc1 + 6 s, back to 0 14 s later;
    -12 deg at arc1 + 8 s, back to 0 15 s later. A3: within bounds again, then out for 4 s
    (8 deg), then settled; 4.5 m (15 %) off in the second turn, at arc2 + 4 s. A4: 8 deg off
    from the first turn until arc2 + 2 s."""
    a = zt.arc1
    return {
        2: (tri(a + 6.0, 6.0, 14.0, 6.0), tri(a + 8.0, 8.0, 15.0, -12.0)),
        3: (
            tri(first_sample_at_or_after(zt.arc2 + 4.0), 3.0, 3.0, 4.5),
            lambda t: tri(a + 5.0, 5.0, 5.0, 9.0)(t) + step(a + 18.0, a + 22.0, 8.0)(t),
        ),
        4: (zero, step(a + 1.0, zt.arc2 + 2.0, 8.0)),
    }


@pytest.fixture(scope="module")
def zig(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("zig")
    zt = zig_times()
    scn = zig_scenario(
        tmp, "  turn_settle_time_s: 40.0\n  lead_cross_track_max_m: 5.0\n  waypoints_passed: true"
    )
    logs = flight(scn, zig_path(), [zt.arc1, zt.arc2, zt.arrive], zt.arrive + 10.0, zig_errors(zt))
    return scn, zt, analyse(scn, logs), logs


def test_legs_follow_the_missions_waypoints_from_the_leads_start(zig) -> None:
    scn, _, _, _ = zig
    legs = mission_legs(scn)
    # waypoints travel as degE7 integers: centimetres, thousandths of a degree
    assert [math.degrees(leg.course_rad) for leg in legs] == pytest.approx(
        [0.0, 90.0, 0.0], abs=1e-3
    )
    assert legs[0].start_ne_m == (0.0, 0.0)
    assert np.allclose([leg.end_ne_m for leg in legs], [C1, C2, B], atol=0.02)
    assert [leg.length_m for leg in legs] == pytest.approx([300.0, 100.0, 200.0], abs=0.02)
    assert [math.degrees(leg.turn_rad) for leg in legs[:2]] == pytest.approx(
        [90.0, -90.0], abs=1e-3
    )
    assert legs[2].turn_rad is None
    assert legs[1].cross_track_m(np.array([[310.0, 50.0], [290.0, 50.0]])) == pytest.approx(
        [-10.0, 10.0], abs=0.02
    )


def test_turn_windows_open_at_the_corners_and_close_on_the_next_leg(zig) -> None:
    _, zt, rep, _ = zig
    w0, w1 = rep.turns
    assert (w0.waypoint, w0.turn_deg, w0.corner_source) == (
        0,
        pytest.approx(90.0, abs=1e-3),
        "MISSION_ITEM_REACHED",
    )
    assert w0.t_start_s == pytest.approx(zt.start0, abs=1e-6)
    assert w0.t_end_s == pytest.approx(zt.end0, abs=1e-6)
    assert w1.t_start_s == pytest.approx(zt.start1, abs=1e-6)
    assert w1.t_end_s == pytest.approx(zt.end1, abs=1e-6)
    assert w0.settled and w1.settled
    # from before the window (straight north) to the end of the dwell (straight east)
    assert w0.course_change_deg == pytest.approx(90.0, abs=1e-6)
    assert w1.course_change_deg == pytest.approx(-90.0, abs=1e-6)
    assert w0.course_swept_deg == pytest.approx(90.0, abs=1e-6)


def test_turn_window_falls_back_to_the_closest_approach(tmp_path: Path) -> None:
    """Without MISSION_ITEM_REACHED or MISSION_CURRENT for C1 the corner is the lead's closest
    approach to it (mid-arc); the window starts at the last sample before that within the
    bearing bound (5 deg) of the incoming course."""
    zt = zig_times()
    scn = zig_scenario(tmp_path)
    path = zig_path()
    logs = flight(scn, path, [None, zt.arc2, zt.arrive], zt.arrive + 10.0, {})
    rep = analyse(scn, logs)
    w0 = rep.turns[0]
    mid = zt.arc1 + 0.5 * R * math.pi / 2 / V
    assert w0.corner_source == "closest approach"
    assert w0.t_corner_s == pytest.approx(mid, abs=DT / 2 + 1e-6)
    t_off = crossing(
        lambda x: smoothed_course_deg(path, x) - 5.0, zt.arc1 - 3.0, mid
    )
    assert w0.t_start_s == pytest.approx(last_sample_at_or_before(t_off), abs=1e-6)
    assert w0.t_end_s == pytest.approx(zt.end0, abs=1e-6)
    # MISSION_CURRENT moving on to the next item tells the corner when REACHED is missing
    logs = flight(
        scn, path, [None, zt.arc2, zt.arrive], zt.arrive + 10.0, {}, current_after={0: zt.arc1}
    )
    w0 = analyse(scn, logs).turns[0]
    assert (w0.corner_source, w0.t_corner_s) == ("MISSION_CURRENT", zt.arc1)
    assert w0.t_start_s == pytest.approx(zt.start0, abs=1e-6)


def test_followers_peaks_and_settling_per_turn(zig) -> None:
    scn, zt, rep, _ = zig
    w0, w1 = rep.turns
    f = {x.follower_id: x for x in w0.followers}
    assert f[2].leader_id == 1
    assert f[2].peak_distance_pct == pytest.approx(20.0, abs=1e-6)
    assert f[2].peak_bearing_deg == pytest.approx(12.0, abs=1e-6)
    # A2 back within 5 %: 6 m falls to 1.5 m at arc1 + 6 + 14 * 0.75; within 5 deg: 12 deg
    # falls to 5 deg at arc1 + 8 + 15 * 7/12; the later of the two, at the next sample
    t_in = max(zt.arc1 + 6.0 + 14.0 * 0.75, zt.arc1 + 8.0 + 15.0 * 7.0 / 12.0)
    assert f[2].settled_at_s == pytest.approx(first_sample_at_or_after(t_in + 1e-9), abs=1e-6)
    assert f[2].settling_time_s == pytest.approx(f[2].settled_at_s - zt.end0, abs=1e-9)
    # A3 was within bounds at the window's end but left them again within 10 s: it settles
    # when the second episode ends
    assert zt.arc1 + 10.0 < zt.end0 + 10.0 and zt.arc1 + 18.0 < zt.end0 + 10.0
    assert f[3].settled_at_s == pytest.approx(zt.arc1 + 22.0, abs=1e-6)
    assert f[3].peak_bearing_deg == pytest.approx(9.0, abs=1e-6)
    # turn 0's allowance (40 s) reaches into turn 1: its peaks stop where turn 1 begins
    assert w0.t_end_s + 40.0 > w1.t_start_s
    assert f[3].peak_distance_pct == pytest.approx(0.0, abs=1e-6)
    assert {x.follower_id: x for x in w1.followers}[3].peak_distance_pct == pytest.approx(15.0)
    # A4 stays 8 deg off until after the next turn window began: never settled after turn 0,
    # and settled at once after turn 1
    assert f[4].settling_time_s is None and f[4].settled_at_s is None
    g = {x.follower_id: x for x in w1.followers}
    assert g[4].settling_time_s == pytest.approx(0.0, abs=1e-9)
    assert g[4].peak_bearing_deg == pytest.approx(8.0)
    doc = report_to_dict(rep, scn)
    assert [t["waypoint"] for t in doc["turns"]] == [0, 1]
    f4 = next(x for x in doc["turns"][0]["followers"] if x["follower_id"] == 4)
    assert f4["settling_time_s"] is None and f4["peak_bearing_deg"] == pytest.approx(8.0)
    assert doc["tolerances"]["turn_settle_time_s"] == 40.0
    assert doc["turn_rule"]["course_tolerance_deg"] == TURN_COURSE_TOLERANCE_DEG


def test_errors_not_judged_in_turns_and_their_allowance(zig, tmp_path: Path) -> None:
    _, _, rep, logs = zig
    assert rep.criterion("distance_error").passed and rep.criterion("bearing_error").passed
    seg = rep.segments[0]
    a2 = {f.follower_id: f for f in seg.followers}[2]
    assert a2.whole.max_distance_pct == pytest.approx(20.0, abs=1e-6)
    assert a2.judged.max_distance_pct == pytest.approx(0.0, abs=1e-6)
    es = rep.errors[2]
    inside = (es.t_s >= rep.turns[0].t_start_s) & (es.t_s < rep.turns[1].t_end_s + 40.0)
    assert (
        not es.judged[inside].any()
        and es.judged[(es.t_s > 25.0) & (es.t_s < rep.turns[0].t_start_s)].all()
    )
    assert "2 turn window(s) nor 40 s after each" in rep.criterion("distance_error").detail
    # a short allowance after the turns leaves A2's recovery and A3's second episode judged
    scn5 = zig_scenario(tmp_path, "  turn_settle_time_s: 5.0")
    rep5 = analyse(scn5, logs)
    assert set(rep5.failed) == {"distance_error", "bearing_error"}
    assert "airship 3" in rep5.criterion("bearing_error").detail


def test_lead_cross_track_per_leg(zig, tmp_path: Path) -> None:
    scn, zt, rep, _ = zig
    c = rep.criterion("lead_cross_track")
    assert c.passed and c.limit == 5.0 and c.measured == pytest.approx(0.0, abs=0.02)
    legs = {x.leg: x for x in rep.lead_legs}
    assert legs[0].judged_from_s == pytest.approx(30.0) and legs[0].judged_to_s < zt.start0
    # leg 1 is 60 m of straight flight: shorter than the 30 s allowance after turn 0
    assert legs[1].established and legs[1].samples == 0
    assert legs[2].judged_from_s == pytest.approx(
        first_sample_at_or_after(zt.end1 + 30.0), abs=1e-6
    )
    # the lead 7 m off its last leg for a while: fails on leg 2
    path = zig_path()
    logs = flight(scn, path, [zt.arc1, zt.arc2, zt.arrive], zt.arrive + 10.0, {})
    lead = logs[1].track
    off = tri(zt.end1 + 45.0, 5.0, 5.0, 7.0)(lead.t_s)
    p = lead.p_ned_m.copy()
    p[:, 1] += off
    logs[1] = FlightLog(
        logs[1].path,
        1,
        TrackSeries(1, lead.t_s, p, lead.h_up_m, lead.psi_rad, lead.v_ned_mps, "ATTITUDE"),
        logs[1].events,
        TlogStats(),
    )
    rep2 = analyse(scn, logs)
    c2 = rep2.criterion("lead_cross_track")
    assert not c2.passed and c2.measured == pytest.approx(7.0, abs=0.02)
    assert "leg 2 (7 m)" in c2.detail
    assert rep2.lead_legs[2].t_max_s == pytest.approx(zt.end1 + 45.0, abs=1e-6)


def test_lead_never_established_on_a_leg(tmp_path: Path) -> None:
    """The scenario's last two waypoints lie 15 m west of where the lead flies north: it never
    comes within the acceptance radius (10 m) of that leg, so turn 1 never settles."""
    zt = zig_times()
    scn = zig_scenario(
        tmp_path,
        "  lead_cross_track_max_m: 5.0",
        waypoints=(C1, (C2[0], C2[1] - 15.0), (B[0], B[1] - 15.0)),
    )
    rep = analyse(scn, flight(scn, zig_path(), [zt.arc1, zt.arc2, zt.arrive], zt.arrive + 10.0, {}))
    assert [w.settled for w in rep.turns] == [True, False]
    assert rep.turns[1].t_end_s == pytest.approx(zt.arrive, abs=1e-6)  # the mission's end
    c = rep.criterion("lead_cross_track")
    assert not c.passed and "never established on leg(s) [2]" in c.detail


def test_shipped_keys_leave_the_new_criteria_out(tmp_path: Path) -> None:
    zt = zig_times()
    scn = zig_scenario(tmp_path)
    rep = analyse(scn, flight(scn, zig_path(), [zt.arc1, zt.arc2, zt.arrive], zt.arrive + 10.0, {}))
    names = {c.name for c in rep.criteria}
    assert names == {
        "telemetry",
        "distance_error",
        "bearing_error",
        "min_separation",
        "lead_target",
        "mission_completed",
    }
    assert scn.success.turn_settle_s == scn.success.settle_time_s == 20.0
    assert scn.success.bearing_reference == "heading" and scn.success.leg_settle_time_s == 30.0


# ------------------------------------------------------------------------------------------------
# Waypoints: reached in order, none orbited
# ------------------------------------------------------------------------------------------------


def test_every_waypoint_reached_in_order(zig) -> None:
    _, zt, rep, _ = zig
    c = rep.criterion("waypoints")
    assert c.passed and (c.measured, c.limit) == (3.0, 3.0)
    assert [p.reached_s for p in rep.waypoints] == pytest.approx([zt.arc1, zt.arc2, zt.arrive])
    assert [p.orbits for p in rep.waypoints] == [0, 0, 0]
    assert rep.waypoints[0].course_swept_deg == pytest.approx(90.0, abs=1e-6)


def test_missing_and_out_of_order_waypoints_fail(tmp_path: Path) -> None:
    zt = zig_times()
    scn = zig_scenario(tmp_path, "  waypoints_passed: true")
    rep = analyse(
        scn,
        flight(
            scn,
            zig_path(),
            [zt.arc1, None, zt.arrive],
            zt.arrive + 10.0,
            {},
            current_after={1: zt.arc2},
        ),
    )
    c = rep.criterion("waypoints")
    assert not c.passed and "never reached: [1]" in c.detail and c.measured == 1.0
    assert rep.turns[1].corner_source == "MISSION_CURRENT"  # the window is still found
    rep = analyse(scn, flight(scn, zig_path(), [zt.arc2, zt.arc1, zt.arrive], zt.arrive + 10.0, {}))
    c = rep.criterion("waypoints")
    assert not c.passed and "out of order: [1]" in c.detail


def fly_zig_judging_waypoints(tmp: Path, path: Path2D):
    """The report of the lead alone flying ``path`` over the zig mission, waypoints judged."""
    scn = zig_scenario(tmp, "  waypoints_passed: true")
    reached = corner_times(path)
    return analyse(scn, flight(scn, path, reached, reached[-1] + 10.0, {}))


def test_a_full_circle_at_a_corner_is_an_orbit(tmp_path: Path) -> None:
    """At C1 the lead turns right 450 deg instead of 90 (one orbit, then on its way)."""
    rep = fly_zig_judging_waypoints(tmp_path, zig_path(first_turn_deg=450.0))
    p0 = rep.waypoints[0]
    assert p0.orbits == 1 and p0.orbit_rule == "turn"
    assert p0.course_swept_deg == pytest.approx(450.0, abs=1e-6)
    assert rep.turns[0].course_change_deg == pytest.approx(450.0, abs=1e-6)
    assert [p.orbits for p in rep.waypoints[1:]] == [0, 0]
    c = rep.criterion("waypoints")
    assert not c.passed and "orbited: 0 (1x, turn)" in c.detail


def test_a_loop_on_a_leg_is_an_orbit_of_the_waypoint_ahead(tmp_path: Path) -> None:
    """Halfway along the first leg the lead flies a full circle (course sweeps 360 deg in 50 s)."""
    rep = fly_zig_judging_waypoints(tmp_path, zig_path(loop_after_m=140.0))
    assert [(p.orbits, p.orbit_rule) for p in rep.waypoints] == [(1, "loop"), (0, None), (0, None)]
    assert not rep.criterion("waypoints").passed


# ------------------------------------------------------------------------------------------------
# Bearing reference: heading or ground course
# ------------------------------------------------------------------------------------------------


def crab_flight(tmp: Path, reference: str):
    """A leader flying north with its heading 20 deg right of its course (crabbing), a follower
    exactly at its line slot (30 m right) over ground: placed from the course, not the heading."""
    scn = scenario_file(
        tmp,
        [(600.0, 0.0)],
        [(2, 90.0)],
        f"  bearing_reference: {reference}",
        name=f"crab_{reference}",
    )
    path = Path2D().line(600.0)
    t_end = 600.0 / V
    logs = flight(scn, path, [t_end], t_end + 30.0, {2: (zero, zero)})
    # the leader's heading turns 20 deg right, its track stays north
    lead = logs[1].track
    psi = lead.psi_rad + math.radians(20.0)
    logs[1] = FlightLog(
        logs[1].path,
        1,
        TrackSeries(1, lead.t_s, lead.p_ned_m, lead.h_up_m, psi, lead.v_ned_mps, "ATTITUDE"),
        logs[1].events,
        TlogStats(),
    )
    return scn, analyse(scn, logs), logs


def test_bearing_from_heading_sees_a_crabbing_leaders_slots_rotated(tmp_path: Path) -> None:
    _, rep, _ = crab_flight(tmp_path, "heading")
    f = rep.segments[0].followers[0]
    assert f.judged.max_bearing_deg == pytest.approx(20.0, abs=1e-6)
    assert f.judged.rms_bearing_deg == pytest.approx(20.0, abs=1e-6)
    assert f.judged.max_distance_m == pytest.approx(0.0, abs=1e-6)
    assert not rep.criterion("bearing_error").passed


def test_bearing_from_course_judges_the_shape_over_ground(tmp_path: Path) -> None:
    scn, rep, logs = crab_flight(tmp_path, "course")
    f = rep.segments[0].followers[0]
    assert f.judged.samples > 1000
    assert f.judged.max_bearing_deg == pytest.approx(0.0, abs=1e-6)
    assert rep.criterion("bearing_error").passed
    assert report_to_dict(rep, scn)["tolerances"]["bearing_reference"] == "course"
    # at rest (after the mission) the course is undefined: the heading is the reference there
    gc = ground_course(logs[1].track)
    t = logs[1].track.t_s
    assert not gc.moving[t > 600.0 / V + 5.0].any()


def test_course_falls_back_to_heading_below_the_speed_floor(tmp_path: Path) -> None:
    """A leader that hovers (0.1 m/s) with heading 30 deg: the course reference is its heading,
    so a follower at the heading's slot has no bearing error."""
    scn = scenario_file(
        tmp_path, [(600.0, 0.0)], [(2, 90.0)], "  bearing_reference: course", name="hover"
    )
    t = np.round(np.arange(0.0, 200.0 + 1e-9, DT), 6)
    psi = np.full(t.size, math.radians(30.0))
    p = np.column_stack([0.1 * t, np.zeros(t.size)])
    v = np.column_stack([np.full(t.size, 0.1), np.zeros(t.size)])
    g = psi - math.radians(90.0)
    pf = np.column_stack([p[:, 0] - L_D * np.cos(g), p[:, 1] - L_D * np.sin(g)])
    ev = (
        TimedEvent(
            0.0, 0, _msg(mav.MAVLink_mission_current_message(0, 1, mav.MISSION_STATE_ACTIVE, 1))
        ),
    )
    logs = {
        1: FlightLog(Path("a1"), 1, _track(1, t, p, v, psi), ev, TlogStats()),
        2: FlightLog(Path("a2"), 2, _track(2, t, pf, v, psi), (), TlogStats()),
    }
    rep = analyse(scn, logs)
    assert rep.segments[0].followers[0].judged.max_bearing_deg == pytest.approx(0.0, abs=1e-6)


# ------------------------------------------------------------------------------------------------
# The smoothed course itself
# ------------------------------------------------------------------------------------------------


def test_smoothed_course_is_the_centred_average_of_the_velocity() -> None:
    path = zig_path()
    t = np.round(np.arange(0.0, 200.0, DT), 6)
    p, v, crs = path.sample(t)
    gc = ground_course(_track(1, t, p, v, crs))
    arc1 = path.times()[1]
    for tq in (arc1 - 5.0, arc1 + 1.0, arc1 + 4.0, arc1 + 8.0, arc1 + 20.0):
        k = round(tq / DT)
        assert math.degrees(gc.course_rad[k]) == pytest.approx(
            smoothed_course_deg(path, t[k]), abs=0.01
        )


def test_the_zig_flight_passes_every_criterion(zig) -> None:
    _, _, rep, _ = zig
    assert rep.passed, [(c.name, c.detail) for c in rep.criteria if not c.passed]
    assert {c.name for c in rep.criteria} >= {"lead_cross_track", "waypoints"}


def test_final_approach_is_looked_for_on_the_last_leg_only(tmp_path: Path) -> None:
    """A mission that comes back past its start: the lead begins within 110 m of its final
    waypoint, but its final approach begins only on the last leg."""
    scn = scenario_file(
        tmp_path,
        [(300.0, 0.0), (300.0, 40.0), (0.0, 40.0)],
        [(2, 0.0)],
        "  ignore_errors_final_approach_m: 110.0",
        name="back",
    )
    path = Path2D().line(280.0).arc(R, 90.0).arc(R, 90.0).line(280.0)
    ts = path.times()
    rep = analyse(scn, flight(scn, path, [ts[1], ts[2], ts[4]], ts[4] + 10.0, {2: (zero, zero)}))
    # on the last leg (south along east 40 m from north 280 m) 110 m short of the waypoint
    assert rep.mission.final_approach_s == pytest.approx(
        first_sample_at_or_after(ts[3] + (280.0 - 110.0) / V), abs=1e-6
    )
    assert rep.segments[0].followers[0].judged.samples > 0
    doc = report_to_dict(rep, scn)
    assert [x["leg"] for x in doc["legs"]] == [0, 1, 2]
    assert [x["reached_s"] for x in doc["waypoints"]] == pytest.approx([ts[1], ts[2], ts[4]])


def test_no_window_at_corners_the_lead_never_got_to(tmp_path: Path) -> None:
    """A run stopped on the first leg: no waypoint reported, so no corner is placed at a closest
    approach and no window opens."""
    scn = zig_scenario(tmp_path, "  waypoints_passed: true")
    rep = analyse(scn, flight(scn, zig_path(), [None, None, None], 100.0, {}))
    assert rep.turns == ()
    assert [p.reached_s for p in rep.waypoints] == [None, None, None]
    assert not rep.criterion("waypoints").passed
