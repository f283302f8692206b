"""Shared parts of the swarm benchmarks (bench_speedup, bench_capacity, bench_formation_latency):
measuring running processes from outside through /proc, generating N-airship scenarios from
configs/scenarios/paper_fig7.yaml, and flying a started swarm without waiting for the mission.

Nothing here changes how the swarm runs; it only reads /proc and the launcher's public objects.
"""

from __future__ import annotations

import math
import os
import platform
import re
import time
from dataclasses import dataclass
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parents[1]
FIG7 = REPO / "configs" / "scenarios" / "paper_fig7.yaml"
CLK_TCK = os.sysconf("SC_CLK_TCK")
PAGE_KB = os.sysconf("SC_PAGE_SIZE") // 1024
DEFAULT_PORT_OFFSET = 16000  # ports 30550..32154: below the ephemeral range, off the tests' default


def machine() -> dict:
    """Machine facts every benchmark prints (the machine is shared: the load average matters)."""
    la = os.getloadavg()
    return {
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
        "load_avg_1_5_15min": [round(x, 2) for x in la],
        "mem_total_gb": round(_meminfo_kb("MemTotal") / 2**20, 1),
    }


def _meminfo_kb(key: str) -> int:
    for line in Path("/proc/meminfo").read_text().splitlines():
        if line.startswith(key + ":"):
            return int(line.split()[1])
    return 0


def mem_available_gb() -> float:
    return _meminfo_kb("MemAvailable") / 2**20


@dataclass
class ProcSample:
    """One process read from /proc: CPU seconds (user + system), resident memory (MiB) and
    proportional set size (MiB: shared pages divided among the processes sharing them, so the
    PSS of all processes adds up to the memory they really use; RSS counts shared libraries in
    every process)."""

    pid: int
    cpu_s: float
    rss_mib: float
    pss_mib: float = float("nan")
    threads_cpu_s: dict = None  # type: ignore[assignment]  # thread name -> CPU s (rx-*, tx-*: zenoh)


def read_proc(pid: int) -> ProcSample | None:
    """utime + stime from /proc/<pid>/stat (fields 14, 15, in clock ticks) and VmRSS from
    /proc/<pid>/status; None when the process is gone."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
        status = Path(f"/proc/{pid}/status").read_text()
    except (FileNotFoundError, ProcessLookupError):
        return None
    fields = stat[stat.rindex(")") + 2 :].split()  # the command name may contain spaces
    cpu = (int(fields[11]) + int(fields[12])) / CLK_TCK
    rss_kb = 0
    for line in status.splitlines():
        if line.startswith("VmRSS:"):
            rss_kb = int(line.split()[1])
    pss_kb = float("nan")
    try:
        for line in Path(f"/proc/{pid}/smaps_rollup").read_text().splitlines():
            if line.startswith("Pss:"):
                pss_kb = int(line.split()[1])
    except (FileNotFoundError, ProcessLookupError, PermissionError):
        pass
    return ProcSample(pid, cpu, rss_kb / 1024.0, pss_kb / 1024.0, _threads(pid))


def machine_cpu_s() -> tuple[float, float]:
    """(busy, idle) CPU seconds of the whole machine since boot, summed over its cores, from the
    first line of /proc/stat (busy = user + nice + system + irq + softirq + steal; idle = idle +
    iowait). The difference of two readings minus a swarm's own CPU is what else ran meanwhile."""
    f = [int(x) for x in Path("/proc/stat").read_text().splitlines()[0].split()[1:]]
    user, nice, system, idle, iowait, irq, softirq, steal = (f + [0] * 8)[:8]
    return (user + nice + system + irq + softirq + steal) / CLK_TCK, (idle + iowait) / CLK_TCK


def python_speed_ms(rounds: int = 5) -> float:
    """The machine's speed for this interpreter right now: best of `rounds` timings (ms) of one
    fixed pure-Python workload on one core (lower is faster). On this shared host it moved by
    tens of percent within minutes; taken before and after a run it tracks the run's speed only
    loosely."""
    best = math.inf
    for _ in range(rounds):
        t0 = time.perf_counter()
        acc = 0
        for i in range(200_000):
            acc += i * i % 7
        best = min(best, time.perf_counter() - t0)
    return round(1e3 * best, 2)


