"""The lockstep sim clock over real Zenoh: a master in the test process, participants in processes.

The participants form a small coupled system: each one's state at tick k depends on its peers'
states at tick k-1, received over loopback UDP (the next peer in a ring) and over the Zenoh bus
(everyone), plus seeded noise. If a message sent before an ack were not yet queued when the next
tick arrived, the trajectories would differ between runs; the test checks they do not.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import queue
import random
import signal
import socket
import struct
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

import pytest
import zenoh

from airship_common.bus import SwarmBus
from airship_common.lockstep import (
    ClockStopped,
    FreeRunningClock,
    LockstepClock,
    LockstepError,
    LockstepMaster,
    LockstepTimeout,
    MasterLost,
    ParticipantLost,
    drain_datagrams,
)
from airship_common.zenoh_config import free_tcp_port, open_client, open_router

SWARM = "test-lockstep"
SPAWN = mp.get_context("spawn")
_STATE = struct.Struct("<qd")


@pytest.fixture
def router() -> Iterator[str]:
    last: Exception | None = None
    for _ in range(5):
        ep = f"tcp/127.0.0.1:{free_tcp_port()}"
        try:
            cm = open_router(ep, store=False)
            cm.__enter__()
        except zenoh.ZError as exc:
            last = exc
            continue
        try:
            yield ep
        finally:
            cm.__exit__(None, None, None)
        return
    raise RuntimeError(f"could not start a router: {last}")


def _free_udp_ports(n: int) -> list[int]:
    socks, ports = [], []
    try:
        while len(ports) < n:
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            try:
                s.bind(("127.0.0.1", random.randint(25000, 25999)))
            except OSError:
                s.close()
                continue
            socks.append(s)
            ports.append(s.getsockname()[1])
    finally:
        for s in socks:
            s.close()
    return ports


def _participant(ep: str, idx: int, n: int, udp_ports: list[int], seed: int,
                 out: Any, behaviour: dict[str, int]) -> None:
    """One participant: wait_tick, drain inputs, update state, send to peers, ack."""

    def on_term(_sig: int, _frm: object) -> None:
        raise SystemExit(0)

    signal.signal(signal.SIGTERM, on_term)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", udp_ports[idx]))
    next_addr = ("127.0.0.1", udp_ports[(idx + 1) % n])
    rng = random.Random(seed * 1000 + idx)
    x = float(idx)
    ticks: list[tuple[int, float, float, float]] = []  # k, t, wall at receipt, wall at ack
    xs: list[float] = []
    violations: list[str] = []
    udp_seen: set[int] = set()
    bus_seen = {j: -1 for j in range(n) if j != idx}
    with open_client(ep) as s:
        bus = SwarmBus(s, SWARM)
        peers = {j: bus.latest_mavlink(j + 1) for j in range(n) if j != idx}
        clock = LockstepClock(bus, f"p{idx}")
        try:
            while True:
                t = clock.wait_tick(timeout_s=15.0)
                t_recv = time.monotonic()
                k = clock.tick_index
                assert k is not None
                udp_in = [_STATE.unpack(d) for d, _a in drain_datagrams(sock)]
                bus_in = {j: sub.take() for j, sub in peers.items()}
                clock.drained()
                others: list[float] = []
                if behaviour.get("one_phase"):
                    # One-phase: what peers sent before acking k-1 has arrived (a fast peer's
                    # output of tick k-1 or k may have arrived already earlier).
                    udp_seen.update(u[0] for u in udp_in)
                    for j, raw in bus_in.items():
                        if raw is not None:
                            bus_seen[j] = _STATE.unpack(raw)[0]
                    if k > 0 and n > 1:
                        if k - 1 not in udp_seen:
                            violations.append(f"tick {k}: udp {sorted(udp_seen)[-3:]}")
                        for j, last in bus_seen.items():
                            if last < k - 1:
                                violations.append(f"tick {k}: bus from {j}: {last}")
                elif k > 0 and n > 1:
                    if [u[0] for u in udp_in] != [k - 1]:
                        violations.append(f"tick {k}: udp {udp_in}")
                    for j, raw in bus_in.items():
                        if raw is None or _STATE.unpack(raw)[0] != k - 1:
                            violations.append(f"tick {k}: bus from {j}: {raw!r}")
                        else:
                            others.append(_STATE.unpack(raw)[1])
                    others += [u[1] for u in udp_in]
                x = 0.5 * x + (0.4 * sum(others) / len(others) if others else 0.0) \
                    + rng.gauss(0.0, 1.0)
                xs.append(x)
                if behaviour.get("die_at") == k:
                    os.kill(os.getpid(), signal.SIGKILL)
                if behaviour.get("stall_at") == k:
                    while True:
                        time.sleep(0.05)
                if behaviour.get("work_s"):
                    time.sleep(behaviour["work_s"] / 1000.0)
                sock.sendto(_STATE.pack(k, x), next_addr)
                bus.publish_mavlink(idx + 1, _STATE.pack(k, x))
                ticks.append((k, t, t_recv, time.monotonic()))
                clock.ack()
        except ClockStopped:
            pass
        except LockstepError as exc:
            violations.append(f"{type(exc).__name__}: {exc}")
        finally:
            clock.close()
            bus.close()
            sock.close()
    out.put((idx, ticks, xs, violations, clock.gaps))


def _start(ep: str, n: int, seed: int, behaviours: dict[int, dict[str, int]] | None = None):
    q = SPAWN.Queue()
    ports = _free_udp_ports(n)
    procs = [
        SPAWN.Process(target=_participant,
                      args=(ep, i, n, ports, seed, q, (behaviours or {}).get(i, {})))
        for i in range(n)
    ]
    for p in procs:
        p.start()
    return q, procs


def _collect(q: Any, procs: list[Any], n: int, timeout_s: float = 15.0) -> dict[int, tuple]:
    """Results of the participants that finished (a killed one has none)."""
    results = {}
    deadline = time.monotonic() + timeout_s
    while len(results) < n and time.monotonic() < deadline:
        try:
            r = q.get(timeout=0.1)
        except queue.Empty:
            if all(p.exitcode is not None for p in procs) and q.empty():
                break
            continue
        results[r[0]] = r[1:]
    for p in procs:
        p.join(5.0)
        if p.exitcode is None:
            p.kill()
            p.join(2.0)
    return results


def _run_ring(ep: str, n: int, n_ticks: int, seed: int, two_phase: bool = True
              ) -> dict[int, tuple]:
    behaviours = None if two_phase else {i: {"one_phase": 1} for i in range(n)}
    q, procs = _start(ep, n, seed, behaviours)
    with open_client(ep) as s, SwarmBus(s, SWARM) as bus, \
            LockstepMaster(bus, {f"p{i}" for i in range(n)}, quantum_s=0.01,
                           two_phase=two_phase) as master:
        master.wait_for_participants(timeout_s=20.0)
        stats = master.run_until((n_ticks - 1) * 0.01)
        assert stats.ticks == n_ticks
        master.stop()
        return _collect(q, procs, n)


def test_three_participants_200_ticks_in_order_acked_and_deterministic(router):
    n, n_ticks = 3, 200
    run1 = _run_ring(router, n, n_ticks, seed=42)
    assert sorted(run1) == [0, 1, 2]
    for idx, (ticks, xs, violations, gaps) in run1.items():
        assert [k for k, *_ in ticks] == list(range(n_ticks)), f"p{idx} missed or reordered ticks"
        assert [t for _, t, *_ in ticks] == pytest.approx([0.01 * k for k in range(n_ticks)])
        assert violations == [], violations[:5]
        assert gaps == 0
    # Master never ran ahead: tick k+1 reached anyone only after everyone acked tick k.
    for k in range(n_ticks - 1):
        last_ack = max(run1[i][0][k][3] for i in run1)
        first_recv_next = min(run1[i][0][k + 1][2] for i in run1)
        assert first_recv_next > last_ack, f"tick {k + 1} published before all acks of {k}"

    # State at tick k depends only on ticks <= k: a shorter rerun must reproduce the prefix.
    run2 = _run_ring(router, n, 100, seed=42)
    for idx in range(n):
        assert run2[idx][2] == [], run2[idx][2][:5]
        assert run2[idx][1] == run1[idx][1][:100], f"p{idx} trajectory differs between runs"
    run3 = _run_ring(router, n, 20, seed=43)
    assert run3[0][1] != run1[0][1][:20]


def test_one_phase_delivers_everything_sent_before_the_ack(router):
    """The ordering argument alone: a datagram or bus sample sent before the ack of tick k-1 is
    queued at its receiver when tick k arrives there."""
    n_ticks = 200
    run = _run_ring(router, 3, n_ticks, seed=5, two_phase=False)
    assert sorted(run) == [0, 1, 2]
    for idx, (ticks, _xs, violations, gaps) in run.items():
        assert [k for k, *_ in ticks] == list(range(n_ticks))
        assert violations == [], violations[:5]
        assert gaps == 0


def test_speedup_10_keeps_sim_over_wall_within_10_percent(router):
    q, procs = _start(router, 2, seed=1)
    k_speed, quantum = 10.0, 0.05  # 5 ms of wall per tick; a two-phase tick takes ~1.5 ms
    with open_client(router) as s, SwarmBus(s, SWARM) as bus, \
            LockstepMaster(bus, 2, quantum_s=quantum, speedup=k_speed) as master:
        master.wait_for_participants(timeout_s=20.0)
        ahead = []
        while master.sim_time() < 10.0 - 1e-9:
            t = master.step()
            wall0 = master.wall_start_monotonic
            assert wall0 is not None
            if t > k_speed * (time.monotonic() - wall0) + 1e-9:
                ahead.append(t)
        stats = master.stats()
        master.stop()
    _collect(q, procs, 2)
    assert ahead == []
    assert stats.ticks == 201
    assert 0.9 * k_speed <= stats.achieved_speedup <= 1.1 * k_speed, stats
    assert stats.wall_time_s == pytest.approx(1.0, rel=0.1)


def test_after_a_hold_pacing_goes_on_from_now_instead_of_catching_up(router):
    q, procs = _start(router, 1, seed=1)
    k_speed, quantum = 2.0, 0.05   # 25 ms of wall per tick
    with open_client(router) as s, SwarmBus(s, SWARM) as bus, \
            LockstepMaster(bus, 1, quantum_s=quantum, speedup=k_speed) as master:
        master.wait_for_participants(timeout_s=20.0)
        master.run_until(0.5)
        time.sleep(1.0)                       # held: two seconds of sim time "owed"
        master.rebase_pacing()
        w0 = time.monotonic()
        master.run_until(1.0)                 # 10 ticks at 25 ms: not at once
        wall = time.monotonic() - w0
        stats = master.stats()
        master.stop()
    _collect(q, procs, 1)
    assert wall == pytest.approx(0.5 / k_speed - 0.025, abs=0.06), wall
    assert stats.behind_ticks == 0
    assert stats.wall_time_s > 1.0 + 1.0 / k_speed - 0.1, "the hold still counts in the stats"


def test_behind_schedule_is_reported(router):
    q, procs = _start(router, 1, seed=1, behaviours={0: {"work_s": 5}})  # 5 ms per tick
    lags: list[float] = []
    with open_client(router) as s, SwarmBus(s, SWARM) as bus, \
            LockstepMaster(bus, 1, quantum_s=0.01, speedup=10.0, on_behind=lags.append) as master:
        master.wait_for_participants(timeout_s=20.0)
        stats = master.run_until(0.3)  # 1 ms of wall per tick asked, >= 5 ms needed
        master.stop()
    _collect(q, procs, 1)
    assert stats.behind_ticks > 20 and len(lags) == stats.behind_ticks
    assert stats.achieved_speedup < 3.0
    assert stats.max_lag_s > 0.05


def test_killed_participant_makes_master_raise_instead_of_hanging(router):
    q, procs = _start(router, 3, seed=7, behaviours={1: {"die_at": 50}})
    with open_client(router) as s, SwarmBus(s, SWARM) as bus, \
            LockstepMaster(bus, 3, quantum_s=0.01, ack_timeout_s=20.0) as master:
        master.wait_for_participants(timeout_s=20.0)
        t0 = time.monotonic()
        with pytest.raises(ParticipantLost) as err:
            master.run_until(10.0)
        assert time.monotonic() - t0 < 3.0
        assert err.value.name == "p1" and err.value.tick == 50
        assert master.participants == {"p0", "p2"}
        # The run can go on without it once the caller decided so.
        master.run_until(0.8)
        master.stop()
    results = _collect(q, procs, 3)
    assert sorted(results) == [0, 2]
    for idx in (0, 2):
        assert [k for k, *_ in results[idx][0]] == list(range(81))


def test_lost_participant_callback_lets_the_run_continue(router):
    q, procs = _start(router, 2, seed=7, behaviours={0: {"die_at": 20}})
    lost: list[tuple[str, int]] = []
    with open_client(router) as s, SwarmBus(s, SWARM) as bus, \
            LockstepMaster(bus, 2, quantum_s=0.01,
                           on_participant_lost=lambda n, k: lost.append((n, k))) as master:
        master.wait_for_participants(timeout_s=20.0)
        stats = master.run_until(0.5)
        master.stop()
    results = _collect(q, procs, 2)
    assert lost == [("p0", 20)]
    assert stats.ticks == 51
    assert [k for k, *_ in results[1][0]] == list(range(51))


def test_stalled_participant_times_out(router):
    q, procs = _start(router, 1, seed=3, behaviours={0: {"stall_at": 5}})
    try:
        with open_client(router) as s, SwarmBus(s, SWARM) as bus, \
                LockstepMaster(bus, 1, quantum_s=0.01, ack_timeout_s=0.5) as master:
            master.wait_for_participants(timeout_s=20.0)
            t0 = time.monotonic()
            with pytest.raises(LockstepTimeout, match=r"tick 5 .*no ack from \['p0'\]"):
                master.run_until(1.0)
            assert 0.45 < time.monotonic() - t0 < 2.0
    finally:
        for p in procs:
            p.terminate()
            p.join(5.0)


def test_master_start_timeout_names_missing_participants(router):
    with open_client(router) as s, SwarmBus(s, SWARM) as bus, \
            LockstepMaster(bus, {"sitl-1", "autopilot-1"}, quantum_s=0.01) as master, \
            LockstepClock(bus, "sitl-1"):
        with pytest.raises(LockstepTimeout, match="missing \\['autopilot-1'\\]"):
            master.wait_for_participants(timeout_s=0.3)


def test_participant_sees_stop_and_master_loss_and_clean_leave(router):
    with open_client(router) as sm, open_client(router) as sp, SwarmBus(sm, SWARM) as bm, \
            SwarmBus(sp, SWARM) as bp:
        master = LockstepMaster(bm, 2, quantum_s=0.5)
        a, b = LockstepClock(bp, "a"), LockstepClock(bp, "b")
        got: dict[str, list[float]] = {"a": [], "b": []}
        errors: list[BaseException] = []

        def loop(c: LockstepClock, leave_at: int | None) -> None:
            try:
                while True:
                    got[c.name].append(c.wait_tick(timeout_s=5.0))
                    assert c.now() == got[c.name][-1]
                    if c.tick_index == leave_at:
                        c.close()
                        return
                    c.ack()
            except BaseException as exc:  # noqa: BLE001 - reported to the test thread
                errors.append(exc)

        threads = [threading.Thread(target=loop, args=(a, None)),
                   threading.Thread(target=loop, args=(b, 3))]
        for t in threads:
            t.start()
        master.run_until(5.0)  # b leaves at tick 3; the master keeps going without it
        assert master.participants == {"a"}
        master.stop()
        for t in threads:
            t.join(5.0)
        assert got["a"] == [0.5 * k for k in range(11)]
        assert got["b"] == [0.0, 0.5, 1.0, 1.5]
        assert len(errors) == 1 and isinstance(errors[0], ClockStopped)
        with pytest.raises(ClockStopped):
            a.wait_tick(timeout_s=1.0)
        a.close()

        master.close()

        master2 = LockstepMaster(bm, 1, quantum_s=0.1)
        c = LockstepClock(bp, "c")
        seen: list[object] = []

        def loop_c() -> None:
            seen.append(c.wait_tick(timeout_s=5.0))
            try:
                c.wait_tick(timeout_s=0.1)
            except LockstepError as exc:
                seen.append(exc)
            c.ack()
            try:
                c.wait_tick(timeout_s=5.0)
            except LockstepError as exc:
                seen.append(exc)

        tc = threading.Thread(target=loop_c)
        tc.start()
        assert master2.step() == 0.0
        master2.close()
        tc.join(5.0)
        assert seen[0] == 0.0
        assert "ack" in str(seen[1]) and not isinstance(seen[1], LockstepTimeout)
        assert isinstance(seen[2], MasterLost)
        c.close()


def test_free_running_clock_paces_against_wall_time():
    q, k_speed = 0.01, 5.0
    clock = FreeRunningClock(quantum_s=q, speedup=k_speed)
    t0 = time.monotonic()
    ts = [clock.wait_tick() for _ in range(50)]
    wall = time.monotonic() - t0
    assert clock.now() == ts[-1] and ts[0] == 0.0
    steps = [round((b - a) / q, 6) for a, b in zip(ts, ts[1:])]
    assert all(st >= 1 and st == int(st) for st in steps)
    assert clock.overruns == sum(int(st) - 1 for st in steps)  # skipped only when late
    assert ts[-1] == pytest.approx(k_speed * wall, abs=2 * q)
    time.sleep(0.02)  # 0.1 s of sim time: overrun
    n_over = clock.overruns
    t = clock.wait_tick()
    assert t >= ts[-1] + 0.09 and clock.overruns >= n_over + 8


def test_back_to_back_runs_ignore_participants_of_the_previous_run(router):
    """A new master's liveliness history can still list a participant that just closed (and
    never deliver its DELETE): only participants that JOIN this run count."""
    with open_client(router) as sm, open_client(router) as sp, SwarmBus(sm, SWARM) as bm, \
            SwarmBus(sp, SWARM) as bp:
        for i in range(8):
            master = LockstepMaster(bm, 1, quantum_s=0.1, ack_timeout_s=3.0)
            clock = LockstepClock(bp, f"run{i}")
            errors: list[BaseException] = []

            def loop(c: LockstepClock = clock) -> None:
                try:
                    while True:
                        c.wait_tick(timeout_s=5.0)
                        c.drained()
                        c.ack()
                except ClockStopped:
                    pass
                except BaseException as exc:  # noqa: BLE001 - reported to the test thread
                    errors.append(exc)

            th = threading.Thread(target=loop)
            th.start()
            assert master.wait_for_participants(timeout_s=5.0) == {f"run{i}"}
            master.run_until(0.2)
            master.stop()
            th.join(5.0)
            assert errors == []
            clock.close()
            master.close()


def _run_phased(router: str, phases: dict[str, str], n_ticks: int,
                work: Callable[[LockstepClock, str, str], bytes], **master_kw: Any) -> None:
    """Participants ``{name: phase}`` as threads on one client session, each tick calling
    ``work(clock, name, phase)`` and acking with what it returns; a master on another session
    ticks phases ("sim", "ctl") for n_ticks. Raises what a participant raised."""
    errors: list[BaseException] = []

    def participant(bus: SwarmBus, name: str, phase: str) -> None:
        try:
            with LockstepClock(bus, name, phase=phase) as clock:
                while True:
                    try:
                        clock.wait_tick(timeout_s=10.0)
                    except ClockStopped:
                        return
                    clock.ack(work(clock, name, phase))
        except BaseException as exc:  # noqa: BLE001 - re-raised below
            errors.append(exc)

    with open_client(router) as sm, open_client(router) as sp, SwarmBus(sm, SWARM) as bm, \
            SwarmBus(sp, SWARM) as bp:
        threads = [threading.Thread(target=participant, args=(bp, n, p)) for n, p in phases.items()]
        for t in threads:
            t.start()
        with LockstepMaster(bm, set(phases), quantum_s=0.1, two_phase=False, phases=("sim", "ctl"),
                            **master_kw) as master:
            master.wait_for_participants(timeout_s=20.0)
            master.run_until((n_ticks - 1) * 0.1)
            master.stop()
        for t in threads:
            t.join(10.0)
    if errors:
        raise errors[0]


def test_phases_step_in_order_with_one_message_and_one_ack_per_tick(router):
    """Phase "sim" of tick k ends (every ack) before phase "ctl" of tick k starts, which ends
    before "sim" of tick k+1 starts; each participant gets one tick message per tick."""
    n_ticks = 60
    events: list[tuple[int, str, int, str]] = []   # (monotonic ns, phase, k, start|ack)
    lock = threading.Lock()

    def work(clock: LockstepClock, name: str, phase: str) -> bytes:
        with lock:
            events.append((time.monotonic_ns(), phase, clock.tick_index, "start"))
        assert clock.ticks_seen == clock.tick_index + 1 and clock.gaps == 0
        clock.drained()
        time.sleep(0.0005 * (1 + hash(name) % 3))   # some work of varying length
        with lock:
            events.append((time.monotonic_ns(), phase, clock.tick_index, "ack"))
        return b""

    _run_phased(router, {f"sim-{i}": "sim" for i in range(2)} | {f"ctl-{i}": "ctl" for i in range(2)},
                n_ticks, work)
    by: dict[tuple[str, int, str], list[int]] = {}
    for ns, phase, k, what in events:
        by.setdefault((phase, k, what), []).append(ns)
    assert all(len(by[("sim", k, "ack")]) == 2 and len(by[("ctl", k, "start")]) == 2
               for k in range(n_ticks))
    for k in range(n_ticks):
        assert max(by[("sim", k, "ack")]) < min(by[("ctl", k, "start")])
        if k + 1 < n_ticks:
            assert max(by[("ctl", k, "ack")]) < min(by[("sim", k + 1, "start")])


def test_participant_of_a_phase_the_master_does_not_tick_is_named(router, caplog):
    with open_client(router) as s, SwarmBus(s, SWARM) as bus, \
            LockstepMaster(bus, {"sitl-1"}, quantum_s=0.01, phases=("autopilot",)) as master, \
            LockstepClock(bus, "sitl-1", phase="sitl"):
        with pytest.raises(LockstepTimeout, match="missing \\['sitl-1'\\]"):
            master.wait_for_participants(timeout_s=0.5)
    assert "sitl-1 joined for phase 'sitl', this master ticks ['autopilot']" in caplog.text


def test_ack_payloads_come_back_with_the_next_tick_of_the_phase(router):
    """Data at the communication points: what each participant acks tick k with reaches the
    master before the ack counts, and the master's payload for tick k+1 goes out with the tick."""
    n_ticks = 40
    collected: dict[int, dict[str, bytes]] = {}
    seen: dict[str, list[tuple[int, bytes]]] = {"sim-0": [], "sim-1": [], "ctl-0": []}

    def on_ack_payload(name: str, k: int, payload: bytes) -> None:
        collected.setdefault(k, {})[name] = payload

    def tick_payload(phase: str, k: int) -> bytes:
        if phase != "sim":
            return b""
        prev = collected.get(k - 1, {})
        return b"|".join(prev[n] for n in sorted(prev))

    def work(clock: LockstepClock, name: str, phase: str) -> bytes:
        seen[name].append((clock.tick_index, clock.tick_payload))
        return f"{name}@{clock.tick_index}".encode() if phase == "sim" else b""

    _run_phased(router, {"sim-0": "sim", "sim-1": "sim", "ctl-0": "ctl"}, n_ticks, work,
                tick_payload=tick_payload, on_ack_payload=on_ack_payload)
    for name in ("sim-0", "sim-1"):
        assert [k for k, _ in seen[name]] == list(range(n_ticks))
        for k, payload in seen[name][1:]:
            assert payload == f"sim-0@{k - 1}|sim-1@{k - 1}".encode()
    assert all(p == b"" for _, p in seen["ctl-0"])
    assert sorted(collected) == list(range(n_ticks)) and all(len(v) == 2 for v in collected.values())


