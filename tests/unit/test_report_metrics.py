"""airship_swarm.report against kinematic flights written as real .tlog files.

Each flight is built from known formation errors: every follower sits at distance l_d + e_l(t)
from its leader, sees it at gamma = psi_L - dgamma_d - e_b(t) and flies at dh + e_h(t) above it,
with e(t) decaying exponentially from wherever the previous formation left it (so the flight is
continuous across switches) plus deliberate error episodes. The frames are real MAVLink 2
GLOBAL_POSITION_INT / ATTITUDE / MISSION_CURRENT / MISSION_ITEM_REACHED / STATUSTEXT packed by
pymavlink; the report must find the settling times, errors, separations and clearances that were
built in, and judge the scenario's criteria from them.
"""

from __future__ import annotations

import dataclasses
import json
import math
import shutil
import struct
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pymap3d
import pytest
from matplotlib.image import imread
from pymavlink.dialects.v20 import ardupilotmega as mav

from airship_common.mavlink_ids import MAV_CMD_FORMATION_SWITCH
from airship_swarm.report import (
    analyse,
    build_report,
    cylinder_clearance_m,
    load_flight_logs,
    report_to_dict,
)
from airship_swarm.scenario import ObstacleSpec, Scenario, load_scenario

REPO = Path(__file__).resolve().parents[2]
FIG7 = REPO / "configs" / "scenarios" / "paper_fig7.yaml"
FIG8 = REPO / "configs" / "scenarios" / "paper_fig8.yaml"
DT = 0.5  # s of sim time between telemetry samples
TAU = 10.0  # s, time constant of the built-in error decay
WALL0_US = 1_800_000_000_000_000
SPEEDUP = 7.0  # wall time runs 7x slower than sim time in these logs

LeadFn = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]
"""t (s) -> north, east, h_up (m), psi (rad) of the lead."""


@dataclass
class Bump:
    """A triangular error episode: kind 'l' (m), 'b' (rad) or 'h' (m), peak amp at tc,
    half-width w."""

    follower: int
    kind: str
    tc: float
    w: float
    amp: float

    def at(self, t: np.ndarray) -> np.ndarray:
        return self.amp * np.clip(1.0 - np.abs(t - self.tc) / self.w, 0.0, None)


@dataclass
class Flight:
    t: np.ndarray
    p: dict[int, np.ndarray]  # NED (n, 3)
    psi: dict[int, np.ndarray]
    err: dict[int, dict[str, np.ndarray]]  # follower -> e_l, e_b, e_h over t (in its segment)
    e0: dict[tuple[int, int], tuple[float, float, float]]  # (segment, follower) -> errors at t0
    segments: list[tuple[int, float, float]]
    t_start: float


def _order(matrix) -> list[int]:
    return sorted((i for i in matrix.ids if not matrix[i].is_lead),
                  key=lambda i: len(matrix.chain_to_lead(i)))


def _place(scn: Scenario, k: int, t0: float, e0: dict, bumps: list[Bump], lead: LeadFn,
           t: np.ndarray):
    """Positions, headings and errors of every airship at times t under formation k."""
    matrix = scn.formation_matrices[k]
    n, e, h, psi = lead(t)
    P = {scn.lead_id: np.column_stack([n, e, -h])}
    PSI = {scn.lead_id: psi}
    E = {}
    decay = np.exp(-(t - t0) / TAU)
    for fid in _order(matrix):
        row = matrix[fid]
        el, eb, eh = (e0[fid][j] * decay for j in range(3))
        for b in bumps:
            if b.follower == fid:
                if b.kind == "l":
                    el = el + b.at(t)
                elif b.kind == "b":
                    eb = eb + b.at(t)
                else:
                    eh = eh + b.at(t)
        pl, psil = P[row.leader_id], PSI[row.leader_id]
        g = psil - row.dgamma_d_rad - eb
        dist = row.l_d_m + el
        P[fid] = np.column_stack([pl[:, 0] - dist * np.cos(g), pl[:, 1] - dist * np.sin(g),
                                  pl[:, 2] - row.dh_m - eh])
        PSI[fid] = psil.copy()
        E[fid] = {"e_l": el, "e_b": eb, "e_h": eh}
    return P, PSI, E


def _errors_of(scn: Scenario, k: int, P: dict, PSI: dict) -> dict[int, tuple[float, float, float]]:
    """Errors (e_l, e_b, e_h) of positions P (one instant) against formation k."""
    out = {}
    matrix = scn.formation_matrices[k]
    for fid in _order(matrix):
        row = matrix[fid]
        pf, pl = P[fid][0], P[row.leader_id][0]
        dn, de = pl[0] - pf[0], pl[1] - pf[1]
        gamma = math.atan2(de, dn)
        eb = math.remainder(PSI[row.leader_id][0] - gamma - row.dgamma_d_rad, 2 * math.pi)
        out[fid] = (math.hypot(dn, de) - row.l_d_m, eb, (pl[2] - pf[2]) - row.dh_m)
    return out


