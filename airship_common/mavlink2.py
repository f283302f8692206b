"""pymavlink connections that speak MAVLink 2 whatever the caller's environment.

pymavlink picks its dialect module at each ``mavlink_connection`` from ``$MAVLINK20``: without it
the MAVLink 1 definitions parse MAVLink 2 frames but drop every extension field silently
(MISSION_CURRENT.mission_state read as missing: `airship-swarm run`'s in-process callers, the
benchmarks among them, never saw a mission complete). The command-line entry points set the
variable; library users (the flight-card harness, scripts) got MAVLink 1.
"""

from __future__ import annotations

import os
from typing import Any

from pymavlink import mavutil


def mavlink2_connection(url: str, **kwargs: Any):
    """``mavutil.mavlink_connection(url, dialect="common", **kwargs)`` with the MAVLink 2
    definitions. Sets MAVLINK20=1 in this process: pymavlink has no other switch."""
    os.environ.setdefault("MAVLINK20", "1")
    return mavutil.mavlink_connection(url, dialect="common", **kwargs)
