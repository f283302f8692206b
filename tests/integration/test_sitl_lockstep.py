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


def test_a_held_clock_answers_requests_when_they_come_not_at_the_tick_timeout() -> None:
    """The flight controller's run loop on a real LockstepClock whose tick timeout is 30 s: after
    master.hold() a command is answered (the loop serves its links while held) and sim time stays
    at the held tick; the next step ends the hold. Without the hold the answer would wait for
    the 30 s timeout."""
    import socket
    import threading
    from pathlib import Path

    from pymavlink.dialects.v20 import ardupilotmega as mav

    from airship_common.lockstep import LockstepClock, LockstepError, LockstepTimeout
    from airship_common.zenoh_config import open_client
    from airship_sitl.airship import Airship
    from airship_sitl.fc.core import FcConfig, FlightController
    from airship_sitl.fc.geo import GeoPoint
    from airship_sitl.fc.runner import Runner, TickPacer
    from airship_sitl.links.udp import MavlinkCodec, UdpLink

    model = Path(__file__).resolve().parents[2] / "configs" / "airships" / "as800.yaml"
    endpoint = f"tcp/127.0.0.1:{free_tcp_port(20000, 24999)}"
    cli = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    cli.bind(("127.0.0.1", 0))
    cli.settimeout(0.2)
    with open_router(endpoint) as session, open_client(endpoint) as sp:
        bus, bp = SwarmBus(session, "heldtest"), SwarmBus(sp, "heldtest")
        master = LockstepMaster(bus, {"sitl-4"}, quantum_s=0.1, phases=("sitl",))
        ticks = LockstepClock(bp, "sitl-4", phase="sitl")
        airship = Airship.from_model_file(model, p0_ned_m=(0.0, 0.0, -10.0))
        fc = FlightController(airship, ticks, FcConfig(sysid=4, origin=GeoPoint(47.4, 8.5, 500.0), links=("api",)))
        link = UdpLink("api", MavlinkCodec(4), ("127.0.0.1", 0), cli.getsockname())
        runner = Runner(fc, [link], TickPacer(ticks, timeout_s=30.0, timeout_exc=LockstepTimeout))
        stop = threading.Event()

        def run() -> None:
            try:
                runner.run(stop.is_set)
            except LockstepError:
                pass   # the master went away at the end of the test

        loop = threading.Thread(target=run)
        loop.start()
        try:
            master.wait_for_participants(timeout_s=10.0)
            for _ in range(3):
                master.step()
            master.hold()
            client = mav.MAVLink(None, 250, 190)
            answers = []
            for i in range(3):
                cli.sendto(bytes(mav.MAVLink_command_long_message(
                    4, 1, mav.MAV_CMD_REQUEST_MESSAGE, i, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
                    0, 0, 0, 0, 0, 0).pack(client)), ("127.0.0.1", link.local_port))
                deadline = time.time() + 10.0
                while time.time() < deadline and len(answers) <= i:
                    try:
                        data = cli.recvfrom(4096)[0]
                    except socket.timeout:
                        continue
                    answers += [m for m in MavlinkCodec(9).decode(data) if m.get_type() == "COMMAND_ACK"]
            assert [a.result for a in answers] == [mav.MAV_RESULT_ACCEPTED] * 3
            assert fc.state.t_s == pytest.approx(0.2) and ticks.held
            master.step()
            assert master.sim_time() == pytest.approx(0.3) and not ticks.held
        finally:
            stop.set()
            master.stop()
            master.close()
            loop.join(5.0)
            runner.close()
            ticks.close()
            cli.close()
