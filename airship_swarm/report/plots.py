"""The report's plots in the manner of the paper's Figs. 7 and 8 (matplotlib, Agg backend).

- plan.png: plan view (east right, north up, metres, equal scale), one panel per formation
  segment like the panels A-D of Fig. 7; every trajectory (faint outside the segment), formation
  snapshots every ``snapshot_every_s`` of sim time (each airship drawn as an ellipse of its hull
  length along its heading, a dashed line from each follower to its leader), the mission's legs
  (dash-dotted, from the lead's start through the waypoints), waypoints, the final target circle
  and the obstacles.
- side.png: altitude (m above the origin) over sim time for every airship, the followers'
  desired altitude (leader + dh) dotted, formation segments marked.
- errors.png: distance error (% of l_d), bearing error (deg) and altitude error (m) of every
  follower over sim time, bold where the success criteria judge them; tolerance bands, segment
  boundaries, the settle allowances, the lead's turn windows (orange; the allowance after each
  lighter) and the lead's final approach shaded.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Circle, Ellipse  # noqa: E402

from airship_swarm.report.analysis import Report  # noqa: E402
from airship_swarm.report.legs import mission_legs  # noqa: E402
from airship_swarm.scenario import Scenario  # noqa: E402

_MAX_PANELS = 6


def _colours(ids: list[int]) -> dict[int, tuple[float, ...]]:
    cmap = plt.get_cmap("tab10")
    return {aid: cmap(k % 10) for k, aid in enumerate(sorted(ids))}


def _hull_m(scenario: Scenario, aid: int) -> tuple[float, float]:
    try:
        h = scenario.airship(aid).airship_model.hull
        return float(h.length_m), float(h.D_m)
    except (AttributeError, KeyError):
        return 10.0, 3.0


def _segment_windows(report: Report) -> list[tuple[str, float, float]]:
    segs = [(f"{chr(65 + s.index) if s.index < 26 else s.index}: {s.formation_name}",
             s.t_start_s, s.t_end_s) for s in report.segments]
    if not segs or len(segs) > _MAX_PANELS:
        t0 = min((float(tr.t_s[0]) for tr in report.tracks.values() if len(tr)), default=0.0)
        t1 = max((float(tr.t_s[-1]) for tr in report.tracks.values() if len(tr)), default=1.0)
        return [("whole flight", t0, t1)]
    return segs


def _active_matrix(report: Report, scenario: Scenario, t: float):
    k = scenario.initial_formation_index
    for s in report.segments:
        if s.t_start_s <= t:
            k = s.formation_index
    return scenario.formation_matrices[k]


def plot_plan(report: Report, scenario: Scenario, path: Path, snapshot_every_s: float) -> Path:
    """Write the plan view (module docstring)."""
    ids = sorted(report.tracks)
    col = _colours(list(scenario.airship_ids))
    windows = _segment_windows(report)
    legs = report.legs or mission_legs(scenario)
    wps = [leg.end_ne_m for leg in legs]
    boxes = []
    for _, t0, t1 in windows:
        pts = [tr.p_ned_m[(tr.t_s >= t0) & (tr.t_s <= t1), :2] for tr in report.tracks.values()]
        pts = [p for p in pts if p.size]
        allp = np.vstack(pts) if pts else np.zeros((1, 2))
        n0, e0 = allp.min(axis=0) - 20.0
        n1, e1 = allp.max(axis=0) + 20.0
        hn, he = n1 - n0, e1 - e0
        if he < 0.4 * hn:  # keep a very long, narrow leg readable
            c = 0.5 * (e0 + e1)
            e0, e1 = c - 0.2 * hn, c + 0.2 * hn
        if hn < 0.4 * he:
            c = 0.5 * (n0 + n1)
            n0, n1 = c - 0.2 * he, c + 0.2 * he
        boxes.append((n0, n1, e0, e1))
    ratios = [(b[3] - b[2]) / (b[1] - b[0]) for b in boxes]
    height = 9.0
    width = min(22.0, max(6.5, height * 0.95 * sum(ratios) + 1.2))
    fig, axes = plt.subplots(
        1, len(windows), figsize=(width, height), squeeze=False,
        gridspec_kw={"width_ratios": ratios}, layout="constrained",
    )
    r_near = scenario.success.ignore_errors_near_obstacles_m
    for ax, (title, t0, t1), (n0, n1, e0, e1) in zip(axes[0], windows, boxes):
        for ob in scenario.obstacles:
            ax.add_patch(Circle((ob.east_m, ob.north_m), ob.radius_m, facecolor="0.55",
                                edgecolor="0.2", alpha=0.8, zorder=1))
            if r_near is not None:
                ax.add_patch(Circle((ob.east_m, ob.north_m), ob.radius_m + r_near, fill=False,
                                    ls=":", color="0.4", lw=0.8, zorder=1))
            if ob.name:
                ax.annotate(ob.name, (ob.east_m, ob.north_m), ha="center", va="center",
                            fontsize=8, color="white", zorder=2)
        if legs:
            ne = np.array([legs[0].start_ne_m] + [leg.end_ne_m for leg in legs])
            ax.plot(ne[:, 1], ne[:, 0], "-.", color="0.45", lw=0.9, zorder=2, label="legs")
        if wps:
            w = np.array(wps)
            ax.plot(w[:, 1], w[:, 0], "x", color="k", ms=8, mew=1.5, zorder=3, label="waypoints")
            tn, te, _ = report.lead.target_ned_m
            ax.add_patch(Circle((te, tn), scenario.success.lead_target_radius_m, fill=False,
                                ls="--", color="k", lw=0.8, zorder=3))
        for aid in ids:
            tr = report.tracks[aid]
            if not len(tr):
                continue
            ax.plot(tr.p_ned_m[:, 1], tr.p_ned_m[:, 0], color=col[aid], lw=0.6, alpha=0.3)
            m = (tr.t_s >= t0) & (tr.t_s <= t1)
            ax.plot(tr.p_ned_m[m, 1], tr.p_ned_m[m, 0], color=col[aid], lw=1.4,
                    label=f"A{aid}" + (" (lead)" if aid == scenario.lead_id else ""))
        if snapshot_every_s > 0 and math.isfinite(t1 - t0):
            for ts in np.arange(t0, t1 + 1e-9, snapshot_every_s):
                matrix = _active_matrix(report, scenario, float(ts))
                pos = {}
                for aid in ids:
                    tr = report.tracks[aid]
                    p = tr.p_ned_at(np.array([ts]))[0]
                    if np.isfinite(p[0]):
                        pos[aid] = (p, float(tr.psi_at(np.array([ts]))[0]))
                for aid, (p, _) in pos.items():
                    if aid in matrix and not matrix[aid].is_lead and matrix[aid].leader_id in pos:
                        q = pos[matrix[aid].leader_id][0]
                        ax.plot([p[1], q[1]], [p[0], q[0]], ls="--", color="0.35", lw=0.7,
                                zorder=4)
                for aid, (p, psi) in pos.items():
                    length, dia = _hull_m(scenario, aid)
                    ax.add_patch(Ellipse((p[1], p[0]), length, max(dia, 0.3 * length),
                                         angle=90.0 - math.degrees(psi), facecolor=col[aid],
                                         edgecolor="k", lw=0.5, zorder=5))
        ax.set_xlim(e0, e1)
        ax.set_ylim(n0, n1)
        ax.set_aspect("equal", adjustable="box")
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("east (m)")
        ax.grid(True, lw=0.3, alpha=0.5)
    axes[0][0].set_ylabel("north (m)")
    if axes[0][-1].get_legend_handles_labels()[0]:
        axes[0][-1].legend(loc="best", fontsize=8)
    title = (f"{report.scenario}: plan view, snapshots every {snapshot_every_s:g} s "
             "(dashed: follower to leader)")
    if scenario.obstacles and r_near is not None:
        title += f"\ndotted: {r_near:g} m around obstacles, formation errors not judged inside"
    fig.suptitle(title, fontsize=11)
    fig.savefig(path, dpi=110, bbox_inches="tight")  # equal-scale panels leave empty margins
    plt.close(fig)
    return path


def _mark_segments(ax, report: Report, label: bool) -> None:
    for s in report.segments:
        ax.axvline(s.t_start_s, color="0.3", lw=0.8, ls=":")
        if label:
            ax.annotate(s.formation_name, (s.t_start_s, 1.0), xycoords=("data", "axes fraction"),
                        xytext=(3, -12), textcoords="offset points", fontsize=8, color="0.2")
    if report.mission.end_s is not None:
        ax.axvline(report.mission.end_s, color="0.3", lw=0.8, ls=":")


def plot_side(report: Report, scenario: Scenario, path: Path) -> Path:
    """Write the side view: altitude over sim time (module docstring)."""
    col = _colours(list(scenario.airship_ids))
    fig, ax = plt.subplots(figsize=(11, 4.5))
    for aid in sorted(report.tracks):
        tr = report.tracks[aid]
        if len(tr):
            ax.plot(tr.t_s, tr.h_up_m, color=col[aid], lw=1.3,
                    label=f"A{aid}" + (" (lead)" if aid == scenario.lead_id else ""))
    for fid, es in sorted(report.errors.items()):
        tr = report.tracks[fid]
        h = np.interp(es.t_s, tr.t_s, tr.h_up_m) - es.altitude_m
        ax.plot(es.t_s, h, color=col[fid], lw=0.9, ls=":")
    _mark_segments(ax, report, label=True)
    lo, hi = ax.get_ylim()
    if hi - lo < 10.0:  # level flight: show metres, not the telemetry's millimetre steps
        mid = 0.5 * (lo + hi)
        ax.set_ylim(mid - 5.0, mid + 5.0)
    ax.ticklabel_format(axis="y", useOffset=False)
    ax.set_xlabel("sim time (s)")
    ax.set_ylabel("altitude above origin (m)")
    ax.set_title(f"{report.scenario}: side view (dotted: desired altitude, leader + dh)",
                 fontsize=11)
    ax.grid(True, lw=0.3, alpha=0.5)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_errors(report: Report, scenario: Scenario, path: Path) -> Path:
    """Write the formation errors over sim time (module docstring)."""
    crit = scenario.success
    col = _colours(list(scenario.airship_ids))
    fig, axes = plt.subplots(3, 1, figsize=(11, 8.5), sharex=True)
    rows = (
        ("distance_pct", "distance error (% of l_d)", crit.distance_error_max_pct),
        ("bearing_deg", "bearing error (deg)", crit.bearing_error_max_deg),
        ("altitude_m", "altitude error (m)", None),
    )
    for ax, (attr, label, tol) in zip(axes, rows):
        peak = 0.0
        for fid, es in sorted(report.errors.items()):
            y = getattr(es, attr)
            ax.plot(es.t_s, y, color=col[fid], lw=0.8, alpha=0.45)
            # Bold where the criteria judge the sample; NaN breaks the line between windows
            # (and across segment boundaries).
            yj = np.where(es.judged, y, np.nan)
            yj[1:][np.diff(es.segment) != 0] = np.nan
            ax.plot(es.t_s, yj, color=col[fid], lw=1.8, label=f"A{fid}")
            if y.size:
                peak = max(peak, float(np.nanmax(np.abs(y))))
        if tol is not None:
            ax.axhspan(-tol, tol, color="tab:green", alpha=0.12, lw=0)
            ax.axhline(tol, color="tab:green", lw=0.6)
            ax.axhline(-tol, color="tab:green", lw=0.6)
            lim = max(3.0 * tol, min(peak * 1.1, 8.0 * tol))
            ax.set_ylim(-lim, lim)  # large transients are clipped: the band stays readable
        else:
            lim = max(1.0, 1.1 * peak)  # at least +-1 m: millimetre quantisation is not news
            ax.set_ylim(-lim, lim)
        for s in report.segments:
            ax.axvspan(s.t_start_s, min(s.t_start_s + crit.settle_time_s, s.t_end_s),
                       color="0.85", alpha=0.6, lw=0)
        for w in report.turns:
            ax.axvspan(w.t_start_s, w.t_end_s, color="tab:orange", alpha=0.25, lw=0)
            ax.axvspan(w.t_end_s, w.t_end_s + crit.turn_settle_s, color="tab:orange", alpha=0.08,
                       lw=0)
        if report.mission.final_approach_s is not None:
            t_end = report.segments[-1].t_end_s if report.segments else None
            if t_end is not None and t_end > report.mission.final_approach_s:
                ax.axvspan(report.mission.final_approach_s, t_end, facecolor="none",
                           edgecolor="0.6", hatch="//", lw=0)
        _mark_segments(ax, report, label=ax is axes[0])
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set_ylabel(label)
        ax.grid(True, lw=0.3, alpha=0.5)
    if axes[0].get_legend_handles_labels()[0]:
        axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("sim time (s)")
    turns = (f";\norange: the lead's turn windows, then {crit.turn_settle_s:g} s allowance"
             if report.turns else "")
    fig.suptitle(f"{report.scenario}: formation errors, bold where judged (green: tolerance; grey: "
                 f"settle allowance {crit.settle_time_s:g} s; hatched: lead's final approach"
                 f"{turns})", fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_plots(
    report: Report, scenario: Scenario, out_dir: Path, *, snapshot_every_s: float = 30.0
) -> Mapping[str, Path]:
    """Write plan.png, side.png and errors.png into out_dir; returns name -> path."""
    from airship_swarm.report import PLOT_FILES

    out_dir.mkdir(parents=True, exist_ok=True)
    return {
        "plan": plot_plan(report, scenario, out_dir / PLOT_FILES["plan"], snapshot_every_s),
        "side": plot_side(report, scenario, out_dir / PLOT_FILES["side"]),
        "errors": plot_errors(report, scenario, out_dir / PLOT_FILES["errors"]),
    }
