"""The swarm benchmarks' pure parts: generated N-airship scenarios are valid and safe to start,
/proc sampling reads this process, and the latency matcher pairs a leader's tick-k message with
the follower's tick-(k+1) setpoint."""

from __future__ import annotations

import itertools
import math
import os
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))

import bench_formation_latency as lat
import swarm_bench_util as util


@pytest.mark.parametrize("layout", ["chain", "tree"])
@pytest.mark.parametrize("n", [1, 5, 20])
def test_generated_scenario_loads_and_starts_apart(tmp_path: Path, layout: str, n: int) -> None:
    sc = util.load(util.swarm_scenario(n, layout, tmp_path))
    assert len(sc.airships) == n
    starts = [a.start.p_ned_m for a in sc.airships]
    closest = min((math.dist(p, q) for p, q in itertools.combinations(starts, 2)), default=math.inf)
    assert closest >= sc.success.min_separation_m
    leaders = {r.id: r.leader for r in sc.formations[0].rows}
    assert leaders[1] == 0
    for i in range(2, n + 1):
        assert leaders[i] == (i - 1 if layout == "chain" else i // 2)


def test_read_proc_sees_this_process_burn_cpu() -> None:
    before = util.read_proc(os.getpid())
    sum(i * i for i in range(1_000_000))
    after = util.read_proc(os.getpid())
    assert before is not None and after is not None
    assert after.cpu_s > before.cpu_s
    assert 1.0 < after.rss_mib < 10_000.0
    assert after.pss_mib <= after.rss_mib
    assert util.read_proc(2**22 + 12345) is None


def test_latency_pairs_a_leader_sample_with_the_tick_of_the_state_it_carries() -> None:
    ms = 1_000_000
    port_of = {1: 100, 2: 200}
    # Tick 5 at 0 ms: the leader's sample (its vehicle's state of tick 5, time_boot_ms 500)
    # reaches the wire at 2.5 ms, after the leader's own setpoint of tick 5 (2 ms: Zenoh's
    # transmit thread was late); the follower acts on it with its setpoint of tick 5 at 3 ms.
    leader = [(int(2.5 * ms), 1, 500)]
    setpoints = [
        (2 * ms, 100, 500),
        (3 * ms, 200, 500),
        (102 * ms, 100, 600),
        (104 * ms, 200, 600),
    ]
    samples, info = lat.latencies(leader, setpoints, [(1, 2)], port_of, 100, lag_ticks=0)
    assert samples == [pytest.approx(0.5)] and info["unmatched"] == 0
    # Leader sync "previous": the follower acts on it one tick later.
    samples, info = lat.latencies(leader, setpoints, [(1, 2)], port_of, 100, lag_ticks=1)
    assert samples == [pytest.approx(101.5)] and info["unmatched"] == 0
    # A follower setpoint before the sample cannot have used it: unmatched, not a negative latency.
    samples, info = lat.latencies([(4 * ms, 1, 500)], setpoints, [(1, 2)], port_of, 100, lag_ticks=0)
    assert samples == [] and info["unmatched"] == 1
    assert lat.pct([1.0, 2.0, 3.0, 4.0, 100.0], 50) == 3.0
    # The follower's own sample of tick 5 left at 2.8 ms: the split at it.
    samples, info = lat.latencies(leader + [(int(2.8 * ms), 2, 500)], setpoints, [(1, 2)], port_of,
                                  100, lag_ticks=0)
    assert info["own_after_leader"] == [pytest.approx(0.3)]
    assert info["setpoint_after_own"] == [pytest.approx(0.2)]


def test_machine_cpu_counts_this_process_work_as_busy_and_splits_off_the_swarm() -> None:
    before = util.machine_cpu_s()
    t_end = os.times().elapsed + 0.3
    while os.times().elapsed < t_end:   # 0.3 s of CPU work of this process
        pass
    after = util.machine_cpu_s()
    assert after[0] - before[0] >= 0.2 and after[1] >= before[1]
    share = util.machine_share((10.0, 5.0), (14.0, 6.0), swarm_cpu_s=3.0)
    assert share == {"busy_s": 4.0, "idle_s": 1.0, "swarm_s": 3.0, "other_s": 1.0, "busy_fraction": 0.8}
    assert util.machine_share((10.0, 5.0), (12.0, 6.0), swarm_cpu_s=2.5)["other_s"] == 0.0


def test_python_speed_is_the_best_of_its_rounds_in_ms(monkeypatch) -> None:
    clock = iter([0.0, 0.010, 1.0, 1.004, 2.0, 2.007])   # rounds of 10, 4 and 7 ms
    monkeypatch.setattr(util.time, "perf_counter", lambda: next(clock))
    assert util.python_speed_ms(rounds=3) == 4.0
    monkeypatch.undo()
    assert 0.1 < util.python_speed_ms(rounds=2) < 5_000.0   # the real workload runs


def test_the_two_host_split_puts_the_lead_and_the_clock_on_one_launcher(tmp_path: Path) -> None:
    import bench_speedup

    sc = util.load(bench_speedup.split_over_two_hosts(util.FIG7, tmp_path))
    base, field = sc.host_part("base"), sc.host_part("field")
    assert base.airship_ids == (sc.lead_id,) and base.runs_clock and not field.runs_clock
    assert sorted(base.airship_ids + field.airship_ids) == sorted(sc.airship_ids)
    assert field.router_connect == base.router_listen          # field's router links to base's
