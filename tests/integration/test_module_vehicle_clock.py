"""The formation module's clock taken from its vehicle (autopilot.vehicle_clock) over loopback
UDP: the module says hello once it has heard its vehicle, a tick is the vehicle's TIMESYNC request that ends its telemetry, the answer echoes it and
goes in one datagram with the tick's other sends, a request with a bad checksum is no tick, and the run ends when the lockstep master's presence
goes (real Zenoh router)."""

from __future__ import annotations

import os
import socket
import time

os.environ.setdefault("MAVLINK20", "1")

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from airship_common.bus import SwarmBus
from airship_common.lockstep import ClockStopped, LockstepMaster, LockstepTimeout
from airship_common.zenoh_config import free_tcp_port, open_router
from autopilot.vehicle import VehicleLink
from autopilot.vehicle_clock import VehicleTickClock


class FakeVehicle:
    """Vehicle 5's companion end: datagrams of whole frames to the module's udpin port."""

    def __init__(self, module_port: int) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(2.0)
        self.to = ("127.0.0.1", module_port)
        self.mav = mav.MAVLink(None, 5, 1)

    def send(self, *msgs) -> None:
        self.sock.sendto(b"".join(bytes(m.pack(self.mav)) for m in msgs), self.to)

    def datagram(self) -> list:
        """The messages of the next datagram from the module."""
        return mav.MAVLink(None, 0, 0).parse_buffer(self.sock.recvfrom(65535)[0]) or []


def _gpi(t_ms: int) -> mav.MAVLink_global_position_int_message:
    return mav.MAVLink_global_position_int_message(t_ms, 474_000_000, 85_000_000, 510_000, 10_000, 250, 0, 0, 0)


@pytest.fixture
def link():
    port = free_tcp_port(25000, 29999)   # a free number; UDP of the same number is free as well here
    v = VehicleLink(f"udpin:127.0.0.1:{port}", 5)
    yield v, port
    v.close()


def test_the_module_says_hello_once_it_has_heard_its_vehicle(link) -> None:
    v, port = link
    with pytest.raises(TimeoutError, match="nothing from vehicle 5"):
        VehicleTickClock(v, hello_timeout_s=0.3)          # udpin: nowhere to send yet
    car = FakeVehicle(port)
    car.send(mav.MAVLink_heartbeat_message(mav.MAV_TYPE_AIRSHIP, mav.MAV_AUTOPILOT_PX4, 0, 0, 3, 3))
    VehicleTickClock(v, hello_timeout_s=2.0)
    hello = car.datagram()
    assert [m.get_type() for m in hello] == ["HEARTBEAT"] and hello[0].type == mav.MAV_TYPE_ONBOARD_CONTROLLER
    car.sock.close()


def test_a_tick_is_the_vehicles_request_and_the_answer_echoes_it(link) -> None:
    v, port = link
    clock = VehicleTickClock(v)
    car = FakeVehicle(port)
    with pytest.raises(LockstepTimeout):
        clock.wait_tick(timeout_s=0.1)
    car.send(_gpi(1200), mav.MAVLink_timesync_message(0, 1_200_000_000))
    assert clock.wait_tick(timeout_s=2.0) == pytest.approx(1.2)
    assert clock.now() == pytest.approx(1.2)
    assert b"".join(v.latest_frames.values())          # the tick's telemetry is read with it
    assert v.poll() == 2
    assert v.own.gpi.time_boot_ms == 1200
    v.statustext(6, "work of the tick")
    clock.ack()
    got = car.datagram()                                 # the tick's sends and the answer, together
    assert [m.get_type() for m in got] == ["STATUSTEXT", "TIMESYNC"]
    answer = got[1]
    assert answer.ts1 == 1_200_000_000 and answer.tc1 != 0
    # A request with a broken checksum, or an answer (tc1 != 0), is no tick.
    bad = bytearray(mav.MAVLink_timesync_message(0, 1_300_000_000).pack(car.mav))
    bad[-1] ^= 0xFF
    car.sock.sendto(bytes(bad), car.to)
    car.send(mav.MAVLink_timesync_message(7, 1_300_000_000))
    with pytest.raises(LockstepTimeout):
        clock.wait_tick(timeout_s=0.3)
    car.send(mav.MAVLink_timesync_message(0, 1_300_000_000))
    assert clock.wait_tick(timeout_s=2.0) == pytest.approx(1.3)
    # With the master's quantum the tick's time is the master's float (k * quantum), not the
    # nearest one to the request's ns.
    clock.tick_s = 0.1
    car.send(mav.MAVLink_timesync_message(0, 300_000_000))
    assert clock.wait_tick(timeout_s=2.0) == 3 * 0.1 != 0.3
    car.sock.close()


def test_the_run_ends_when_the_lockstep_master_goes(link) -> None:
    v, _port = link
    endpoint = f"tcp/127.0.0.1:{free_tcp_port(20000, 24999)}"
    with open_router(endpoint) as session:
        bus = SwarmBus(session, "vclock")
        master = LockstepMaster(bus, set(), quantum_s=0.1, phases=("sitl",))
        clock = VehicleTickClock(v, bus)
        try:
            with pytest.raises(LockstepTimeout):      # the master is there: a held clock, no end
                clock.wait_tick(timeout_s=0.6)
            master.close()
            t0 = time.monotonic()
            with pytest.raises(ClockStopped):
                clock.wait_tick(timeout_s=5.0)
            assert time.monotonic() - t0 < 2.0
        finally:
            clock.close()
            master.close()
