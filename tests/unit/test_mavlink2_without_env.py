"""The ground station's and the formation module's MAVLink clients speak MAVLink 2 in a process
that never set MAVLINK20 (a user's script, the flight-card harness, a benchmark): with pymavlink's
MAVLink 1 definitions, MISSION_CURRENT.mission_state was dropped and `run`'s flight loop, used
in-process, never saw the mission complete. Each case runs in a fresh interpreter without it."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]

SCRIPT = textwrap.dedent(r'''
    import os, socket, threading
    assert "MAVLINK20" not in os.environ
    from pymavlink.dialects.v20 import common as mav
    from ground_station.mavlink_client import VehicleClient
    from autopilot.vehicle import VehicleLink

    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM); probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]; probe.close()
    fc = mav.MAVLink(None, 7, 1)
    vehicle = socket.socket(socket.AF_INET, socket.SOCK_DGRAM); vehicle.bind(("127.0.0.1", 0))
    stop = threading.Event()

    def beat():
        while not stop.wait(0.05):
            vehicle.sendto(bytes(mav.MAVLink_heartbeat_message(
                mav.MAV_TYPE_AIRSHIP, mav.MAV_AUTOPILOT_PX4, 0, 0, mav.MAV_STATE_ACTIVE, 3).pack(fc)),
                ("127.0.0.1", port))
            vehicle.sendto(bytes(mav.MAVLink_mission_current_message(
                7, 8, mav.MISSION_STATE_COMPLETE, 0).pack(fc)),
                ("127.0.0.1", port))

    threading.Thread(target=beat, daemon=True).start()
    c = VehicleClient(f"udpin:127.0.0.1:{port}", 7, heartbeat_timeout_s=5.0)
    mc = c.wait("MISSION_CURRENT", 5.0)
    print("mission_state", getattr(mc, "mission_state", None))
    c.close()
    stop.set()
    link = VehicleLink(f"udpin:127.0.0.1:{port}", 7)
    print("module dialect", type(link.conn.mav).__module__)
    link.close()
''')


def test_clients_decode_mavlink2_extension_fields_without_the_environment_variable() -> None:
    env = {k: v for k, v in os.environ.items() if k != "MAVLINK20"}
    p = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=60, cwd=REPO,
                       env=dict(env, PYTHONPATH=str(REPO)))
    assert p.returncode == 0, p.stderr[-2000:]
    assert "mission_state 5" in p.stdout, p.stdout       # MISSION_STATE_COMPLETE survived
    assert "module dialect pymavlink.dialects.v20.common" in p.stdout, p.stdout