def test_a_hold_is_announced_and_ends_with_the_next_tick(router):
    """master.hold() after tick k: the participant sees `held`, a wait with held_timeout_s stops
    at once (one without it still waits for its own timeout), and the next tick ends the hold."""
    with open_client(router) as sm, open_client(router) as sp, SwarmBus(sm, SWARM) as bm, \
            SwarmBus(sp, SWARM) as bp, LockstepMaster(bm, 1, quantum_s=0.1) as master, \
            LockstepClock(bp, "p") as clock:
        got: list[float] = []

        def participant() -> None:
            got.append(clock.wait_tick(timeout_s=5.0))
            clock.ack()

        t = threading.Thread(target=participant)
        t.start()
        assert master.step() == 0.0
        t.join(5.0)
        assert got == [0.0] and not clock.held
        master.hold()
        deadline = time.monotonic() + 5.0
        while not clock.held and time.monotonic() < deadline:
            time.sleep(0.005)
        assert clock.held
        with pytest.raises(LockstepTimeout, match="held after tick 0"):
            clock.wait_tick(timeout_s=30.0, held_timeout_s=0.0)
        with pytest.raises(LockstepTimeout, match="no tick within 0.2 s"):
            clock.wait_tick(timeout_s=0.2)      # without held_timeout_s a hold changes nothing
        t = threading.Thread(target=participant)
        t.start()
        assert master.step() == pytest.approx(0.1)
        t.join(5.0)
        assert got == [0.0, pytest.approx(0.1)] and not clock.held
        master.stop()