def synth_flight(scn: Scenario, lead: LeadFn, t_start: float, segments: list[tuple[int, float]],
                 t_end_mission: float, t_log_end: float, bumps: list[Bump] = ()) -> Flight:
    """Build the flight: before t_start everyone holds its start pose; segment j flies
    formation k_j from t_j to the next switch (the last one to the end of the log)."""
    t = np.round(np.arange(0.0, t_log_end + 1e-9, DT), 6)
    ids = scn.airship_ids
    P = {i: np.zeros((t.size, 3)) for i in ids}
    PSI = {i: np.zeros(t.size) for i in ids}
    ERR = {i: {"e_l": np.full(t.size, np.nan), "e_b": np.full(t.size, np.nan),
               "e_h": np.full(t.size, np.nan)} for i in ids if i != scn.lead_id}
    pre = t < t_start
    for i in ids:
        s = scn.airship(i).start
        P[i][pre] = s.p_ned_m
        PSI[i][pre] = s.yaw_rad
    bounds = [(k, t0, segments[j + 1][1] if j + 1 < len(segments) else math.inf)
              for j, (k, t0) in enumerate(segments)]
    e0s: dict[tuple[int, int], tuple[float, float, float]] = {}
    prev = None
    for j, (k, t0, t1) in enumerate(bounds):
        ta = np.array([t0])
        if prev is None:
            Pp = {i: np.array([scn.airship(i).start.p_ned_m]) for i in ids}
            PSIp = {i: np.array([scn.airship(i).start.yaw_rad]) for i in ids}
        else:
            Pp, PSIp, _ = _place(scn, *prev, bumps, lead, ta)
        e0 = _errors_of(scn, k, Pp, PSIp)
        for fid, v in e0.items():
            e0s[(j, fid)] = v
        sel = (t >= t0) & (t < t1)
        Ps, PSIs, Es = _place(scn, k, t0, e0, bumps, lead, t[sel])
        for i in ids:
            P[i][sel] = Ps[i]
            PSI[i][sel] = PSIs[i]
        for fid, ev in Es.items():
            for key in ev:
                ERR[fid][key][sel] = ev[key]
        prev = (k, t0, e0)
    seg_list = [(k, t0, min(t1, t_end_mission)) for k, t0, t1 in bounds]
    return Flight(t, P, PSI, ERR, e0s, seg_list, t_start)


@dataclass(frozen=True)
class Plan:
    """A kinematic schedule for a straight northbound scenario (paper_fig7), from its file:
    the lead starts at T0 at cruise speed and reaches each waypoint at its acceptance radius
    (an off-grid 0.03 s later, so events fall between telemetry samples); it stops d_stop short
    of the final waypoint."""

    t_start: float
    nav_times: list[float]
    speed: float
    stop_n: float
    h_up: float

    @property
    def switches(self) -> list[float]:
        return self.nav_times[:-1]

    @property
    def t_end(self) -> float:
        return self.nav_times[-1]


T0 = 2.0


def fig7_plan(scn: Scenario) -> Plan:
    acc = scn.mission.acceptance_radius_m
    speed = scn.mission.cruise_speed_mps
    wps = [it.local_neu(scn.origin.geo)[0] for it in scn.mission_plan().items if it.command == 16]
    d_stop = scn.formation_matrices[0][scn.lead_id].d_stop_m
    h_up = scn.formation_matrices[0][scn.lead_id].h_form_up_m
    return Plan(T0, [T0 + (n - acc) / speed + 0.03 for n in wps], speed, wps[-1] - d_stop, h_up)


def fig7_lead(plan: Plan) -> LeadFn:
    """Northbound at cruise speed from T0, stopping d_stop short of the last waypoint; 12 s
    after the last switch it yaws 15 deg to the right while keeping its track (crabbing), so
    the slots rotate with psi_L and not with the track."""

    def lead(t: np.ndarray):
        n = np.clip(plan.speed * (t - plan.t_start), 0.0, plan.stop_n)
        psi = math.radians(15.0) * np.clip((t - plan.switches[-1] - 12.0) / 20.0, 0.0, 1.0)
        return n, np.zeros_like(t), np.full_like(t, plan.h_up), psi

    return lead


def fig7_flight(scn: Scenario, bumps: list[Bump] = ()) -> tuple[Plan, Flight]:
    plan = fig7_plan(scn)
    ks = [scn.formation_index(it.formation) for it in scn.mission.items if it.formation]
    segs = [(scn.initial_formation_index, plan.t_start)] + list(zip(ks, plan.switches))
    fl = synth_flight(scn, fig7_lead(plan), plan.t_start, segs, plan.t_end, plan.t_end + 10.0,
                      bumps)
    return plan, fl


def judged_window(scn: Scenario, fl: Flight, j: int) -> tuple[float, float]:
    """(from, to) of the samples segment j judges: after the settle allowance, before the lead's
    final approach."""
    k, t0, t1 = fl.segments[j]
    r = scn.success.ignore_errors_final_approach_m
    lead = fl.p[scn.lead_id]
    tn, te, _ = scn.final_target_ned_m()
    t_fa = math.inf
    if r is not None:
        within = np.hypot(lead[:, 0] - tn, lead[:, 1] - te) <= r
        t_fa = float(fl.t[within][0]) if within.any() else math.inf
    return t0 + scn.success.settle_time_s, min(t1, t_fa)


