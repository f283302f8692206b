"""Formation loop latency: from the leader's position message leaving its process to the
follower's next setpoint, p50 and p99, measured from outside the swarm on the loopback wire.

Method. A packet socket (AF_PACKET on "lo", kernel time stamps SO_TIMESTAMPNS, a classic BPF
filter so only the packets below are copied) runs in a separate capture process and records:

- L: each TCP segment a module sends to the Zenoh router that carries a MAVLink 2
  GLOBAL_POSITION_INT frame of system id s (the module of airship s publishing its vehicle's
  position: autopilot.transport.publish_own -> SwarmBus.publish_mavlink). Its time stamp is the
  moment the module's write() reached the loopback device: "leaving its process".
- S: each UDP datagram to airship f's SITL companion port (15900 + K + f) carrying
  SET_POSITION_TARGET_LOCAL_NED (the module of airship f sending its setpoint); its
  time_boot_ms is the module's tick time.

A module publishes its vehicle's state of tick k (the SITLs step first in each tick, docs/
transport.md "Phases"), so an L of airship s belongs to tick k = the time_boot_ms of the
GLOBAL_POSITION_INT it carries / quantum. (Before the phases this was read off s's own next
setpoint; Zenoh's transmit thread can put L on the wire after s's own setpoint datagram, and then
that pairing was one tick off: ~1 % of the samples at ~100 ms, the whole p99.) A follower f of s
waits for s's sample of tick k and acts on it with its setpoint of the same tick
(autopilot/module.py, leader_sync "tick", the default in lockstep): latency = t(S_f, k) -
t(L_s, k). With --leader-sync previous the modules run the old way (AIRSHIP_LEADER_SYNC=previous:
they read at tick k+1 what was sent at tick k, docs/transport.md) and the pairing is k -> k+1.
Pairs (leader, follower) are every follower with its leader (a chain: i-1 -> i).

Error: both time stamps are the kernel's, on one clock, taken in dev_queue_xmit on lo (a few us
after the system call). Nothing inside the measured processes changes. A Zenoh sample split
over two TCP segments would be missed (counted in "unmatched"); the capture's kernel drop
counter is printed. The capture process costs CPU on the shared 2 cores (its cores used are
printed too).

    .venv/bin/python benchmarks/bench_formation_latency.py [--n 20] [--speedup 1|max]
        [--sim-seconds 30] [--warmup-s 10] [--layout chain|tree] [--leader-sync tick|previous]

Needs CAP_NET_RAW (root) for the packet socket.
"""

from __future__ import annotations

import argparse
import json
import logging
import multiprocessing as mp
import os
import re
import socket
import struct
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from airship_common.mavframes import V2_MAGIC, split_frames  # noqa: E402
from swarm_bench_util import (
    DEFAULT_PORT_OFFSET,
    load,
    lockstep_stats,
    machine,
    start_flight,
    swarm_scenario,
    wait_sim,
)

ETH_P_ALL = 0x0003
PACKET_OUTGOING = 4
SO_TIMESTAMPNS = 35
SOL_PACKET = 263
PACKET_STATISTICS = 6
SO_ATTACH_FILTER = 26
SO_RCVBUFFORCE = 33
MSG_GPI = 33
MSG_SET_POSITION_TARGET_LOCAL_NED = 84
_SKF_AD_PKTTYPE = -0x1000 + 4


def _filter_prog(router_port: int, udp_lo: int, udp_hi: int) -> bytes:
    """Classic BPF for a SOCK_DGRAM packet socket (data starts at the IPv4 header): outgoing
    packets only; TCP to router_port, or UDP to a port in [udp_lo, udp_hi]. A = accept,
    D = drop; jump offsets are relative to the next instruction."""
    A, D = 12, 13
    prog: list[tuple[int, int, int, int]] = []

    def j(op: int, k: int, t_true: int, t_false: int) -> None:
        at = len(prog)
        prog.append((op, t_true - at - 1, t_false - at - 1, k))

    prog.append((0x20, 0, 0, _SKF_AD_PKTTYPE & 0xFFFFFFFF))  # 0
    j(0x15, PACKET_OUTGOING, 2, D)  # 1
    prog.append((0x30, 0, 0, 9))  # 2
    j(0x15, 17, 4, 8)  # 3 udp? else tcp test at 8
    prog.append((0xB1, 0, 0, 0))  # 4
    prog.append((0x48, 0, 0, 2))  # 5
    j(0x35, udp_lo, 7, D)  # 6 port >= lo
    j(0x25, udp_hi, D, A)  # 7 port > hi -> drop
    j(0x15, 6, 9, D)  # 8 tcp?
    prog.append((0xB1, 0, 0, 0))  # 9
    prog.append((0x48, 0, 0, 2))  # 10
    j(0x15, router_port, A, D)  # 11
    prog.append((0x06, 0, 0, 0xFFFF))  # 12 accept
    prog.append((0x06, 0, 0, 0))  # 13 drop
    return b"".join(struct.pack("HBBI", op, jt, jf, k) for op, jt, jf, k in prog)


