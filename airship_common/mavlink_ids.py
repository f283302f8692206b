"""MAVLink identifiers this project defines on top of the common dialect.

A formation switch is a mission item, so that the lead's mission (uploaded with the standard
mission protocol by QGroundControl, MAVProxy, MAVSDK or airship-gcs) carries it, and every
airship changes formation when the lead reaches it.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import common as _mavlink

MAV_CMD_FORMATION_SWITCH: int = _mavlink.MAV_CMD_USER_1
"""Mission item command (31010, MAV_CMD_USER_1). param1 = index (0-based) of the formation in the
formation set the ground station uploaded; params 2-7 unused (x/y/z ignored). It is a
"do"-type item: it takes effect when the mission sequencer reaches it, i.e. right after the
preceding waypoint is reached."""

FC_COMPONENT_ID: int = _mavlink.MAV_COMP_ID_AUTOPILOT1
FORMATION_MODULE_COMPONENT_ID: int = _mavlink.MAV_COMP_ID_ONBOARD_COMPUTER
GCS_SYSTEM_ID: int = 255

COMPANION_PORT_BASE: int = 15600
"""The SITL's companion link sends to UDP 127.0.0.1:(15600 + port offset + airship id), where the
formation module listens (full scheme: docs/mavlink.md)."""


def companion_port(airship_id: int, port_offset: int = 0) -> int:
    """UDP port on which the formation module of `airship_id` receives its SITL's companion link."""
    return COMPANION_PORT_BASE + port_offset + airship_id