# ------------------------------------------------------------------------------------------------
# Writing the tlogs
# ------------------------------------------------------------------------------------------------


def _geodetic(scn: Scenario, p: np.ndarray):
    o = scn.origin
    return pymap3d.ned2geodetic(p[:, 0], p[:, 1], p[:, 2], o.lat_deg, o.lon_deg, o.alt_m)


def _wall(t: float) -> int:
    return WALL0_US + int(round(t * 1e6 / SPEEDUP))


@dataclass
class Encoded:
    """One airship's tlog bytes and the byte offset at which each sample's records start."""

    t: np.ndarray
    offsets: np.ndarray
    data: bytes


def encode_tlogs(scn: Scenario, fl: Flight, lead_events: list[tuple[float, list]],
                 autopilot: int = mav.MAV_AUTOPILOT_PX4) -> dict[int, Encoded]:
    """One tlog per airship: GLOBAL_POSITION_INT + ATTITUDE every DT (sim), HEARTBEAT (of
    `autopilot`) every second, and for the lead MISSION_CURRENT every second (as streamed) plus
    its mission events right after the samples they follow."""
    out = {}
    every = int(round(1.0 / DT))
    for aid in scn.airship_ids:
        m = mav.MAVLink(None, srcSystem=aid, srcComponent=1)
        lat, lon, alt = _geodetic(scn, fl.p[aid])
        h_home = scn.start_geodetic(scn.lead_id).alt_m
        psi = fl.psi[aid]
        v = np.gradient(fl.p[aid], fl.t, axis=0)
        is_lead = aid == scn.lead_id
        evs = sorted(lead_events, key=lambda x: x[0]) if is_lead else []
        ei = 0
        current = None
        buf = bytearray()
        offsets = np.zeros(fl.t.size, dtype=np.int64)
        for k, tk in enumerate(fl.t):
            offsets[k] = len(buf)
            ms = int(round(tk * 1000))
            w = _wall(tk)
            buf += struct.pack(">Q", w) + mav.MAVLink_global_position_int_message(
                ms, int(round(lat[k] * 1e7)), int(round(lon[k] * 1e7)), int(round(alt[k] * 1e3)),
                int(round((alt[k] - h_home) * 1e3)), int(round(v[k, 0] * 100)),
                int(round(v[k, 1] * 100)), int(round(v[k, 2] * 100)),
                int(round(math.degrees(psi[k]) * 100)) % 36000).pack(m)
            buf += struct.pack(">Q", w + 5) + mav.MAVLink_attitude_message(
                ms, 0.0, 0.0, math.remainder(psi[k], 2 * math.pi), 0.0, 0.0, 0.0).pack(m)
            if k % every == 0:
                buf += struct.pack(">Q", w + 9) + mav.MAVLink_heartbeat_message(
                    mav.MAV_TYPE_AIRSHIP, autopilot, 0, 0, 4, 3).pack(m)
                if current is not None:
                    buf += struct.pack(">Q", w + 11) + mav.MAVLink_mission_current_message(
                        *current).pack(m)
            while ei < len(evs) and evs[ei][0] < tk + DT:
                te, msgs = evs[ei]
                for j, msg in enumerate(msgs):
                    buf += struct.pack(">Q", _wall(te) + j) + msg.pack(m)
                    if msg.get_type() == "MISSION_CURRENT":
                        current = (msg.seq, msg.total, msg.mission_state, msg.mission_mode)
                ei += 1
        out[aid] = Encoded(fl.t, offsets, bytes(buf))
    return out


def write_tlogs(enc: dict[int, Encoded], out: Path, t_cut: float | None = None) -> Path:
    """Write airship-<id>.tlog files, optionally only the records before the first sample
    after t_cut (a run stopped then)."""
    out.mkdir(parents=True, exist_ok=True)
    for aid, e in enc.items():
        data = e.data
        if t_cut is not None:
            after = np.flatnonzero(e.t > t_cut + 1e-9)
            if after.size:
                data = data[: e.offsets[after[0]]]
        (out / f"airship-{aid}.tlog").write_bytes(data)
    return out


def mission_events(scn: Scenario, t_start: float, nav_times: list[float], complete: bool,
                   seq_offset: int = 0) -> list[tuple[float, list]]:
    """The lead FC's mission messages, as airship_sitl.fc sends them: MISSION_CURRENT on start
    and on every change, MISSION_ITEM_REACHED for every item (do-items at the time of the
    preceding waypoint), STATUSTEXT "formation switch k" and "mission complete". nav_times: when
    each waypoint is reached (as many as were reached before the log ends). seq_offset 1: an
    ArduPilot FC (home in slot 0, left out of MISSION_CURRENT.total)."""
    items = scn.mission_plan().items
    total = len(items)
    A, C, N = mav.MISSION_STATE_ACTIVE, mav.MISSION_STATE_COMPLETE, mav.MISSION_STATE_NOT_STARTED
    o = seq_offset
    evs: list[tuple[float, list]] = [
        (0.0, [mav.MAVLink_mission_current_message(o, total, N, 0)]),
        (t_start, [mav.MAVLink_mission_current_message(o, total, A, 1)]),
    ]
    t_now = t_start
    navs = list(nav_times)
    for seq, it in enumerate(items):
        if it.command == 16:
            if not navs:
                break
            t_now = navs.pop(0)
        msgs = [mav.MAVLink_mission_item_reached_message(seq + o)]
        if it.command == MAV_CMD_FORMATION_SWITCH:
            msgs.append(mav.MAVLink_statustext_message(
                6, f"formation switch {int(it.param1)}".encode()))
        if seq + 1 < len(items):
            msgs.append(mav.MAVLink_mission_current_message(seq + 1 + o, total, A, 1))
        elif complete:
            msgs += [mav.MAVLink_statustext_message(6, b"mission complete"),
                     mav.MAVLink_mission_current_message(seq + o, total, C, 1)]
        evs.append((t_now, msgs))
    return evs