def _capture(router_port: int, udp_lo: int, udp_hi: int, stop, ready, q) -> None:
    """Capture process: (kind, t_ns, sysid/port, time_boot_ms) events until `stop` is set."""
    import ctypes

    s = socket.socket(socket.AF_PACKET, socket.SOCK_DGRAM, socket.htons(ETH_P_ALL))
    s.setsockopt(socket.SOL_SOCKET, SO_RCVBUFFORCE, 64 << 20)
    prog = _filter_prog(router_port, udp_lo, udp_hi)
    n_ins = len(prog) // 8
    buf = ctypes.create_string_buffer(prog)
    fprog = struct.pack("HL", n_ins, ctypes.addressof(buf))
    s.setsockopt(socket.SOL_SOCKET, SO_ATTACH_FILTER, fprog)
    s.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
    s.bind(("lo", 0))
    s.settimeout(0.2)
    gpi_re = re.compile(rb"\xfd(.)[\x00\x01]..(.).\x21\x00\x00", re.DOTALL)
    leader_ev: list[tuple[int, int, int]] = []  # (t_ns, sysid, time_boot_ms)
    setp_ev: list[tuple[int, int, int]] = []  # (t_ns, dst port, time_boot_ms)
    packets = 0
    ready.set()
    while not stop.is_set():
        try:
            data, anc, _flags, _addr = s.recvmsg(65535, 64)
        except TimeoutError:
            continue
        packets += 1
        t_ns = 0
        for lvl, typ, val in anc:
            if lvl == socket.SOL_SOCKET and typ == SO_TIMESTAMPNS:
                sec, nsec = struct.unpack("qq", val[:16])
                t_ns = sec * 1_000_000_000 + nsec
        ihl = (data[0] & 0x0F) * 4
        proto = data[9]
        if proto == 17:
            dport = struct.unpack_from(">H", data, ihl + 2)[0]
            for msgid, frame in split_frames(data[ihl + 8 :]):
                if msgid == MSG_SET_POSITION_TARGET_LOCAL_NED and frame[0] == V2_MAGIC:
                    body = bytes(frame[10 : 10 + frame[1]]) + b"\0" * 4
                    setp_ev.append((t_ns, dport, struct.unpack_from("<I", body)[0]))
        elif proto == 6:
            doff = ((data[ihl + 12] >> 4) & 0xF) * 4
            p = data[ihl + doff :]
            for m in gpi_re.finditer(p):
                plen, sysid = m.group(1)[0], m.group(2)[0]
                body = bytes(p[m.end() : m.end() + plen]) + b"\0" * 4
                leader_ev.append((t_ns, sysid, struct.unpack_from("<I", body)[0]))
    stats = s.getsockopt(SOL_PACKET, PACKET_STATISTICS, 8)
    tp_packets, tp_drops = struct.unpack("II", stats)
    s.close()
    usage = os.times()
    q.put(
        {
            "leader": leader_ev,
            "setpoints": setp_ev,
            "packets": packets,
            "kernel_packets": tp_packets,
            "kernel_drops": tp_drops,
            "cpu_s": usage.user + usage.system,
        }
    )


