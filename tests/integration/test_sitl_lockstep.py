"""airship-sitl as a lockstep participant: a real Zenoh router and LockstepMaster
(airship_common.lockstep) drive its sim time tick by tick; its telemetry carries that sim time."""

from __future__ import annotations

import os
import time

os.environ.setdefault("MAVLINK20", "1")

import pytest
from pymavlink import mavutil

from airship_common.bus import SwarmBus
from airship_common.lockstep import LockstepMaster
from airship_common.zenoh_config import free_tcp_port, open_router

pytestmark = pytest.mark.slow


def test_sitl_follows_the_lockstep_master(sitl_factory) -> None:
    port = free_tcp_port(20000, 24999)
    endpoint = f"tcp/127.0.0.1:{port}"
    with open_router(endpoint) as session:
        bus = SwarmBus(session, "sitltest")
        master = LockstepMaster(bus, {"sitl-6"}, quantum_s=0.1, speedup=None, ack_timeout_s=10.0,
                                phases=("sitl",))
        try:
            s = sitl_factory(6, "--clock", "lockstep", "--bus", endpoint, "--swarm", "sitltest",
                             "--start-height", "10")
            master.wait_for_participants(timeout_s=20.0)
            m = mavutil.mavlink_connection(f"udpin:127.0.0.1:{s.api_port}", source_system=250,
                                           source_component=190)
            assert m.wait_heartbeat(timeout=10) is not None   # heartbeats flow while paused
            paused = m.recv_match(type="SYSTEM_TIME", blocking=True, timeout=3)
            assert paused is not None and paused.time_boot_ms == 0
            for _ in range(50):
                master.step()                                 # 5 s of sim time, as fast as acks come
            assert master.sim_time() == pytest.approx(4.9, abs=0.11)
            deadline = time.time() + 3
            t_ms = None
            while time.time() < deadline:
                st = m.recv_match(type="LOCAL_POSITION_NED", blocking=True, timeout=0.5)
                if st is not None:
                    t_ms = st.time_boot_ms
            # no more ticks: the vehicle's sim time stands at the last tick, and the position
            # stream (paced in sim time, SR_POS_HZ = 5) stopped with it, within one period
            assert master.sim_time() * 1000 - 200 <= t_ms <= master.sim_time() * 1000 + 1
            m.close()
        finally:
            master.close()