def expected_settling(scn: Scenario, fl: Flight, j: int, fid: int, bumps: list[Bump]) -> float:
    """Analytic settling time of follower fid in segment j: the later of the decays of e_l and
    e_b below their tolerances and the end of any episode above them."""
    k, t0, t1 = fl.segments[j]
    row = scn.formation_matrices[k][fid]
    tol = {"l": scn.success.distance_error_max_fraction * row.l_d_m,
           "b": scn.success.bearing_error_max_rad}
    e0 = fl.e0[(j, fid)]
    ts = 0.0
    for kind, e in (("l", e0[0]), ("b", e0[1])):
        if abs(e) > tol[kind]:
            ts = max(ts, TAU * math.log(abs(e) / tol[kind]))
    for b in bumps:
        if b.follower == fid and b.kind in tol and t0 <= b.tc < t1 and abs(b.amp) > tol[b.kind]:
            ts = max(ts, b.tc + b.w * (1 - tol[b.kind] / abs(b.amp)) - t0)
    return ts


def _rms_max(x: np.ndarray) -> tuple[float, float]:
    return float(np.sqrt(np.mean(x**2))), float(np.max(np.abs(x)))


# ------------------------------------------------------------------------------------------------
# paper_fig7: a passing flight
# ------------------------------------------------------------------------------------------------

def heading_referenced(scn: Scenario, **success: object) -> Scenario:
    """The scenario judged with bearings from the leader's heading, and any other success keys
    given: the synthetic leads crab off their track on purpose, so the slots must turn with
    psi_L (the "track" reference the shipped files use is tested in test_report_turns)."""
    success = scn.success.model_copy(update={"bearing_reference": "heading", **success})
    return scn.model_copy(update={"success": success})


@pytest.fixture(scope="module")
def fig7() -> Scenario:
    return heading_referenced(load_scenario(FIG7))


@pytest.fixture(scope="module")
def good(fig7: Scenario, tmp_path_factory):
    plan, fl = fig7_flight(fig7)
    d = tmp_path_factory.mktemp("good")
    enc = encode_tlogs(fig7, fl, mission_events(fig7, plan.t_start, plan.nav_times, True))
    write_tlogs(enc, d / "tlogs")
    rep = build_report(fig7, d / "tlogs", d / "out", snapshot_every_s=40.0)
    return fl, rep, d, enc, plan


def test_segments_follow_the_leads_switch_events(fig7: Scenario, good) -> None:
    fl, rep, _, _, plan = good
    assert [s.formation_name for s in rep.segments] == ["line", "column", "v", "oblique_stepped"]
    starts = [s.t_start_s for s in rep.segments]
    assert starts == pytest.approx([plan.t_start] + plan.switches, abs=0.02)
    assert rep.segments[-1].t_end_s == pytest.approx(plan.t_end, abs=0.02)
    assert rep.mission.completed
    assert rep.mission.duration_s == pytest.approx(plan.t_end - plan.t_start, abs=0.03)
    assert rep.mission.seq_offset == 0 and rep.warnings == ()
    # Leaders per segment come from the active formation: A3 follows A2 in the column.
    col = {f.follower_id: f.leader_id for f in rep.segments[1].followers}
    assert col == {2: 1, 3: 2}


