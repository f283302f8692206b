"""Lockstep clock throughput: ticks per second with N participant processes doing no work.

Prints JSON: for N = 1, 3, 10 participants (separate processes, clients of one Python router on
loopback) and for two-phase (default) and one-phase ticks, the ticks per second the master
achieved with ``speedup=None`` and the per-tick overhead (mean wall time from publishing a tick
to its last ack). The per-tick overhead bounds ``--speedup max``: a run with quantum q cannot
go faster than q / overhead.

    .venv/bin/python benchmarks/bench_lockstep.py [--seconds 2] [--participants 1 3 10]
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import platform
import signal
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from airship_common.bus import SwarmBus  # noqa: E402
from airship_common.lockstep import ClockStopped, LockstepClock, LockstepMaster  # noqa: E402
from airship_common.zenoh_config import free_tcp_port, open_client, open_router  # noqa: E402

SWARM = "bench-lockstep"
QUANTUM_S = 0.1


def _participant(ep: str, name: str) -> None:
    def on_term(_sig: int, _frm: object) -> None:
        raise SystemExit(0)

    signal.signal(signal.SIGTERM, on_term)
    with open_client(ep) as s:
        bus = SwarmBus(s, SWARM)
        clock = LockstepClock(bus, name)
        try:
            while True:
                clock.wait_tick(timeout_s=30.0)
                clock.drained()
                clock.ack()
        except ClockStopped:
            pass
        finally:
            clock.close()
            bus.close()


def bench(ep: str, n: int, two_phase: bool, seconds: float) -> dict:
    ctx = mp.get_context("spawn")
    procs = [ctx.Process(target=_participant, args=(ep, f"p{i}")) for i in range(n)]
    for p in procs:
        p.start()
    try:
        with open_client(ep) as s, SwarmBus(s, SWARM) as bus, \
                LockstepMaster(bus, n, quantum_s=QUANTUM_S, two_phase=two_phase) as master:
            master.wait_for_participants(timeout_s=60.0)
            for _ in range(50):  # warm-up
                master.step()
            k0, t0 = master.tick_index, time.monotonic()
            while time.monotonic() - t0 < seconds:
                master.step()
            wall = time.monotonic() - t0
            ticks = master.tick_index - k0
            stats = master.stats()
            master.stop()
    finally:
        for p in procs:
            p.join(10.0)
            if p.exitcode is None:
                p.terminate()
                p.join(5.0)
    return {
        "participants": n,
        "two_phase": two_phase,
        "ticks": ticks,
        "ticks_per_s": round(ticks / wall, 1),
        "per_tick_overhead_us": round(1e6 * wall / ticks, 1),
        "mean_round_trip_us": round(1e6 * stats.mean_round_trip_s, 1),
        "max_speedup_at_quantum_0.1s": round(QUANTUM_S * ticks / wall, 1),
        "resent_messages": stats.resent_messages,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=2.0, help="measured wall time per case")
    ap.add_argument("--participants", type=int, nargs="+", default=[1, 3, 10])
    args = ap.parse_args()
    ep = f"tcp/127.0.0.1:{free_tcp_port()}"
    results = []
    with open_router(ep, store=False):
        for n in args.participants:
            for two_phase in (True, False):
                results.append(bench(ep, n, two_phase, args.seconds))
    print(json.dumps({
        "benchmark": "lockstep",
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                    "load_avg_1min": os.getloadavg()[0]},
        "router": "python zenoh session, mode router, loopback tcp",
        "quantum_s": QUANTUM_S,
        "results": results,
    }, indent=2))


if __name__ == "__main__":
    main()
