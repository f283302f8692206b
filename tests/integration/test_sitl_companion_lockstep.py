"""airship-sitl --companion-lockstep against a real LockstepMaster and a pymavlink companion on
its companion port: each tick ends with a TIMESYNC request stamped with the tick's sim time, the
tick is acknowledged to the master only once the companion answered it, what the companion sent
before its answer is handled in the next tick, and a companion that stops answering is waited
for 2 s and then no longer (airship_sitl.fc.runner.CompanionLockstep)."""

from __future__ import annotations

import os
import queue
import threading
import time

os.environ.setdefault("MAVLINK20", "1")

import pytest
from pymavlink import mavutil

from airship_common.bus import SwarmBus
from airship_common.lockstep import LockstepMaster
from airship_common.zenoh_config import free_tcp_port, open_router

pytestmark = pytest.mark.slow


def _requests(conn, until_s: float) -> list:
    """TIMESYNC requests (tc1 = 0) from the vehicle, read for until_s of wall time."""
    out, deadline = [], time.time() + until_s
    while time.time() < deadline:
        m = conn.recv_match(type="TIMESYNC", blocking=True, timeout=0.05)
        if m is not None and m.tc1 == 0:
            out.append(m)
    return out


def _step_in_thread(master: LockstepMaster) -> tuple[threading.Thread, dict]:
    done: dict = {}

    def run() -> None:
        done["t_s"] = master.step()
        done["wall"] = time.monotonic()

    th = threading.Thread(target=run)
    th.start()
    return th, done


def test_a_tick_is_acked_only_once_the_companion_answered_it(sitl_factory) -> None:
    endpoint = f"tcp/127.0.0.1:{free_tcp_port(20000, 24999)}"
    with open_router(endpoint) as session:
        bus = SwarmBus(session, "comptest")
        master = LockstepMaster(bus, {"sitl-7"}, quantum_s=0.1, speedup=None, ack_timeout_s=20.0,
                                phases=("sitl",))
        try:
            s = sitl_factory(7, "--clock", "lockstep", "--companion-lockstep", "--bus", endpoint,
                             "--swarm", "comptest", "--start-height", "10")
            master.wait_for_participants(timeout_s=20.0)
            comp = mavutil.mavlink_connection(f"udpin:127.0.0.1:{s.companion_port}", source_system=7,
                                              source_component=191)
            # No companion in step yet: the ticks are not held up, each ends with its request.
            for _ in range(3):
                master.step()
            got = _requests(comp, 0.5)
            assert [m.ts1 for m in got] == [0, 100_000_000, 200_000_000]

            # Its first answer puts it in step: the next tick waits for the answer to its request.
            comp.mav.timesync_send(1, got[-1].ts1)
            time.sleep(0.2)
            th, done = _step_in_thread(master)
            req = _requests(comp, 0.3)
            assert [m.ts1 for m in req] == [300_000_000] and "t_s" not in done   # stepped, not acked
            time.sleep(0.3)
            assert "t_s" not in done
            # Sent before the answer: handled at the next tick (its COMMAND_ACK comes with it).
            comp.mav.command_long_send(7, 1, mavutil.mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
                                       mavutil.mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0)
            answered = time.monotonic()
            comp.mav.timesync_send(300_000_001, req[0].ts1)
            th.join(5.0)
            assert done["t_s"] == pytest.approx(0.3) and done["wall"] >= answered
            th, done = _step_in_thread(master)
            seen = []
            deadline = time.time() + 2.0
            while time.time() < deadline and not any(m.get_type() == "TIMESYNC" for m in seen):
                m = comp.recv_match(type=["COMMAND_ACK", "TIMESYNC"], blocking=True, timeout=0.1)
                if m is not None and (m.get_type() == "COMMAND_ACK" or m.tc1 == 0):
                    seen.append(m)
            kinds = [m.get_type() for m in seen]
            assert kinds == ["COMMAND_ACK", "TIMESYNC"] and seen[1].ts1 == 400_000_000, kinds

            # It stops answering: that tick is held up for 2 s of wall time, the next ones not.
            t0 = time.monotonic()
            th.join(10.0)
            assert done["t_s"] == pytest.approx(0.4) and 1.9 <= done["wall"] - t0 <= 4.0
            t0 = time.monotonic()
            for _ in range(5):
                master.step()
            assert time.monotonic() - t0 < 1.5 and master.sim_time() == pytest.approx(0.9)
            comp.close()
        finally:
            master.close()


def test_companion_lockstep_needs_the_lockstep_clock(sitl_factory) -> None:
    s = sitl_factory(8, "--companion-lockstep", wait=False)
    assert s.proc.wait(timeout=30) == 2
    out, deadline = [], time.time() + 5.0
    while time.time() < deadline and not any("needs --clock lockstep" in line for line in out):
        try:
            out.append(s.lines.get(timeout=0.1))
        except queue.Empty:   # the output pump has not caught up yet
            pass
    assert any("--companion-lockstep needs --clock lockstep" in line for line in out), out