def test_settling_times_and_errors_are_the_built_in_ones(fig7: Scenario, good) -> None:
    fl, rep, _, _, plan = good
    checked = 0
    for j, seg in enumerate(rep.segments):
        for f in seg.followers:
            want = expected_settling(fig7, fl, j, f.follower_id, [])
            assert f.settling_time_s is not None
            # the first sample at or after the analytic crossing
            assert want - 0.02 <= f.settling_time_s <= want + DT + 0.02, (j, f.follower_id)
            k, t0, t1 = fl.segments[j]
            sel = (fl.t >= t0) & (fl.t < t1)
            e = fl.err[f.follower_id]
            rms_l, max_l = _rms_max(e["e_l"][sel])
            rms_b, max_b = _rms_max(e["e_b"][sel])
            rms_h, max_h = _rms_max(e["e_h"][sel])
            assert f.whole.rms_distance_m == pytest.approx(rms_l, abs=0.01)
            assert f.whole.max_distance_m == pytest.approx(max_l, abs=0.02)
            assert f.whole.max_distance_pct == pytest.approx(100 * max_l / f.l_d_m, abs=0.07)
            assert f.whole.rms_bearing_deg == pytest.approx(math.degrees(rms_b), abs=0.03)
            assert f.whole.max_bearing_deg == pytest.approx(math.degrees(max_b), abs=0.05)
            assert f.whole.rms_altitude_m == pytest.approx(rms_h, abs=0.005)
            assert f.whole.max_altitude_m == pytest.approx(max_h, abs=0.005)
            after = sel & (fl.t >= f.settled_at_s - 1e-9)
            assert f.settled.samples == int(after.sum())
            assert f.settled.max_bearing_deg == pytest.approx(
                math.degrees(_rms_max(e["e_b"][after])[1]), abs=0.05)
            assert f.settled.max_bearing_deg <= fig7.success.bearing_error_max_deg
            j0, j1 = judged_window(fig7, fl, j)
            assert j1 - j0 > 10.0  # the scenario leaves a judged window in every segment
            assert f.judged_from_s == pytest.approx(j0, abs=DT + 1e-6)
            assert f.judged.samples == pytest.approx((j1 - j0) / DT, abs=1.01)
            checked += 1
    assert checked == 8
    # The stepped oblique starts 10 m too low for both followers (dh = +10 m each); the first
    # sample after the switch has decayed by exp(-0.17 s / TAU).
    stepped = {f.follower_id: f for f in rep.segments[3].followers}
    t_first = math.ceil(plan.switches[2] / DT) * DT
    first = 10.0 * math.exp(-(t_first - plan.switches[2]) / TAU)
    assert stepped[2].whole.max_altitude_m == pytest.approx(first, abs=0.01)
    assert stepped[3].whole.max_altitude_m == pytest.approx(first, abs=0.05)


def test_passing_flight_passes_every_criterion(fig7: Scenario, good) -> None:
    fl, rep, _, _, plan = good
    assert rep.passed, [(c.name, c.detail) for c in rep.criteria if not c.passed]
    assert {c.name for c in rep.criteria} == {"telemetry", "distance_error", "bearing_error",
                                              "min_separation", "lead_target", "mission_completed",
                                              "lead_cross_track", "waypoints"}
    d_stop = fig7.formation_matrices[0][fig7.lead_id].d_stop_m
    assert rep.lead.final_distance_m == pytest.approx(d_stop, abs=0.02)
    assert rep.criterion("lead_target").limit == 10.0
    assert rep.criterion("mission_completed").measured == pytest.approx(plan.t_end, abs=0.02)
    # Separation: brute force over the built positions.
    best = (math.inf, None, None)
    ids = fig7.airship_ids
    for a in ids:
        for b in ids:
            if a < b:
                d = np.linalg.norm(fl.p[a] - fl.p[b], axis=1)
                k = int(np.argmin(d))
                if d[k] < best[0]:
                    best = (float(d[k]), (a, b), float(fl.t[k]))
    assert rep.separation.min_m == pytest.approx(best[0], abs=0.03)
    assert rep.separation.ids == best[1]
    assert rep.separation.t_s == pytest.approx(best[2], abs=DT + 1e-6)
    assert rep.criterion("min_separation").passed and best[0] > 15.0
    assert rep.separation.min_hull_gap_m == pytest.approx(best[0] - 10.5, abs=0.03)


def test_metrics_json_and_plots_are_written(fig7: Scenario, good) -> None:
    _, rep, d, _, _ = good
    doc = json.loads((d / "out" / "metrics.json").read_text())
    assert doc["schema"] == "airship-swarm/metrics" and doc["schema_version"] == 1
    assert doc["passed"] is True and doc["failed"] == []
    assert [s["formation"] for s in doc["segments"]] == ["line", "column", "v", "oblique_stepped"]
    f = doc["segments"][0]["followers"][0]
    assert f["settling_time_s"] == pytest.approx(rep.segments[0].followers[0].settling_time_s)
    assert set(f["judged"]) >= {"samples", "rms_distance_m", "max_distance_pct", "max_bearing_deg"}
    assert {c["name"]: c["passed"] for c in doc["criteria"]}["min_separation"] is True
    assert doc["separation"]["limit_m"] == 15.0
    assert doc["plots"] == {"plan": "plan.png", "side": "side.png", "errors": "errors.png"}
    for name in ("plan.png", "side.png", "errors.png"):
        p = d / "out" / name
        assert p.stat().st_size > 30_000
        img = imread(p)
        assert img.shape[0] > 400 and img.shape[1] > 600
        assert float(np.std(img[..., :3])) > 0.05  # not a blank canvas


# ------------------------------------------------------------------------------------------------
# paper_fig7: faults the report must catch
# ------------------------------------------------------------------------------------------------


