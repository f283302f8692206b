"""Flight modes and how each autopilot personality encodes them on MAVLink.

Two personalities (mavlink_clients.md, section 4):

- ``px4`` (default): HEARTBEAT.autopilot = MAV_AUTOPILOT_PX4, custom_mode = (main << 16) | (sub << 24),
  DO_SET_MODE p2 = main, p3 = sub. MAVSDK and QGroundControl understand this fully.
- ``ardupilot``: HEARTBEAT.autopilot = MAV_AUTOPILOT_ARDUPILOTMEGA, custom_mode = ArduPilot Blimp
  mode number, DO_SET_MODE p2 = number. MAVProxy and pymavlink show the Blimp names.

Blimp has no TAKEOFF and no OFFBOARD mode: TAKEOFF is reported as LOITER (the vehicle climbs to
its takeoff altitude and holds there), OFFBOARD uses 30, the number Blimp reserves for offboard.
Blimp HOLD (6) is accepted and flown as our HOLD, which is reported as LOITER (3).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Optional

from pymavlink.dialects.v20 import ardupilotmega as mav


class FlightMode(enum.Enum):
    """What the flight controller is doing (independent of the personality)."""

    MANUAL = "MANUAL"      # MANUAL_CONTROL sticks: forward speed, yaw rate, climb rate
    HOLD = "HOLD"          # hold (or fly to, after DO_REPOSITION) a position: PX4 Hold / Blimp LOITER
    MISSION = "MISSION"    # fly the uploaded mission
    OFFBOARD = "OFFBOARD"  # follow streamed setpoints
    RTL = "RTL"            # return to home at RTL_RETURN_ALT, then land (RTL_LAND=1) or hold
    LAND = "LAND"          # descend at the current position, disarm on the ground
    TAKEOFF = "TAKEOFF"    # climb to the takeoff altitude, then HOLD


class Personality(enum.Enum):
    PX4 = "px4"
    ARDUPILOT = "ardupilot"


PX4_MAIN_SUB: dict[FlightMode, tuple[int, int]] = {
    FlightMode.MANUAL: (1, 0),
    FlightMode.TAKEOFF: (4, 2),
    FlightMode.HOLD: (4, 3),
    FlightMode.MISSION: (4, 4),
    FlightMode.RTL: (4, 5),
    FlightMode.LAND: (4, 6),
    FlightMode.OFFBOARD: (6, 0),
}

BLIMP_NUMBER: dict[FlightMode, int] = {
    FlightMode.LAND: 0,
    FlightMode.MANUAL: 1,
    FlightMode.HOLD: 3,
    FlightMode.RTL: 4,
    FlightMode.MISSION: 5,
    FlightMode.TAKEOFF: 3,
    FlightMode.OFFBOARD: 30,
}
BLIMP_DECODE: dict[int, FlightMode] = {
    0: FlightMode.LAND,
    1: FlightMode.MANUAL,
    3: FlightMode.HOLD,
    4: FlightMode.RTL,
    5: FlightMode.MISSION,
    6: FlightMode.HOLD,
    30: FlightMode.OFFBOARD,
}


@dataclass(frozen=True)
class ModeCodec:
    """Encodes modes into HEARTBEAT fields and decodes DO_SET_MODE / SET_MODE for one personality."""

    personality: Personality

    @property
    def autopilot(self) -> int:
        """HEARTBEAT.autopilot value."""
        if self.personality is Personality.PX4:
            return mav.MAV_AUTOPILOT_PX4
        return mav.MAV_AUTOPILOT_ARDUPILOTMEGA

    def custom_mode(self, mode: FlightMode) -> int:
        """HEARTBEAT.custom_mode for `mode`."""
        if self.personality is Personality.PX4:
            main, sub = PX4_MAIN_SUB[mode]
            return (main << 16) | (sub << 24)
        return BLIMP_NUMBER[mode]

    def base_mode(self, mode: FlightMode, armed: bool) -> int:
        """HEARTBEAT.base_mode flags: custom mode always enabled, armed bit, and a coarse class."""
        flags = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mav.MAV_MODE_FLAG_STABILIZE_ENABLED
        if armed:
            flags |= mav.MAV_MODE_FLAG_SAFETY_ARMED
        if mode is FlightMode.MANUAL:
            flags |= mav.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        elif mode in (FlightMode.MISSION, FlightMode.RTL, FlightMode.LAND, FlightMode.TAKEOFF):
            flags |= mav.MAV_MODE_FLAG_AUTO_ENABLED | mav.MAV_MODE_FLAG_GUIDED_ENABLED
        else:
            flags |= mav.MAV_MODE_FLAG_GUIDED_ENABLED
        return flags

    def decode_do_set_mode(self, p1: float, p2: float, p3: float) -> Optional[FlightMode]:
        """Mode asked for by MAV_CMD_DO_SET_MODE(p1 base mode, p2 custom/main, p3 sub), or None
        if it names no mode this vehicle has."""
        if not all(_is_small_int(p) for p in (p1, p2)):
            return None
        if not int(p1) & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return None
        if self.personality is Personality.PX4:
            sub = 0 if p3 != p3 else p3  # NaN sub mode = 0
            if not _is_small_int(sub):
                return None
            return self.decode_custom_mode((int(p2) << 16) | (int(sub) << 24))
        return BLIMP_DECODE.get(int(p2))

    def decode_custom_mode(self, custom_mode: int) -> Optional[FlightMode]:
        """Mode named by a full custom_mode value (SET_MODE message, or PX4 packing)."""
        if self.personality is Personality.PX4:
            main = (custom_mode >> 16) & 0xFF
            sub = (custom_mode >> 24) & 0xFF
            for mode, (m, s) in PX4_MAIN_SUB.items():
                if m == main and (s == sub or (main != 4 and sub == 0)):
                    return mode
            return None
        return BLIMP_DECODE.get(int(custom_mode))

    def mode_names(self) -> list[str]:
        """Human-readable names of the settable modes, for STATUSTEXT denials."""
        return sorted(m.value for m in FlightMode)


def _is_small_int(x: float) -> bool:
    return x == x and abs(x) < 2**31 and float(x).is_integer()
