"""The run loop over real loopback UDP: lockstep order with a tick source (FreeRunningClock from
airship_common.lockstep, the free-running twin of LockstepClock) and real-time pacing."""

from __future__ import annotations

import os
import socket
import time
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from airship_common.clock import ManualClock, WallClock
from airship_common.lockstep import FreeRunningClock
from airship_sitl.airship import Airship
from airship_sitl.fc.core import FcConfig, FlightController
from airship_sitl.fc.geo import GeoPoint
from airship_sitl.fc.runner import RealTimePacer, Runner, TickPacer
from airship_sitl.links.udp import MavlinkCodec, UdpLink

MODEL = Path(__file__).resolve().parents[2] / "configs" / "airships" / "as800.yaml"


class CountingTicks:
    """Wraps a real tick source and records the order of wait_tick / ack calls."""

    def __init__(self, inner) -> None:
        self.inner = inner
        self.events: list[str] = []

    def wait_tick(self, timeout_s=None) -> float:
        t = self.inner.wait_tick(timeout_s)
        self.events.append(f"tick {t:.2f}")
        return t

    def ack(self, payload: bytes = b"") -> None:
        self.events.append(f"ack {payload.hex()}" if payload else "ack")
        self.inner.ack(payload)

    def now(self) -> float:
        return self.inner.now()


def _client() -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.settimeout(0.1)
    return s


def _recv_types(sock: socket.socket, codec: MavlinkCodec, seconds: float) -> list:
    out, deadline = [], time.time() + seconds
    while time.time() < deadline:
        try:
            out.extend(codec.decode(sock.recvfrom(4096)[0]))
        except socket.timeout:
            break
    return out


def _ticked_fc(speedup: float):
    """(flight controller on a counting tick source, its tick source, the API link, the client
    socket the link sends to)."""
    airship = Airship.from_model_file(MODEL, p0_ned_m=(0.0, 0.0, -10.0))
    ticks = CountingTicks(FreeRunningClock(quantum_s=0.1, speedup=speedup))
    fc = FlightController(airship, ticks, FcConfig(sysid=4, origin=GeoPoint(47.4, 8.5, 500.0), links=("api",)),
                          link_clock=ticks)
    cli = _client()
    link = UdpLink("api", MavlinkCodec(4), ("127.0.0.1", 0), cli.getsockname())
    return fc, ticks, link, cli


def test_tick_pacer_steps_exactly_to_each_tick_and_acks_after_sending() -> None:
    fc, ticks, link, cli = _ticked_fc(20.0)
    runner = Runner(fc, [link], TickPacer(ticks))
    try:
        for _ in range(5):
            runner.step_once()
            assert fc.state.t_s == pytest.approx(ticks.now())  # physics ends exactly on the tick
        assert ticks.events[1::2] == ["ack"] * 5            # every tick acked before the next
        times = [float(e.split()[1]) for e in ticks.events[0::2]]
        assert times == sorted(times) and times[0] < 0.5
        got = _recv_types(cli, MavlinkCodec(9), 0.3)
        assert any(m.get_type() == "HEARTBEAT" for m in got)
        client = mav.MAVLink(None, 250, 190)
        cli.sendto(bytes(mav.MAVLink_command_long_message(4, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(client)),
                   ("127.0.0.1", link.local_port))
        time.sleep(0.05)
        runner.step_once()                                   # drained after the tick, acked after sending
        acks = [m for m in _recv_types(cli, MavlinkCodec(9), 0.3) if m.get_type() == "COMMAND_ACK"]
        assert acks and acks[0].result == 0 and fc.armed
    finally:
        runner.close()
        cli.close()


def test_real_time_pacer_follows_the_speedup() -> None:
    clock = WallClock(speedup=20.0)
    airship = Airship.from_model_file(MODEL, p0_ned_m=(0.0, 0.0, -10.0))
    fc = FlightController(airship, clock, FcConfig(sysid=5, origin=GeoPoint(47.4, 8.5, 500.0), links=("api",)),
                          link_clock=WallClock())
    link = UdpLink("api", MavlinkCodec(5), ("127.0.0.1", 0), None)
    runner = Runner(fc, [link], RealTimePacer(clock, airship.dt_s, 20.0))
    t0 = time.monotonic()
    try:
        runner.run(stop=lambda: time.monotonic() - t0 > 0.5)
    finally:
        runner.close()
    assert fc.state.t_s == pytest.approx(clock.now(), abs=0.2)
    assert fc.state.t_s > 8.0                                 # ~0.5 s wall x 20


def test_tick_pacer_acks_with_the_payload_of_the_state_just_stepped() -> None:
    fc, ticks, link, cli = _ticked_fc(50.0)
    stamped = []
    runner = Runner(fc, [link], TickPacer(ticks, ack_payload=lambda: (stamped.append(fc.state.t_s),
                                                                       b"\x01")[1]))
    try:
        for _ in range(3):
            runner.step_once()
        assert ticks.events[1::2] == ["ack 01"] * 3
        times = [float(e.split()[1]) for e in ticks.events[0::2]]
        assert stamped == pytest.approx(times)   # built after stepping to the tick, before the ack
    finally:
        runner.close()
        cli.close()