def fig7_faults(scn: Scenario) -> list[Bump]:
    """Episodes placed by the schedule: A3 closes to 10 m of A2 in the middle of the column's
    judged window; A2 8 deg off its bearing in the middle of the V's; A2 10 deg off inside the
    line's settle allowance (40 s after the start); A3 8 deg off at the V's last sample, so it
    ends the V unsettled."""
    plan = fig7_plan(scn)
    fl_segs = [plan.t_start] + plan.switches + [plan.t_end]
    settle = scn.success.settle_time_s
    mid = [round((fl_segs[j] + settle + fl_segs[j + 1]) / 2 / DT) * DT for j in range(4)]
    return [
        Bump(3, "l", mid[1], 4.0, -20.0),
        Bump(2, "b", mid[2], 5.0, math.radians(8.0)),
        Bump(2, "b", plan.t_start + 40.0, 6.0, math.radians(10.0)),
        Bump(3, "b", math.floor(plan.switches[2] / DT) * DT, 2.0, math.radians(8.0)),
    ]


@pytest.fixture(scope="module")
def faulty(fig7: Scenario, tmp_path_factory):
    faults = fig7_faults(fig7)
    plan, fl = fig7_flight(fig7, faults)
    d = tmp_path_factory.mktemp("faulty")
    # The FC in its ArduPilot personality keeps home in slot 0: every seq is one higher.
    enc = encode_tlogs(fig7, fl, mission_events(fig7, plan.t_start, plan.nav_times, True,
                                                seq_offset=1), autopilot=mav.MAV_AUTOPILOT_ARDUPILOTMEGA)
    write_tlogs(enc, d / "tlogs")
    return fl, analyse(fig7, load_flight_logs(fig7, d / "tlogs")), faults, d


def test_faults_fail_the_named_criteria(fig7: Scenario, faulty) -> None:
    fl, rep, faults, _ = faulty
    assert rep.mission.seq_offset == 1
    assert [s.formation_name for s in rep.segments] == ["line", "column", "v", "oblique_stepped"]
    assert not rep.passed
    assert set(rep.failed) == {"min_separation", "distance_error", "bearing_error"}
    sep = rep.criterion("min_separation")
    assert sep.measured == pytest.approx(10.0, abs=0.03) and sep.limit == 15.0
    assert rep.separation.ids == (2, 3)
    assert rep.separation.t_s == pytest.approx(faults[0].tc, abs=1e-6)
    assert "airships 2 and 3" in sep.detail
    dist = rep.criterion("distance_error")
    assert dist.measured == pytest.approx(100 * 20.0 / 30.0, abs=0.1)
    assert "airship 3 in segment 1 (column)" in dist.detail
    bear = rep.criterion("bearing_error")
    assert bear.measured == pytest.approx(8.0, abs=0.05)
    assert "airship 2 in segment 2 (v)" in bear.detail
    assert "airship 3 in segment 2 (v)" in bear.detail
    assert "segment 0" not in bear.detail.split("exceeded by")[1]


def test_command_line_exit_status(faulty, tmp_path: Path, capsys) -> None:
    from airship_swarm.report.__main__ import main

    _, _, _, d = faulty
    assert main([str(FIG7), str(d / "tlogs"), str(tmp_path), "--no-plots"]) == 1
    out = capsys.readouterr().out
    assert "FAIL min_separation" in out and "PASS lead_target" in out
    doc = json.loads((tmp_path / "metrics.json").read_text())
    assert doc["passed"] is False and "min_separation" in doc["failed"]
    assert not (tmp_path / "plan.png").exists()


def test_episode_inside_settle_allowance_moves_settling_time_only(fig7: Scenario, faulty) -> None:
    fl, rep, faults, _ = faulty
    a2 = {f.follower_id: f for f in rep.segments[0].followers}[2]
    want = expected_settling(fig7, fl, 0, 2, faults)
    assert want == pytest.approx(40.0 + 6.0 * 0.5)  # the 10 deg peak falls to 5 deg halfway
    assert want - 0.02 <= a2.settling_time_s <= want + DT + 0.02
    assert a2.bearing_ok and a2.whole.max_bearing_deg == pytest.approx(10.0, abs=0.3)
    # The V-segment episode comes after the allowance: A2 counts as settled only once it is
    # back within tolerance after the episode, and the judged window sees the violation.
    v2 = {f.follower_id: f for f in rep.segments[2].followers}[2]
    assert not v2.bearing_ok and v2.distance_ok
    # A3 is off at the V's last sample: never settled there; null in metrics.json.
    v3 = {f.follower_id: f for f in rep.segments[2].followers}[3]
    assert v3.settling_time_s is None and v3.settled_at_s is None and v3.settled.samples == 0
    assert v3.whole.samples > 0 and not v3.bearing_ok
    doc = report_to_dict(rep, fig7)
    f3 = [f for f in doc["segments"][2]["followers"] if f["follower_id"] == 3][0]
    assert f3["settling_time_s"] is None and f3["settled"]["max_bearing_deg"] is None
    assert v2.settled_at_s == pytest.approx(faults[1].tc + 5.0 * (1 - 5.0 / 8.0), abs=DT + 0.02)


