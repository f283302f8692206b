"""Speed-up of a full scenario at ``--speedup max``: sim seconds per wall second.

Runs the in-process equivalent of ``airship-swarm run configs/scenarios/paper_fig7.yaml --speedup
max`` (airship_swarm.launcher.Swarm + airship_swarm.run.fly, the same code `run` uses), and prints
JSON with

- sim seconds per wall second: over the lockstep clock's life (LockstepMaster stats) and over the
  whole command including start-up and the report;
- the LockstepMaster stats (mean round trip per tick = tick overhead + the slowest participant's
  work);
- CPU seconds and RSS per process type (sitl, autopilot, launcher = this process: router, master,
  ground station), read from /proc/<pid>/stat and /proc/<pid>/status when the clock starts and
  just before the swarm stops (flight = the difference; start-up = imports, numba cache, links);
- the machine's CPU over the flight (/proc/stat): busy, idle, the swarm's own, other = what
  else ran meanwhile (a run with other_s well above zero shared the cores) and busy_fraction;
- the machine's speed for Python before and after (swarm_bench_util.python_speed_ms, ms of a
  fixed workload, lower is faster): a rough sign of the host's state, which moved the same
  code's speed-up between 22.8x and 36.5x (benchmarks/README.md, session 6);
- whether the scenario passed (a fast but failed flight is no result);
- with ``--two-hosts``: the scenario split as a swarm over two hosts would fly it, on this
  machine (bus.hosts: the lead and the clock on one launcher, the other airships on a second with
  its own router, linked router to router; the formation modules are then clients of their
  routers, not peers): what spanning hosts costs before any network does;
- with ``--profile DIR``: every child runs under cProfile (AIRSHIP_PROFILE_DIR) and the top
  functions by own time per process type are added. Profiling slows the run; its speed-up is
  printed but is not the benchmark's figure.

    .venv/bin/python benchmarks/bench_speedup.py [--scenario configs/scenarios/paper_fig7.yaml]
        [--profile /tmp/prof] [--out /tmp/bench_speedup] [--port-offset 16000] [--two-hosts]
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import pstats
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from swarm_bench_util import (
    DEFAULT_PORT_OFFSET,
    FIG7,
    load,
    lockstep_stats,
    machine,
    machine_cpu_s,
    machine_share,
    python_speed_ms,
    per_kind,
    sample_swarm,
)

WAITS = ("acquire' of '_thread.lock", "select", "poll", "sleep", "recv_into")


def top_costs(prof_dir: Path, top: int = 12) -> dict:
    """Per process type, summed over the type's processes: the share of profiled time spent
    waiting (lock acquire = waiting for the next tick or phase, select/poll/sleep), the functions
    with the most own time (tottime) outside those waits, and the project functions with the most
    cumulative time. cProfile (run by the launcher with its default timer) measures wall time:
    on 2 busy cores, time a process spends descheduled lands in whatever it was running."""
    out = {}
    kinds: dict[str, list[Path]] = {}
    for p in sorted(prof_dir.glob("*.prof")):
        kinds.setdefault(p.stem.split("-")[0], []).append(p)
    for kind, files in kinds.items():
        st = pstats.Stats(*[str(f) for f in files])
        total = st.total_tt
        own, cum = [], []
        wait_s = 0.0
        for (fn, line, name), (_cc, nc, tt, ct, _callers) in st.stats.items():
            label = f"{Path(fn).name if fn != '~' else ''}:{line}({name})"
            if any(w in name for w in WAITS):
                wait_s += tt
                continue
            own.append((tt, ct, nc, label))
            if "/work/main/" in fn and "<module>" not in name and "main" != name:
                cum.append((ct, tt, nc, f"{Path(fn).parent.name}/{Path(fn).name}:{line}({name})"))
        own.sort(reverse=True)
        cum.sort(reverse=True)
        out[kind] = {
            "processes": len(files),
            "profiled_s_total": round(total, 2),
            "waiting_share": round(wait_s / total, 3) if total else None,
            "top_tottime": [
                {
                    "function": r[3],
                    "tottime_s": round(r[0], 2),
                    "share": round(r[0] / total, 3) if total else None,
                    "calls": r[2],
                }
                for r in own[:top]
            ],
            "top_cumtime": [
                {
                    "function": r[3],
                    "cumtime_s": round(r[0], 2),
                    "calls": r[2],
                    "ms_per_call": round(1e3 * r[0] / r[2], 3) if r[2] else None,
                }
                for r in cum[:top]
            ],
        }
    return out


def split_over_two_hosts(scenario_path: Path, out_dir: Path) -> Path:
    """A copy of the scenario with bus.hosts: 'base' (the lead, the clock) and 'field' (the
    other airships), each router on its own loopback port, field's connected to base's."""
    import yaml

    from airship_common.zenoh_config import free_tcp_port
    from airship_swarm.scenario import AIRSHIP_MODELS_DIR

    sc = load(scenario_path)
    d = yaml.safe_load(scenario_path.read_text())
    base, field = free_tcp_port(), free_tcp_port()
    d["bus"] = {**d.get("bus", {}), "hosts": [
        {"name": "base", "airships": [sc.lead_id], "clock": True, "router_listen": [f"tcp/127.0.0.1:{base}"]},
        {"name": "field", "airships": [i for i in sc.airship_ids if i != sc.lead_id],
         "router_listen": [f"tcp/127.0.0.1:{field}"], "router_connect": [f"tcp/127.0.0.1:{base}"]}]}
    for a in d["airships"]:
        a["model"] = str((AIRSHIP_MODELS_DIR / a["model"]).resolve())
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"{scenario_path.stem}_two_hosts.yaml"
    path.write_text(yaml.safe_dump(d, sort_keys=False))
    return path


class _Swarms:
    """The launchers of a split run as one for sample_swarm: every child of each."""

    def __init__(self, swarms) -> None:
        self.children = [c for sw in swarms for c in sw.children]


def run(scenario_path: Path, out_dir: Path, port_offset: int, profile: Path | None,
        two_hosts: bool = False, module_clock: str | None = None) -> dict:
    from airship_swarm.launcher import Swarm, SwarmOptions
    from airship_swarm.report import build_report
    from airship_swarm.run import fly

    if profile is not None:
        profile.mkdir(parents=True, exist_ok=True)
        for old in profile.glob("*.prof"):
            old.unlink()
        os.environ["AIRSHIP_PROFILE_DIR"] = str(profile)
    else:
        os.environ.pop("AIRSHIP_PROFILE_DIR", None)
    if two_hosts:
        scenario_path = split_over_two_hosts(scenario_path, out_dir)
    sc = load(scenario_path)
    out_dir.mkdir(parents=True, exist_ok=True)
    tlogs = out_dir / "tlogs"
    tlogs.mkdir(exist_ok=True)
    for old in tlogs.glob("*.tlog"):
        old.unlink()
    load_before = os.getloadavg()
    speed_before = python_speed_ms()
    wall0 = time.monotonic()
    def opts(host: str | None) -> SwarmOptions:
        return SwarmOptions(speedup=None, run_dir=out_dir if host is None else out_dir / host, tlog_dir=tlogs,
                            port_offset=port_offset, host=host, module_clock=module_clock)

    field = Swarm(sc, opts("field")) if two_hosts else None
    try:
        if field is not None:
            field.start()
        with Swarm(sc, opts("base" if two_hosts else None)) as swarm:
            swarm.start(hold_at_s=0.0)
            every = _Swarms([swarm] + ([field] if field is not None else []))
            wall_started = time.monotonic()
            started = sample_swarm(every)
            machine0 = machine_cpu_s()
            result = fly(swarm)
            samples = sample_swarm(every)
            machine1 = machine_cpu_s()
            assert swarm.master is not None
            stats = lockstep_stats(swarm.master)
            clock_wall_s = stats["wall_time_s"]
    finally:
        if field is not None:
            field.stop()
    wall_stopped = time.monotonic()
    cpu = per_kind(samples, clock_wall_s, started)
    report = build_report(sc, tlogs, out_dir)
    wall_end = time.monotonic()
    out = {
        "scenario": str(scenario_path),
        "airships": len(sc.airships),
        "two_hosts": two_hosts,
        "module_clock": swarm.module_clock,
        "profiled": profile is not None,
        "passed": bool(report.passed),
        "mission_completed": result.completed,
        "sim_time_s": round(stats["sim_time_s"], 2),
        "speedup_clock": round(stats["achieved_speedup"], 2),
        "speedup_whole_command": round(stats["sim_time_s"] / (wall_end - wall0), 2),
        "wall_s": {
            "start_up": round(wall_started - wall0, 2),
            "clock": round(clock_wall_s, 2),
            "stop": round(wall_stopped - wall_started - result.wall_time_s, 2),
            "report": round(wall_end - wall_stopped, 2),
            "total": round(wall_end - wall0, 2),
        },
        "lockstep": stats,
        "mean_round_trip_ms": round(1e3 * stats["mean_round_trip_s"], 3),
        "cpu_per_process_type": cpu,
        "cpu_ms_per_tick_per_process": {
            k: round(1e3 * v["cpu_s_mean"] / max(1, stats["ticks"]), 3) for k, v in cpu.items()
        },
        "cpu_start_up_per_process_type": per_kind(started, wall_started - wall0),
        "machine_cpu_during_flight": machine_share(
            machine0, machine1, sum(v["cpu_s_total"] for v in cpu.values())),
        "python_speed_ms_before_after": [speed_before, python_speed_ms()],
        "load_avg_before": [round(x, 2) for x in load_before],
        "load_avg_after": [round(x, 2) for x in os.getloadavg()],
    }
    if profile is not None:
        out["profile"] = top_costs(profile)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", type=Path, default=FIG7)
    ap.add_argument("--out", type=Path, default=Path("/tmp/bench_speedup"))
    ap.add_argument("--port-offset", type=int, default=DEFAULT_PORT_OFFSET)
    ap.add_argument(
        "--profile",
        type=Path,
        default=None,
        help="also run once under cProfile, profiles into this directory",
    )
    ap.add_argument("--no-plain", action="store_true", help="only the profiled run")
    ap.add_argument("--two-hosts", action="store_true", help="fly the scenario split over two launchers (bus.hosts)")
    ap.add_argument("--module-clock", choices=("vehicle", "master"), default=None,
                    help="what the formation modules step with (default: the launcher's choice, vehicle at max)")
    args = ap.parse_args()
    logging.basicConfig(level=logging.WARNING)
    runs = []
    if not args.no_plain:
        runs.append(run(args.scenario, args.out / "plain", args.port_offset, None, args.two_hosts, args.module_clock))
    if args.profile is not None:
        runs.append(run(args.scenario, args.out / "profiled", args.port_offset, args.profile, args.two_hosts,
                        args.module_clock))
    print(
        json.dumps(
            {
                "benchmark": "speedup",
                "target": ">= 30x sim s per wall s on 2 cores",
                "machine": machine(),
                "runs": runs,
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
