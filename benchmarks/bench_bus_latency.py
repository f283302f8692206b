"""One-way latency of a 100-byte MAVLink payload through the router between two processes.

Prints JSON. A publisher process (client) publishes with SwarmBus.publish_mavlink at a fixed
rate; a subscriber process (client) receives with SwarmBus.subscribe_mavlink (callback on the
zenoh receive thread) and computes now - t_send from CLOCK_MONOTONIC, which is system-wide on
Linux and so comparable across processes. The router runs in this (third) process.

    .venv/bin/python benchmarks/bench_bus_latency.py [--count 1000] [--rate 100]
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import platform
import struct
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from airship_common.bus import SwarmBus, mavlink_key  # noqa: E402
from airship_common.zenoh_config import free_tcp_port, open_client, open_router  # noqa: E402

SWARM = "bench-bus"
SYSID = 1
PAYLOAD_B = 100
WARMUP = 50
_HDR = struct.Struct("<qq")  # seq, CLOCK_MONOTONIC ns at send


def _subscriber(ep: str, n: int, ready: mp.Event, out: mp.Queue) -> None:
    lat_ns: list[int] = []
    done = threading.Event()

    def on_frames(frames: bytes) -> None:
        seq, t_ns = _HDR.unpack_from(frames)
        lat_ns.append(time.clock_gettime_ns(time.CLOCK_MONOTONIC) - t_ns)
        if seq >= n + WARMUP - 1:
            done.set()

    with open_client(ep) as s, SwarmBus(s, SWARM) as bus:
        bus.subscribe_mavlink(SYSID, on_frames)
        ready.set()
        done.wait(120.0)
    out.put(lat_ns[WARMUP:] if len(lat_ns) > WARMUP else lat_ns)


def _publisher(ep: str, n: int, rate_hz: float, ready: mp.Event) -> None:
    ready.wait(60.0)
    with open_client(ep) as s, SwarmBus(s, SWARM) as bus:
        probe = s.declare_publisher(mavlink_key(SWARM, SYSID))
        while not probe.matching_status.matching:
            time.sleep(0.01)
        probe.undeclare()
        pad = bytes(PAYLOAD_B - _HDR.size)
        period = 1.0 / rate_hz
        t_next = time.monotonic()
        for seq in range(n + WARMUP):
            t_next += period
            time.sleep(max(0.0, t_next - time.monotonic()))
            bus.publish_mavlink(SYSID, _HDR.pack(seq, time.clock_gettime_ns(time.CLOCK_MONOTONIC))
                                + pad)
        time.sleep(0.5)


def _pct(sorted_us: list[float], p: float) -> float:
    i = min(len(sorted_us) - 1, max(0, round(p / 100.0 * (len(sorted_us) - 1))))
    return round(sorted_us[i], 1)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=1000, help="measured samples (after 50 warm-up)")
    ap.add_argument("--rate", type=float, default=100.0, help="publish rate (Hz)")
    args = ap.parse_args()
    ctx = mp.get_context("spawn")
    ep = f"tcp/127.0.0.1:{free_tcp_port()}"
    with open_router(ep, store=False):
        ready, out = ctx.Event(), ctx.Queue()
        sub = ctx.Process(target=_subscriber, args=(ep, args.count, ready, out))
        pub = ctx.Process(target=_publisher, args=(ep, args.count, args.rate, ready))
        sub.start()
        pub.start()
        lat_ns = out.get(timeout=60.0 + args.count / args.rate)
        pub.join(10.0)
        sub.join(10.0)
    us = sorted(x / 1000.0 for x in lat_ns)
    print(json.dumps({
        "benchmark": "bus_latency",
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                    "load_avg_1min": os.getloadavg()[0]},
        "path": "client process -> python router process -> client process, loopback tcp",
        "payload_bytes": PAYLOAD_B,
        "rate_hz": args.rate,
        "received": len(us),
        "expected": args.count,
        "one_way_us": {"p50": _pct(us, 50), "p90": _pct(us, 90), "p99": _pct(us, 99),
                       "max": round(us[-1], 1), "min": round(us[0], 1)},
    }, indent=2))


if __name__ == "__main__":
    main()