def test_cut_logs_and_missing_airship(fig7: Scenario, good, tmp_path: Path) -> None:
    fl, _, d, enc, plan = good
    # The run stopped at 400 s: the lead never arrives, the mission never completes; the cut
    # leaves a torn last frame in the lead's log.
    t_cut = plan.switches[-1] + 30.0
    write_tlogs(enc, tmp_path / "cut", t_cut=t_cut)
    lead_log = tmp_path / "cut" / "airship-1.tlog"
    lead_log.write_bytes(lead_log.read_bytes()[:-9])
    rep = analyse(fig7, load_flight_logs(fig7, tmp_path / "cut"))
    # (and the last waypoint is never passed)
    assert set(rep.failed) == {"lead_target", "mission_completed", "waypoints"}
    assert rep.segments[-1].t_end_s == pytest.approx(t_cut, abs=DT)
    assert rep.airships[0].truncated_tail_bytes > 0
    t_last = math.floor(t_cut / DT + 1e-6) * DT
    tn = fig7.final_target_ned_m()[0]
    assert rep.lead.final_distance_m == pytest.approx(tn - plan.speed * (t_last - T0), abs=0.05)
    # No tlog at all for A3.
    shutil.copytree(d / "tlogs", tmp_path / "two")
    (tmp_path / "two" / "airship-3.tlog").unlink()
    rep2 = analyse(fig7, load_flight_logs(fig7, tmp_path / "two"))
    assert "telemetry" in rep2.failed and "airship(s) [3]" in rep2.criterion("telemetry").detail
    assert "never judged" in rep2.criterion("distance_error").detail


# ------------------------------------------------------------------------------------------------
# paper_fig8: obstacle clearance and errors not judged near it
# ------------------------------------------------------------------------------------------------


def _unicycle_lead(waypoints, t0: float, h_up: float, speed: float = 2.5,
                   rate_deg: float = 4.0) -> LeadFn:
    """A kinematic lead that turns at a bounded rate towards each waypoint in turn."""
    h = 0.05
    ts, ns, es, ps = [0.0], [0.0], [0.0], [0.0]
    n = e = psi = 0.0
    t = t0
    ts.append(t0), ns.append(0.0), es.append(0.0), ps.append(0.0)
    wi = 0
    while wi < len(waypoints) and t < 1000:
        wn, we = waypoints[wi]
        dist = math.hypot(wn - n, we - e)
        last = wi == len(waypoints) - 1
        if dist < (0.3 if last else 3.0):
            wi += 1
            continue
        want = math.atan2(we - e, wn - n)
        dpsi = math.remainder(want - psi, 2 * math.pi)
        psi += max(-math.radians(rate_deg) * h, min(math.radians(rate_deg) * h, dpsi))
        u = min(speed, dist / 2.0) if last else speed
        n += u * math.cos(psi) * h
        e += u * math.sin(psi) * h
        t += h
        ts.append(t), ns.append(n), es.append(e), ps.append(psi)
    T, N, E, PS = (np.array(x) for x in (ts, ns, es, ps))

    def lead(t: np.ndarray):
        tt = np.asarray(t, float)
        h = np.full(tt.shape, h_up)
        return np.interp(tt, T, N), np.interp(tt, T, E), h, np.interp(tt, T, PS)

    lead.t_arrive = float(T[-1])  # type: ignore[attr-defined]
    return lead


@pytest.fixture(scope="module")
def fig8() -> Scenario:
    # The synthetic lead flies its own detour lines 65 m off the tower, not the mission's legs:
    # its cross-track error is not what these tests judge (test_report_turns does).
    return heading_referenced(load_scenario(FIG8), lead_cross_track_max_m=None)


def _fig8_flight(fig8: Scenario, bumps: list[Bump], out: Path | None):
    ob = fig8.obstacles[0]
    tn, te, _ = fig8.final_target_ned_m()
    d_stop = fig8.formation_matrices[0][fig8.lead_id].d_stop_m
    lead = _unicycle_lead([(60.0, ob.east_m - 65.0), (ob.north_m + 200.0, ob.east_m - 65.0),
                           (tn - d_stop, te)], t0=1.0,
                          h_up=fig8.formation_matrices[0][fig8.lead_id].h_form_up_m,
                          speed=fig8.mission.cruise_speed_mps)
    t_end = lead.t_arrive - 5.0  # the FC reports arrival within the acceptance radius
    fl = synth_flight(fig8, lead, 1.0, [(0, 1.0)], t_end, t_end + 4.0, bumps)
    if out is None:
        return fl, None
    write_tlogs(encode_tlogs(fig8, fl, mission_events(fig8, 1.0, [t_end], complete=True)), out)
    return fl, analyse(fig8, load_flight_logs(fig8, out))


