"""Real-time capacity: the largest N for which an N-airship swarm holds real time at --speedup 1.

For each N (default 1, 5, 10, 20, 50, 100) a scenario is generated from
configs/scenarios/paper_fig7.yaml (swarm_bench_util.swarm_scenario: as800 airships, followers in a
chain or a binary tree, start grid spacing 30 m > the 15 m safety distance), the swarm is
started with the launcher at speedup 1, the formation set and the lead's mission are uploaded,
every airship is armed (followers OFFBOARD, lead MISSION), and after a warm-up the swarm is
measured for --sim-seconds of sim time:

- clock: LockstepMaster behind_ticks in the window, the sim clock's lag behind the wall schedule
  (sampled at 5 Hz: (wall - wall0) * K - sim time) at the window's end and its maximum, and the
  window's sim seconds per wall second;
- telemetry: GLOBAL_POSITION_INT per airship in its GCS-link .tlog, counted by the message's
  time_boot_ms (sim time) and by the record's wall timestamp over the window, against the
  SR_POS_HZ default of 5 Hz;
- memory: VmRSS of every sitl and autopilot process (/proc/<pid>/status) and the launcher's, and
  their PSS (/proc/<pid>/smaps_rollup: shared library pages split among the processes);
- CPU: cores used per process type over the window (/proc/<pid>/stat).

"Holds real time" = window speed-up >= 0.99, lag at the window's end <= 2 quanta (0.2 s), and
every airship's telemetry rate within 5 % of 5 Hz in both sim and wall time.

Memory guard: after the first N is measured, an N whose extrapolated PSS (per-airship PSS x N +
launcher) exceeds --mem-limit-gb (default 18) or what the machine has available is not run
("not run: would need X GB"). Everything is stopped between points.

    .venv/bin/python benchmarks/bench_capacity.py [--n 1,5,10,20,50,100] [--sim-seconds 40]
        [--warmup-s 10] [--layout chain|tree] [--port-offset 16000]
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from swarm_bench_util import (
    DEFAULT_PORT_OFFSET,
    load,
    lockstep_stats,
    machine,
    mem_available_gb,
    per_kind,
    sample_swarm,
    start_flight,
    swarm_scenario,
    wait_sim,
)

NOMINAL_POS_HZ = 5.0  # SR_POS_HZ default (airship_sitl/fc/params.py)
RATE_TOLERANCE = 0.05


def telemetry_rates(
    tlog_dir: Path, ids: list[int], t0_s: float, t1_s: float, w0_unix_s: float, w1_unix_s: float
) -> dict:
    """GLOBAL_POSITION_INT per airship over the window, per sim second and per wall second."""
    from airship_common.tlog import MSG_GLOBAL_POSITION_INT, read_tlog

    out = {}
    for i in ids:
        path = tlog_dir / f"airship-{i}.tlog"
        n_sim = n_wall = 0
        if path.exists():
            for wall_us, m in read_tlog(path, msg_ids={MSG_GLOBAL_POSITION_INT}):
                if m.get_srcSystem() != i:
                    continue
                if t0_s <= m.time_boot_ms / 1000.0 < t1_s:
                    n_sim += 1
                if w0_unix_s <= wall_us / 1e6 < w1_unix_s:
                    n_wall += 1
        out[i] = (n_sim / (t1_s - t0_s), n_wall / (w1_unix_s - w0_unix_s))
    return out


def measure(
    n: int, layout: str, sim_seconds: float, warmup_s: float, port_offset: int, work: Path,
    lease_ms: int | None = None,
) -> dict:
    from airship_swarm.launcher import Swarm, SwarmOptions

    os.environ.pop("AIRSHIP_PROFILE_DIR", None)
    sc = load(swarm_scenario(n, layout, work / "scenarios", lease_ms=lease_ms))
    run_dir = work / f"n{n}"
    tlogs = run_dir / "tlogs"
    tlogs.mkdir(parents=True, exist_ok=True)
    for old in tlogs.glob("*.tlog"):
        old.unlink()
    opts = SwarmOptions(speedup=1.0, run_dir=run_dir, tlog_dir=tlogs, port_offset=port_offset)
    w_start = time.monotonic()
    clients = []
    with Swarm(sc, opts) as swarm:
        swarm.start(timeout_s=60.0 + 8.0 * n)
        w_up = time.monotonic()
        master = swarm.master
        assert master is not None
        clients = start_flight(swarm)
        w_flying = time.monotonic()
        t_fly = swarm.sim_time()
        wait_sim(swarm, t_fly + warmup_s, wall_timeout_s=10 * warmup_s + 60)
        t0, w0, u0 = swarm.sim_time(), time.monotonic(), time.time()
        st0 = master.stats()
        base = sample_swarm(swarm)
        lags = []
        t_end = t0 + sim_seconds
        deadline = w0 + 4 * sim_seconds + 60
        while swarm.sim_time() < t_end and time.monotonic() < deadline:
            swarm.check_children()
            if swarm.clock_error is not None:
                raise RuntimeError(f"lockstep clock failed: {swarm.clock_error}")
            wall0 = master.wall_start_monotonic
            lags.append((time.monotonic() - wall0) * 1.0 - master.sim_time())
            time.sleep(0.2)
        t1, w1, u1 = swarm.sim_time(), time.monotonic(), time.time()
        wall0 = master.wall_start_monotonic
        lag_end = (time.monotonic() - wall0) - master.sim_time()
        samples = sample_swarm(swarm)
        st1 = master.stats()
        for c in clients:
            c.close()
        clients = []
    w_stopped = time.monotonic()
    rates = telemetry_rates(tlogs, list(sc.airship_ids), t0, t1, u0, u1)
    lo, hi = NOMINAL_POS_HZ * (1 - RATE_TOLERANCE), NOMINAL_POS_HZ * (1 + RATE_TOLERANCE)
    sim_rates = [r[0] for r in rates.values()]
    wall_rates = [r[1] for r in rates.values()]
    telemetry_ok = all(lo <= r <= hi for r in sim_rates + wall_rates)
    window_speedup = (t1 - t0) / (w1 - w0)
    quantum = sc.simulation.formation_period_s
    clock_ok = window_speedup >= 0.99 and lag_end <= 2 * quantum
    kinds = per_kind(samples, w1 - w0, base)
    rss_airship = sum(kinds[k]["rss_mib_mean"] for k in ("sitl", "autopilot") if k in kinds)
    return {
        "n": n,
        "layout": layout,
        "holds_real_time": bool(clock_ok and telemetry_ok),
        "clock_keeps_up": bool(clock_ok),
        "telemetry_within_5pct": bool(telemetry_ok),
        "window_sim_s": round(t1 - t0, 2),
        "window_wall_s": round(w1 - w0, 2),
        "window_speedup": round(window_speedup, 4),
        "lag_end_s": round(lag_end, 3),
        "lag_max_s": round(max(lags + [lag_end]), 3),
        "behind_ticks_window": st1.behind_ticks - st0.behind_ticks,
        "mean_round_trip_ms_window": round(
            1e3
            * (st1.mean_round_trip_s * st1.ticks - st0.mean_round_trip_s * st0.ticks)
            / max(1, st1.ticks - st0.ticks),
            3,
        ),
        "lockstep_whole_run": lockstep_stats(master),
        "gpi_hz_sim": {"min": round(min(sim_rates), 3), "max": round(max(sim_rates), 3)},
        "gpi_hz_wall": {"min": round(min(wall_rates), 3), "max": round(max(wall_rates), 3)},
        "rss_mib_per_airship": round(rss_airship, 1),
        "pss_mib_per_airship": round(
            sum(kinds[k]["pss_mib_mean"] for k in ("sitl", "autopilot") if k in kinds), 1
        ),
        "rss_gib_total": round(sum(s.rss_mib for s in samples.values()) / 1024, 2),
        "per_process_type": kinds,
        "wall_s": {
            "start_up": round(w_up - w_start, 1),
            "upload_arm": round(w_flying - w_up, 1),
            "stop": round(w_stopped - w1, 1),
        },
        "load_avg_end": [round(x, 2) for x in os.getloadavg()],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", default="1,5,10,20,50,100", help="comma-separated swarm sizes")
    ap.add_argument("--sim-seconds", type=float, default=40.0, help="measured window (sim s)")
    ap.add_argument("--warmup-s", type=float, default=10.0, help="sim s flown before the window")
    ap.add_argument("--layout", choices=("chain", "tree"), default="chain")
    ap.add_argument("--mem-limit-gb", type=float, default=18.0)
    ap.add_argument("--port-offset", type=int, default=DEFAULT_PORT_OFFSET)
    ap.add_argument("--work", type=Path, default=None, help="run directory (default: a temp dir)")
    ap.add_argument("--lease-ms", type=int, default=30_000,
                    help="Zenoh lease of the generated scenarios (bus.lease_ms): an overloaded swarm "
                    "slows down instead of losing a starved participant (default %(default)s)")
    args = ap.parse_args()
    logging.basicConfig(level=logging.WARNING)
    sizes = sorted({int(x) for x in args.n.split(",") if x.strip()})
    work = args.work or Path(tempfile.mkdtemp(prefix="bench_capacity_"))
    points = []
    per_airship_gib = launcher_gib = None
    for n in sizes:
        if per_airship_gib is not None:
            need = n * per_airship_gib + launcher_gib
            avail = mem_available_gb()
            if need > args.mem_limit_gb or need > 0.9 * avail:
                points.append(
                    {
                        "n": n,
                        "not_run": f"would need {need:.1f} GB "
                        f"(limit {args.mem_limit_gb} GB, available {avail:.1f} GB)",
                    }
                )
                continue
        try:
            p = measure(n, args.layout, args.sim_seconds, args.warmup_s, args.port_offset, work,
                        args.lease_ms)
        except Exception as e:  # noqa: BLE001 - a point that fails is reported, the curve goes on
            points.append({"n": n, "failed": f"{type(e).__name__}: {e}"[:2000]})
            print(json.dumps(points[-1]), file=sys.stderr, flush=True)
            continue
        points.append(p)
        print(
            json.dumps(
                {
                    k: p[k]
                    for k in (
                        "n",
                        "holds_real_time",
                        "window_speedup",
                        "lag_end_s",
                        "gpi_hz_wall",
                        "rss_mib_per_airship",
                    )
                }
            ),
            file=sys.stderr,
            flush=True,
        )
        # PSS, not RSS: the airships share their interpreter's and libraries' pages, and RSS
        # counts them once per process (276 MiB RSS, 137 MiB PSS per airship at N = 50).
        per_airship_gib = p["pss_mib_per_airship"] / 1024
        launcher_gib = p["per_process_type"].get("launcher", {}).get("rss_mib_max", 0) / 1024
    held = [p["n"] for p in points if p.get("holds_real_time")]
    print(
        json.dumps(
            {
                "benchmark": "capacity",
                "target": "largest N holding real time >= 50",
                "machine": machine(),
                "speedup": 1.0,
                "sim_seconds": args.sim_seconds,
                "warmup_s": args.warmup_s,
                "lease_ms": args.lease_ms,
                "nominal_gpi_hz": NOMINAL_POS_HZ,
                "largest_n_holding_real_time": max(held) if held else None,
                "points": points,
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
