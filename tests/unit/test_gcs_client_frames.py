"""The ground station's MAVLink client on a datagram link, against a vehicle made of a UDP socket
and pymavlink-packed frames: streamed telemetry is decoded when waited for or read, protocol
messages on arrival and in order."""

from __future__ import annotations

import os
import socket
import threading
import time

os.environ.setdefault("MAVLINK20", "1")

from pymavlink.dialects.v20 import common as mav

from ground_station.mavlink_client import VehicleClient

SYSID = 7


def _free_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


class Vehicle:
    """Sends what it is given to the client's port; heartbeats until the client answers."""

    def __init__(self, port: int) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.to = ("127.0.0.1", port)
        self.fc = mav.MAVLink(None, SYSID, 1)
        self.other = mav.MAVLink(None, SYSID, 191)
        self.heard = threading.Event()
        self._t = threading.Thread(target=self._beat, daemon=True)
        self._t.start()

    def frame(self, msg, other_component: bool = False) -> bytes:
        return bytes(msg.pack(self.other if other_component else self.fc))

    def send(self, *frames: bytes) -> None:
        self.sock.sendto(b"".join(frames), self.to)

    def _beat(self) -> None:
        self.sock.settimeout(0.05)
        while not self.heard.is_set():
            self.send(self.frame(mav.MAVLink_heartbeat_message(mav.MAV_TYPE_AIRSHIP, mav.MAV_AUTOPILOT_PX4,
                                                               0, 0, mav.MAV_STATE_STANDBY, 3)))
            try:
                self.sock.recvfrom(4096)
                self.heard.set()
            except socket.timeout:
                pass


def _gpi(t_ms: int, lat: int) -> mav.MAVLink_global_position_int_message:
    return mav.MAVLink_global_position_int_message(t_ms, lat, 85_000_000, 500_000, 10_000, 1, 2, 3, 9000)


def test_streamed_telemetry_is_decoded_when_read_protocol_messages_in_order() -> None:
    port = _free_port()
    v = Vehicle(port)
    client = VehicleClient(f"udpin:127.0.0.1:{port}", SYSID, heartbeat_timeout_s=5.0)
    try:
        assert v.heard.wait(5.0)
        v.send(v.frame(_gpi(100, 474_000_000)), v.frame(_gpi(200, 474_000_001)),
               v.frame(mav.MAVLink_statustext_message(mav.MAV_SEVERITY_INFO, b"hello")),
               v.frame(_gpi(300, 999), other_component=True))
        got = client.wait("STATUSTEXT", 5.0)
        assert got.text == "hello"
        # the newest GLOBAL_POSITION_INT of the flight controller (not component 191's), decoded now
        gpi = client.latest["GLOBAL_POSITION_INT"]
        assert (gpi.time_boot_ms, gpi.lat) == (200, 474_000_001)
        assert "GLOBAL_POSITION_INT" in client.latest and "HEARTBEAT" in client.latest

        # a corrupted frame of a stream leaves the last good message in place
        bad = bytearray(v.frame(_gpi(400, 474_000_004)))
        bad[-1] ^= 0xFF
        v.send(bytes(bad), v.frame(mav.MAVLink_statustext_message(mav.MAV_SEVERITY_INFO, b"two")))
        assert client.wait("STATUSTEXT", 5.0).text == "two"
        assert client.latest["GLOBAL_POSITION_INT"].time_boot_ms == 200

        # waited for, a stream message comes decoded, in order, as every other message
        v.send(v.frame(_gpi(500, 5)), v.frame(_gpi(600, 6)))
        first = client.wait("GLOBAL_POSITION_INT", 5.0)
        second = client.wait("GLOBAL_POSITION_INT", 5.0)
        assert (first.time_boot_ms, second.time_boot_ms) == (500, 600)
        assert client.rx_dropped == 0

        v.send(v.frame(_gpi(700, 7)))
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline:       # pump keeps it fresh (nothing to decode there)
            client.pump()
            if client.latest["GLOBAL_POSITION_INT"].time_boot_ms == 700:
                break
            time.sleep(0.01)
        assert client.latest["GLOBAL_POSITION_INT"].time_boot_ms == 700
    finally:
        v.heard.set()
        client.close()
        v.sock.close()