def test_obstacle_clearance_and_no_judging_near_it(fig8: Scenario, tmp_path: Path) -> None:
    ob = fig8.obstacles[0]

    def clearance(fl: Flight, aid: int) -> np.ndarray:
        return np.hypot(fl.p[aid][:, 0] - ob.north_m, fl.p[aid][:, 1] - ob.east_m) - ob.radius_m

    # The lead passes 65 m left of the tower's axis; A3 (60 m behind-right of it) passes about
    # 15 m outside the surface. A 10 deg bearing episode right there (which swings A3 10 m
    # closer) is not judged: it is near the obstacle.
    fl0, _ = _fig8_flight(fig8, [], None)
    t_close = float(fl0.t[int(np.argmin(clearance(fl0, 3)))])
    fl, rep = _fig8_flight(fig8, [Bump(3, "b", t_close, 5.0, math.radians(10.0))],
                           tmp_path / "near")
    clear3 = clearance(fl, 3)
    (c,) = rep.obstacles
    assert c.airship_id == 3
    assert c.min_clearance_m == pytest.approx(float(clear3.min()), abs=0.03)
    assert 6.0 < c.min_clearance_m < 14.0
    assert c.min_hull_clearance_m == pytest.approx(c.min_clearance_m - 10.5 / 2, abs=1e-9)
    assert c.t_s == pytest.approx(float(fl.t[int(np.argmin(clear3))]), abs=DT + 1e-6)
    per = dict(c.per_airship)
    for aid in fig8.airship_ids:
        assert per[aid] == pytest.approx(float(clearance(fl, aid).min()), abs=0.03)
    assert rep.criterion("obstacle_clearance").passed
    assert rep.criterion("obstacle_clearance").measured == pytest.approx(c.min_clearance_m)
    assert rep.passed, [(x.name, x.detail) for x in rep.criteria if not x.passed]
    a3 = {f.follower_id: f for f in rep.segments[0].followers}[3]
    assert a3.whole.max_bearing_deg == pytest.approx(10.0, abs=0.05)
    assert a3.judged.max_bearing_deg < 5.0 and a3.judged.samples > 50
    # judged again only settle_time_s after the last sample of A3 or its leader (A1) near the
    # tower, and not in the lead's final approach
    r_near = fig8.success.ignore_errors_near_obstacles_m
    settle = fig8.success.settle_time_s
    near = (clear3 < r_near) | (clearance(fl, 1) < r_near)
    t_last_near = float(fl.t[near][-1])
    j0, j1 = judged_window(fig8, fl, 0)
    assert rep.mission.final_approach_s == pytest.approx(j1, abs=1e-6)
    t_first_near = float(fl.t[near][0])
    assert j0 < t_first_near < t_last_near + settle < j1
    assert a3.judged_from_s == pytest.approx(j0, abs=DT + 1e-6)
    want = ((t_first_near - j0) + (j1 - t_last_near - settle)) / DT
    assert a3.judged.samples == pytest.approx(want, abs=2.01)

    # The same episode away from the obstacle, after the re-settle allowance, fails.
    t_far = round(0.5 * (t_last_near + settle + j1) / DT) * DT
    _, rep2 = _fig8_flight(fig8, [Bump(3, "b", t_far, 3.0, math.radians(10.0))],
                           tmp_path / "far")
    assert rep2.failed == ("bearing_error",)
    assert "airship 3 in segment 0 (oblique)" in rep2.criterion("bearing_error").detail


def test_cylinder_clearance_geometry() -> None:
    tall = ObstacleSpec(north_m=0.0, east_m=0.0, radius_m=10.0)
    low = ObstacleSpec(north_m=0.0, east_m=0.0, radius_m=10.0, top_h_up_m=20.0)
    p = np.array([
        [0.0, 15.0, -5.0],   # beside, below the top: 5 m outside the side
        [0.0, 4.0, -5.0],    # inside: 6 m from the side, 15 m below the top
        [0.0, 4.0, -19.0],   # inside, 1 m below the top
        [0.0, 4.0, -26.0],   # above the top disc
        [0.0, 13.0, -24.0],  # above and beside: to the rim, 3-4-5
    ])
    assert np.allclose(cylinder_clearance_m(tall, p), [5.0, -6.0, -6.0, -6.0, 3.0])
    assert np.allclose(cylinder_clearance_m(low, p), [5.0, -6.0, -1.0, 6.0, 5.0])


def test_mission_start_from_first_item_when_mission_current_lags(fig7: Scenario, good) -> None:
    """The streamed MISSION_CURRENT may show ACTIVE late (here 25 s); the leading
    DO_CHANGE_SPEED item reached at the first mission step gives the start."""
    import dataclasses

    from airship_common.tlog import TimedEvent

    _, _, d, _, plan = good
    logs = load_flight_logs(fig7, d / "tlogs")
    lead = logs[fig7.lead_id]
    A = mav.MISSION_STATE_ACTIVE
    events = []
    for ev in lead.events:
        late = (ev.msg.get_type() == "MISSION_CURRENT" and ev.msg.mission_state == A
                and ev.t_s < plan.t_start + 25.0)
        events.append(dataclasses.replace(ev, t_s=plan.t_start + 25.0) if late else ev)
    assert any(isinstance(e, TimedEvent) and e.t_s == plan.t_start + 25.0 for e in events)
    logs[fig7.lead_id] = dataclasses.replace(lead, events=tuple(sorted(events,
                                                                        key=lambda e: e.t_s)))
    rep = analyse(fig7, logs)
    assert rep.mission.start_source == "MISSION_ITEM_REACHED"
    assert rep.mission.start_s == pytest.approx(plan.t_start, abs=0.02)
    assert rep.segments[0].t_start_s == pytest.approx(plan.t_start, abs=0.02)
