"""`airship-swarm`: launch a scenario's SITL swarm, or fly it end to end and judge it.

    airship-swarm run [SCENARIO] [--speedup K|max] [--out DIR] [--seed N] [--host NAME]
    airship-swarm launch SCENARIO [--speedup K|max] [--endpoints FILE] [--host NAME]
    airship-swarm sweep SWEEP_FILE [--jobs N] [--out DIR] [--seeds N ...] [--quiet]

A scenario with bus.hosts spans machines: `launch SCENARIO --host NAME` on each (the host with
the clock waits for the others' airships), or `run SCENARIO --host CLOCK_HOST` on the clock's
host and `launch SCENARIO --host NAME` on the others. Without --host, `run` flies every airship
on this machine.
"""

from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")

import argparse
import json
import logging
import signal
import sys
import time
from pathlib import Path
from typing import Optional, Sequence

from airship_common.config import ConfigError
from airship_swarm.scenario import REPO_ROOT, ScenarioError, load_scenario

DEFAULT_SCENARIO = REPO_ROOT / "configs" / "scenarios" / "paper_fig7.yaml"
DEFAULT_SWEEP_PORT_OFFSET = 2000
"""Port offset of a sweep's first job slot: clear of a swarm at offset 0 and of a ground station
on UDP 14550, which would otherwise hear every run's airships."""


def parse_speedup(text: str) -> Optional[float]:
    """'max' -> None (as fast as possible); otherwise a positive number."""
    if text == "max":
        return None
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--speedup: expected a number or 'max', got {text!r}") from None
    if not v > 0.0:
        raise argparse.ArgumentTypeError(f"--speedup must be positive, got {v}")
    return v


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="airship-swarm", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="fly a scenario end to end, write the report, exit 0 iff it passes")
    r.add_argument("scenario", nargs="?", default=str(DEFAULT_SCENARIO))
    r.add_argument("--speedup", type=parse_speedup, default=None, help="K or 'max' (default max)")
    r.add_argument("--out", default="out", help="report directory (default ./out)")
    r.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
    r.add_argument("--port-offset", type=int, default=0)
    r.add_argument("--quiet", action="store_true")
    r.add_argument("--module-clock", choices=("auto", "vehicle", "master"), default="auto",
                   help="what the formation modules step with: their vehicles, or the master's second "
                        "phase (auto: the master at real time on one host, else the vehicles; the "
                        "flight is the same)")
    r.add_argument("--host", default=None, metavar="NAME",
                   help="fly a bus.hosts scenario from its clock's host NAME; the other hosts run `launch --host`")
    r.add_argument("--start-timeout", type=float, default=120.0, metavar="S",
                   help="with --host: wall seconds to wait for the other hosts' airships (default 120)")
    la = sub.add_parser("launch", help="start the swarm and keep it up until SIGINT/SIGTERM")
    la.add_argument("scenario")
    la.add_argument("--speedup", type=parse_speedup, default=1.0, help="K or 'max' (default 1: real time)")
    la.add_argument("--endpoints", default=None, help="write the endpoint map (JSON) here when ready")
    la.add_argument("--module-clock", choices=("auto", "vehicle", "master"), default="auto",
                    help="as for run")
    la.add_argument("--port-offset", type=int, default=0)
    la.add_argument("--run-dir", default=None, help="logs and state (default: a temporary directory)")
    la.add_argument("--host", default=None, metavar="NAME",
                    help="the bus.hosts entry of this machine: start only its airships (required with bus.hosts)")
    la.add_argument("--start-timeout", type=float, default=120.0, metavar="S",
                    help="wall seconds to wait for every airship to join (default 120)")
    la.add_argument("--tlog-dir", default=None, metavar="DIR",
                    help="record this host's airships' GCS-link .tlogs here and serve them to the clock "
                         "host's `run` (default: RUN_DIR/tlogs on a host without the clock, none otherwise)")
    sw = sub.add_parser("sweep", help="fly a scenario over seeds and a wind grid in parallel runs, write the "
                                      "table and plot, exit 0 iff every run passes (docs/sweep.md)")
    sw.add_argument("sweep_file")
    sw.add_argument("--jobs", type=int, default=None, metavar="N",
                    help="runs at a time (default: the number of cores)")
    sw.add_argument("--out", default=None, metavar="DIR", help="output directory (default ./sweep-out/<sweep name>)")
    sw.add_argument("--seeds", type=int, nargs="+", default=None, metavar="N", help="fly these seeds instead of the file's")
    sw.add_argument("--port-offset", type=int, default=DEFAULT_SWEEP_PORT_OFFSET, metavar="K",
                    help=f"port offset of the first job slot; the others follow it (default {DEFAULT_SWEEP_PORT_OFFSET})")
    sw.add_argument("--quiet", action="store_true", help="no progress bar (CI, logs): the summary only")
    for q in (r, la, sw):
        q.add_argument("--log-level", default="WARNING")
    return p


def _load(path: str):
    try:
        sc = load_scenario(path)
    except (ScenarioError, ConfigError) as exc:
        print(f"airship-swarm: {exc}", file=sys.stderr)
        sys.exit(2)
    for line in sc.warnings:   # what the formation will fly differently (airship_swarm.feasibility)
        print(f"airship-swarm: {line}", file=sys.stderr)
    return sc


