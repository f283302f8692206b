"""A held lockstep clock: not a lost module (while nothing ticks, a ground-station step or a
paused swarm, every formation module keeps publishing its status on Zenoh, so `airship-gcs status`
and the launcher's table show it alive), and .tlogs complete up to the tick it holds after."""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path

import pytest

from autopilot.transport import status_key

PAIR = Path(__file__).parent / "data" / "pair_column.yaml"

pytestmark = pytest.mark.slow


def test_modules_report_while_the_clock_is_held(flight) -> None:
    f = flight(PAIR, port_offset=4000, hold_at_s=0.0)
    got: dict[int, list[float]] = {}
    lock = threading.Lock()

    def on(sample) -> None:
        st = json.loads(sample.payload.to_bytes())
        with lock:
            got.setdefault(int(st["id"]), []).append(time.monotonic())

    sub = f.swarm.bus.session.declare_subscriber(status_key(f.swarm.bus.swarm_id, "*"), on)
    try:
        time.sleep(4.0)
    finally:
        sub.undeclare()
    assert f.t_s == 0.0                       # nothing ticked: the clock was held throughout
    assert set(got) == {1, 2}
    for i, stamps in got.items():
        assert len(stamps) >= 2, (i, stamps)  # about one a second, judged by monitors in 5 s


def test_tlogs_hold_the_last_tick_as_soon_as_the_clock_stops(flight) -> None:
    """Each SITL writes its .tlog out before it acknowledges a tick: read at once after a wait in
    sim time, every file ends at that tick (no flush period to sleep out)."""
    f = flight(PAIR, port_offset=4000, hold_at_s=0.0)
    for t_end in (20.0, 20.5, 45.0):
        f.run_until(t_end)
        logs = f.logs()
        for i, log in logs.items():
            # GLOBAL_POSITION_INT streams at 5 Hz: the newest sample is within 0.2 s of the tick
            assert t_end - 0.2 - 1e-6 <= log.track.t_s[-1] <= t_end + 1e-6, (t_end, i, log.track.t_s[-3:])


def test_a_free_running_clock_holds_at_once_with_every_record_complete(flight) -> None:
    """`Swarm.hold()` (what `airship-swarm run` does when a mission runs out of time before the
    report): the clock stops after the tick it is stepping and every .tlog ends there."""
    f = flight(PAIR, port_offset=4000, hold_at_s=0.0)
    f.swarm.run_free()
    time.sleep(1.0)
    t_held = f.swarm.hold()
    assert t_held > 1.0
    logs = f.logs()
    time.sleep(0.5)
    assert f.t_s == t_held                    # nothing ticked after the hold
    for i, log in logs.items():
        assert t_held - 0.2 - 1e-6 <= log.track.t_s[-1] <= t_held + 1e-6, (t_held, i, log.track.t_s[-3:])