def machine_share(before: tuple[float, float], after: tuple[float, float], swarm_cpu_s: float) -> dict:
    """CPU seconds of the machine between two `machine_cpu_s` readings: busy, idle, the swarm's
    own (sum over its processes), other = busy - swarm (anything else that ran: a benchmark is
    only as good as this is small) and busy_fraction = busy / (busy + idle), how much of the
    machine's cores the run kept busy."""
    busy, idle = after[0] - before[0], after[1] - before[1]
    return {"busy_s": round(busy, 2), "idle_s": round(idle, 2), "swarm_s": round(swarm_cpu_s, 2),
            "other_s": round(max(0.0, busy - swarm_cpu_s), 2),
            "busy_fraction": round(busy / (busy + idle), 3) if busy + idle > 0 else 0.0}


def _threads(pid: int) -> dict[str, float]:
    """CPU seconds per thread name (digits folded: zenoh's rx-0, rx-1 -> rx-*; the Python main
    thread and threads it started are named "python" or by their thread name)."""
    out: dict[str, float] = {}
    for t in Path(f"/proc/{pid}/task").glob("*"):
        try:
            st = (t / "stat").read_text()
        except (FileNotFoundError, ProcessLookupError):
            continue
        name = re.sub(r"\d+$", "*", st[st.index("(") + 1 : st.rindex(")")])
        f = st[st.rindex(")") + 2 :].split()
        out[name] = out.get(name, 0.0) + (int(f[11]) + int(f[12])) / CLK_TCK
    return out


def sample_swarm(swarm) -> dict[str, ProcSample]:
    """/proc samples of every child of a launcher.Swarm and of this (launcher) process."""
    out: dict[str, ProcSample] = {}
    for c in swarm.children:
        if c.proc is not None:
            s = read_proc(c.proc.pid)
            if s is not None:
                out[c.name] = s
    s = read_proc(os.getpid())
    if s is not None:
        out["launcher"] = s
    return out


def kind_of(name: str) -> str:
    return name.split("-")[0]  # sitl-3 -> sitl, autopilot-3 -> autopilot, launcher


def per_kind(
    samples: dict[str, ProcSample], wall_s: float, base: dict[str, ProcSample] | None = None
) -> dict:
    """CPU and memory per process type: count, total and mean CPU seconds (since `base` if
    given), share of one core over `wall_s`, mean and max RSS (MiB)."""
    kinds: dict[str, list[tuple[float, float, float]]] = {}
    threads: dict[str, dict[str, float]] = {}
    for name, s in samples.items():
        cpu = s.cpu_s - (base[name].cpu_s if base and name in base else 0.0)
        kinds.setdefault(kind_of(name), []).append((cpu, s.rss_mib, s.pss_mib))
        th = threads.setdefault(kind_of(name), {})
        b = base[name].threads_cpu_s if base and name in base and base[name].threads_cpu_s else {}
        for tn, c in (s.threads_cpu_s or {}).items():
            th[tn] = th.get(tn, 0.0) + c - b.get(tn, 0.0)
    out = {}
    for k, v in sorted(kinds.items()):
        cpus = [c for c, _, _ in v]
        rss = [r for _, r, _ in v]
        pss = [p for _, _, p in v]
        out[k] = {
            "processes": len(v),
            "cpu_s_total": round(sum(cpus), 2),
            "cpu_s_mean": round(sum(cpus) / len(v), 3),
            "cores_used_total": round(sum(cpus) / wall_s, 3) if wall_s > 0 else None,
            "rss_mib_mean": round(sum(rss) / len(v), 1),
            "rss_mib_max": round(max(rss), 1),
            "pss_mib_mean": round(sum(pss) / len(v), 1),
            "cpu_s_mean_by_thread": {
                tn: round(c / len(v), 3)
                for tn, c in sorted(threads[k].items(), key=lambda x: -x[1])
                if c / len(v) >= 0.005
            },
        }
    return out


def lockstep_stats(master) -> dict:
    st = master.stats()
    d = {k: getattr(st, k) for k in st.__dataclass_fields__}
    for k, v in list(d.items()):
        if isinstance(v, float):
            d[k] = round(v, 6)
        elif isinstance(v, dict):
            d[k] = {kk: round(vv, 6) for kk, vv in v.items()}
        elif isinstance(v, (set, frozenset, tuple, list)):
            d[k] = sorted(v) if isinstance(v, (set, frozenset)) else list(v)
    return d