def _host_known(sc, a) -> bool:
    """Whether --host names an entry of the scenario's bus.hosts (or is not given); says why not."""
    try:
        sc.host_part(a.host)
    except KeyError as exc:
        print(f"airship-swarm: {a.scenario}: --host: {exc.args[0]}", file=sys.stderr)
        return False
    return True


def cmd_run(a) -> int:
    from airship_swarm.report import turn_line
    from airship_swarm.run import RunError, run_scenario

    sc = _load(a.scenario)
    if not _host_known(sc, a):
        return 2
    if a.host is not None and a.seed is not None:
        print(f"airship-swarm: --seed with --host: the other hosts' formation modules take the scenario's "
              f"seed ({sc.seed}); set seed in {a.scenario} instead", file=sys.stderr)
        return 2
    if a.seed is not None:
        sc = sc.model_copy(update={"seed": a.seed})
    out = Path(a.out)
    where = "" if a.host is None else f" from host {a.host}"
    print(f"airship-swarm: flying {sc.name} ({len(sc.airships)} airships){where}, "
          f"speedup {'max' if a.speedup is None else a.speedup}, report in {out}/", flush=True)
    try:
        result, report = run_scenario(sc, out, a.speedup, seed=a.seed, port_offset=a.port_offset, quiet=a.quiet,
                                      host=a.host, start_timeout_s=a.start_timeout if a.host else 60.0,
                                      module_clock=None if a.module_clock == "auto" else a.module_clock)
    except RunError as exc:
        print(f"airship-swarm: {a.scenario}: {exc}", file=sys.stderr)
        return 2
    except RuntimeError as exc:   # a process died, the clock failed, a host did not come
        print(f"airship-swarm: {sc.name}: {exc}", file=sys.stderr)
        return 1
    print(f"airship-swarm: {sc.name}: sim {result.sim_time_s:.1f} s in {result.wall_time_s:.1f} s wall "
          f"({result.sim_time_s / max(result.wall_time_s, 1e-9):.1f}x), mission "
          f"{'complete' if result.completed else 'NOT complete'}")
    for c in report.criteria:
        measured = "-" if c.measured is None else f"{c.measured:.3g}"
        limit = "" if c.limit is None else f" {c.comparison} {c.limit:g}"
        print(f"  {'ok  ' if c.passed else 'FAIL'} {c.name}: {measured} {c.unit}{limit}")
    for t in report.turns:
        print(f"  {turn_line(t)}")
    print(f"airship-swarm: {'PASS' if result.passed else 'FAIL'} ({out / 'metrics.json'})")
    return 0 if result.passed else 1


def cmd_launch(a) -> int:
    import tempfile

    from airship_common.lockstep import LockstepError
    from airship_swarm.launcher import Swarm, SwarmOptions
    from airship_swarm.status import StatusBoard

    sc = _load(a.scenario)
    if sc.host_names and a.host is None:
        print(f"airship-swarm: {a.scenario}: bus.hosts spreads the swarm over hosts "
              f"({', '.join(sc.host_names)}): give --host NAME for this machine", file=sys.stderr)
        return 2
    if not _host_known(sc, a):
        return 2
    run_dir = Path(a.run_dir) if a.run_dir else Path(tempfile.mkdtemp(prefix=f"airship-swarm-{sc.name}-"))
    stop = {"now": False}

    def _stop(*_: object) -> None:
        stop["now"] = True

    signal.signal(signal.SIGINT, _stop)
    signal.signal(signal.SIGTERM, _stop)
    tlog_dir = Path(a.tlog_dir) if a.tlog_dir else None
    if tlog_dir is None and not sc.host_part(a.host).runs_clock:
        tlog_dir = run_dir / "tlogs"
    if tlog_dir is not None:
        tlog_dir.mkdir(parents=True, exist_ok=True)
    opts = SwarmOptions(speedup=a.speedup, run_dir=run_dir, port_offset=a.port_offset, host=a.host,
                        tlog_dir=tlog_dir, module_clock=None if a.module_clock == "auto" else a.module_clock)
    with Swarm(sc, opts) as swarm:
        try:
            swarm.start(timeout_s=a.start_timeout)
        except (RuntimeError, LockstepError) as exc:
            print(f"airship-swarm: {exc}", file=sys.stderr)
            return 1
        eps = swarm.endpoints()
        print(json.dumps(eps, indent=2), flush=True)
        if a.endpoints:
            swarm.write_endpoints(Path(a.endpoints))
        board = StatusBoard(swarm)
        try:
            board.run(lambda: stop["now"] or swarm.finished())
        except RuntimeError as exc:
            print(f"airship-swarm: {exc}", file=sys.stderr)
            return 1
        finally:
            board.close()
        if swarm.finished():
            if swarm.clock_vanished:
                print(f"airship-swarm: the clock of host {swarm.clock_host!r} vanished without ending "
                      "the run (its launcher killed, or the link to it lost)", file=sys.stderr)
                return 1
            print(f"airship-swarm: host {swarm.clock_host!r} ended the run", file=sys.stderr)
    return 0


def main(argv: Optional[Sequence[str]] = None) -> int:
    a = build_parser().parse_args(argv)
    logging.basicConfig(level=a.log_level.upper(), format="%(name)s %(levelname)s %(message)s")
    if a.cmd == "sweep":
        from airship_swarm.sweep.command import cmd_sweep

        return cmd_sweep(a)
    return cmd_run(a) if a.cmd == "run" else cmd_launch(a)


if __name__ == "__main__":
    sys.exit(main())