def latencies(
    leader_ev,
    setp_ev,
    pairs: list[tuple[int, int]],
    port_of: dict[int, int],
    quantum_ms: int,
    lag_ticks: int = 1,
) -> tuple[list[float], dict]:
    """Latency samples (ms) of every (leader, follower) pair: L(k) of the leader -> the
    follower's first setpoint of tick k + lag_ticks (see the module docstring; measure() passes 0
    for modules with leader sync "tick", 1 for "previous"). The tick of L is the time_boot_ms of
    the GLOBAL_POSITION_INT it carries: a module publishes its vehicle's state of the tick.

    Where the follower also published a sample of that tick (L_f), info splits each latency at
    it: "own_after_leader" = L_f - L_s (the chain link: hop and wake-up) and
    "setpoint_after_own" = S_f - L_f (the follower's own work after its publish), ms."""
    id_of_port = {p: i for i, p in port_of.items()}
    first_at: dict[tuple[int, int], int] = {}
    for t, port, tb in sorted(setp_ev):
        i = id_of_port.get(port)
        if i is not None:
            first_at.setdefault((i, tb // quantum_ms), t)
    own_first: dict[tuple[int, int], int] = {}
    for t, sysid, tb in sorted(leader_ev):
        own_first.setdefault((sysid, tb // quantum_ms), t)
    own_after_leader: list[float] = []
    setpoint_after_own: list[float] = []
    followers: dict[int, list[int]] = {}
    for lead, fol in pairs:
        followers.setdefault(lead, []).append(fol)
    out: list[float] = []
    unmatched = 0
    per_pair = {f"{lead}->{fol}": 0 for lead, fol in pairs}
    per_pair_ms: dict[str, list[float]] = {k: [] for k in per_pair}
    for t_l, sysid, tb in leader_ev:
        for fol in followers.get(sysid, []):
            t_f = first_at.get((fol, tb // quantum_ms + lag_ticks))
            if t_f is None or t_f < t_l:
                unmatched += 1
                continue
            out.append((t_f - t_l) / 1e6)
            per_pair[f"{sysid}->{fol}"] += 1
            per_pair_ms[f"{sysid}->{fol}"].append((t_f - t_l) / 1e6)
            t_own = own_first.get((fol, tb // quantum_ms + lag_ticks))
            if t_own is not None:
                own_after_leader.append((t_own - t_l) / 1e6)
                setpoint_after_own.append((t_f - t_own) / 1e6)
    return out, {"unmatched": unmatched, "samples_per_pair": per_pair, "per_pair_ms": per_pair_ms,
                 "own_after_leader": own_after_leader, "setpoint_after_own": setpoint_after_own}


def pct(xs: list[float], q: float) -> float:
    s = sorted(xs)
    if not s:
        return float("nan")
    i = min(len(s) - 1, max(0, round(q / 100 * (len(s) - 1))))
    return s[i]


def measure(
    n: int,
    layout: str,
    speedup: float | None,
    sim_seconds: float,
    warmup_s: float,
    port_offset: int,
    work: Path,
    lag_ticks: int = 0,
) -> dict:
    from airship_sitl.links.ports import default_ports
    from airship_swarm.launcher import Swarm, SwarmOptions, free_tcp_port

    os.environ.pop("AIRSHIP_PROFILE_DIR", None)
    sc = load(swarm_scenario(n, layout, work / "scenarios"))
    run_dir = work / f"n{n}_{'max' if speedup is None else speedup}"
    router_port = free_tcp_port()
    port_of = {i: default_ports(i, port_offset).companion_local for i in sc.airship_ids}
    rows = {r.id: r.leader for r in sc.formations[0].rows}
    pairs = [(ld, i) for i, ld in rows.items() if ld != 0]
    opts = SwarmOptions(
        speedup=speedup,
        run_dir=run_dir,
        port_offset=port_offset,
        router_endpoint=f"tcp/127.0.0.1:{router_port}",
    )
    ctx = mp.get_context("spawn")
    stop, ready, q = ctx.Event(), ctx.Event(), ctx.Queue()
    cap = ctx.Process(
        target=_capture,
        args=(router_port, min(port_of.values()), max(port_of.values()), stop, ready, q),
    )
    clients = []
    with Swarm(sc, opts) as swarm:
        swarm.start(timeout_s=60.0 + 8.0 * n)
        clients = start_flight(swarm)
        wall_k = 1.0 if speedup is None else 1.0 / speedup
        t_fly = swarm.sim_time()
        wait_sim(swarm, t_fly + warmup_s, wall_timeout_s=10 * warmup_s * wall_k + 120)
        cap.start()
        ready.wait(10.0)
        t0, w0 = swarm.sim_time(), time.monotonic()
        st0 = swarm.master.stats()
        wait_sim(swarm, t0 + sim_seconds, wall_timeout_s=10 * sim_seconds * wall_k + 120)
        t1, w1 = swarm.sim_time(), time.monotonic()
        st1 = swarm.master.stats()
        stop.set()
        res = q.get(timeout=60.0)
        cap.join(10.0)
        if os.environ.get("BENCH_LATENCY_DUMP"):
            # Raw capture events, for looking into a tail: {"leader": [(t_ns, sysid, time_boot_ms)],
            # "setpoints": [(t_ns, port, time_boot_ms)], ...}
            Path(os.environ["BENCH_LATENCY_DUMP"]).write_text(json.dumps({**res, "port_of": port_of}))
        for c in clients:
            c.close()
    samples, info = latencies(
        res["leader"],
        res["setpoints"],
        pairs,
        port_of,
        round(sc.simulation.formation_period_s * 1000),
        lag_ticks,
    )
    return {
        "n": n,
        "layout": layout,
        "pairing": f"k -> k+{lag_ticks}",
        "speedup": "max" if speedup is None else speedup,
        "window_sim_s": round(t1 - t0, 2),
        "window_wall_s": round(w1 - w0, 2),
        "pairs": len(pairs),
        "samples": len(samples),
        "latency_ms": {
            "p50": round(pct(samples, 50), 3),
            "p90": round(pct(samples, 90), 3),
            "p99": round(pct(samples, 99), 3),
            "min": round(min(samples), 3) if samples else None,
            "max": round(max(samples), 3) if samples else None,
        },
        "tick_period_wall_ms": round(1e3 * (w1 - w0) / max(1, st1.ticks - st0.ticks), 3),
        "mean_round_trip_ms_window": round(
            1e3
            * (st1.mean_round_trip_s * st1.ticks - st0.mean_round_trip_s * st0.ticks)
            / max(1, st1.ticks - st0.ticks),
            3,
        ),
        "capture": {
            "leader_messages": len(res["leader"]),
            "setpoints": len(res["setpoints"]),
            "packets_filtered_in": res["packets"],
            "kernel_drops": res["kernel_drops"],
            "unmatched": info["unmatched"],
            "cpu_cores_used": round(res["cpu_s"] / (w1 - w0), 3),
        },
        "split_ms": {
            key: {f"p{q}": round(pct(info[key], q), 3) for q in (50, 90, 99)}
            for key in ("own_after_leader", "setpoint_after_own")
        },
        "samples_per_pair": info["samples_per_pair"],
        "p99_ms_per_pair": {k: round(pct(v, 99), 3) for k, v in info["per_pair_ms"].items()},
        "lockstep_whole_run": lockstep_stats(swarm.master),
        "load_avg_end": [round(x, 2) for x in os.getloadavg()],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=20)
    ap.add_argument("--speedup", default="1", help="K or max")
    ap.add_argument("--sim-seconds", type=float, default=30.0)
    ap.add_argument("--warmup-s", type=float, default=10.0)
    ap.add_argument("--layout", choices=("chain", "tree"), default="chain")
    ap.add_argument("--port-offset", type=int, default=DEFAULT_PORT_OFFSET)
    ap.add_argument("--leader-sync", choices=("tick", "previous"), default="tick",
                    help="the modules' leader sync (autopilot.cli --leader-sync); previous pairs k -> k+1")
    args = ap.parse_args()
    logging.basicConfig(level=logging.WARNING)
    speedup = None if args.speedup == "max" else float(args.speedup)
    os.environ["AIRSHIP_LEADER_SYNC"] = args.leader_sync  # the launcher's children inherit it
    work = Path(tempfile.mkdtemp(prefix="bench_latency_"))
    r = measure(
        args.n, args.layout, speedup, args.sim_seconds, args.warmup_s, args.port_offset, work,
        0 if args.leader_sync == "tick" else 1,
    )
    print(
        json.dumps(
            {
                "benchmark": "formation_latency",
                "target": "p99 < 5 ms at real time with 20 airships",
                "leader_sync": args.leader_sync,
                "method": "AF_PACKET capture on lo, kernel time stamps: leader module's TCP "
                "segment to the router with its GLOBAL_POSITION_INT -> follower "
                "module's SET_POSITION_TARGET_LOCAL_NED datagram of the same tick "
                "(of the next one with --leader-sync previous)",
                "machine": machine(),
                "result": r,
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