# ------------------------------------------------------------------------------------------------
# N-airship scenarios
# ------------------------------------------------------------------------------------------------


def swarm_scenario(
    n: int,
    layout: str,
    out_dir: Path,
    *,
    spacing_m: float = 30.0,
    leg_m: float = 2000.0,
    sim_limit_s: float = 3600.0,
    lease_ms: int | None = None,
) -> Path:
    """Write an N-airship scenario (as800 model, fig7's origin, calm air) to out_dir and return
    its path. layout "chain": airship i+1 follows airship i, 30 m straight behind (a column);
    "tree": binary tree, airship i follows airship i // 2, children 45 deg behind-left and
    behind-right. Start poses are the formation slots on a grid so no two airships start closer
    than spacing_m (>= the 15 m safety distance of fig7). The lead flies one long northbound leg,
    so the formation is flying (not waiting) for the whole measurement. ``lease_ms``: the
    scenario's Zenoh lease (`bus.lease_ms`; None: the default 2000 ms)."""
    base = yaml.safe_load(FIG7.read_text())
    ships, rows = [], []
    rows.append({"id": 1, "leader": 0, "l_d_m": 5.0, "dgamma_d_deg": 0.0, "dh_m": 40.0})
    cols = max(1, round(n**0.5))
    for i in range(1, n + 1):
        # Grid start: rows behind the lead; an airship settles into its slot from there.
        r, c = divmod(i - 1, cols)
        east = (c - (cols - 1) / 2.0) * spacing_m
        ships.append(
            {
                "id": i,
                "model": "as800.yaml",
                "start": {
                    "north_m": -r * spacing_m,
                    "east_m": east,
                    "h_up_m": 40.0,
                    "yaw_deg": 0.0,
                },
            }
        )
        if i == 1:
            continue
        if layout == "chain":
            rows.append(
                {"id": i, "leader": i - 1, "l_d_m": spacing_m, "dgamma_d_deg": 0.0, "dh_m": 0.0}
            )
        elif layout == "tree":
            side = 45.0 if i % 2 else -45.0
            rows.append(
                {"id": i, "leader": i // 2, "l_d_m": spacing_m, "dgamma_d_deg": side, "dh_m": 0.0}
            )
        else:
            raise ValueError(f"layout {layout!r}: expected chain or tree")
    sc = {
        "name": f"bench_{layout}_{n}",
        "description": f"benchmark swarm: {n} as800 airships, followers in a {layout}",
        "seed": base["seed"],
        "origin": base["origin"],
        "airships": ships,
        "wind": {"W20_mps": 0.0, "turbulence": "none"},
        "obstacles": [],
        "formations": [{"name": layout, "rows": rows}],
        "initial_formation": layout,
        "mission": {
            "acceptance_radius_m": 10.0,
            "cruise_speed_mps": 2.5,
            "items": [{"waypoint": {"north_m": leg_m, "east_m": 0.0, "h_up_m": 40.0}}],
        },
        "success": dict(base["success"], max_sim_duration_s=sim_limit_s),
        "simulation": base["simulation"],
    }
    if lease_ms is not None:
        sc["bus"] = {"lease_ms": int(lease_ms)}
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"bench_{layout}_{n}.yaml"
    path.write_text(yaml.safe_dump(sc, sort_keys=False))
    return path


def load(path: Path):
    from airship_swarm.scenario import load_scenario

    return load_scenario(path, airships_dir=REPO / "configs" / "airships")


def start_flight(swarm) -> list:
    """On a started swarm: airship_swarm.run.start_flight (formation set, mission, arm, modes);
    returns the open VehicleClients (the caller closes them)."""
    from airship_swarm.run import start_flight as run_start_flight

    return list(run_start_flight(swarm).values())


def wait_sim(swarm, t_s: float, wall_timeout_s: float) -> None:
    """Block until the free-running clock passes sim time t_s (raises if a child died)."""
    deadline = time.monotonic() + wall_timeout_s
    while swarm.sim_time() < t_s:
        swarm.check_children()
        if swarm.clock_error is not None:
            raise RuntimeError(f"lockstep clock failed: {swarm.clock_error}")
        if time.monotonic() > deadline:
            raise TimeoutError(f"sim time {swarm.sim_time():.1f} s did not reach {t_s:.1f} s")
        time.sleep(0.1)
