"""COMMAND_LONG / COMMAND_INT: parameter checks and dispatch to the flight controller.

Every command gets exactly one COMMAND_ACK from component 1 addressed to its sender:
ACCEPTED, DENIED (with a STATUSTEXT saying why and `result_param2` = a `Reason` code), or
UNSUPPORTED for commands this vehicle does not implement. Unused params may be NaN or 0
(MAVSDK sends NaN, MAVProxy 0); infinities are always denied, and so are NaN where a value is
required.

Supported: COMPONENT_ARM_DISARM (400), DO_SET_MODE (176), NAV_TAKEOFF (22), NAV_LAND (21),
NAV_RETURN_TO_LAUNCH (20), NAV_LOITER_UNLIM (17, = hold here), DO_REPOSITION (192), DO_CHANGE_SPEED
(178), MISSION_START (300), DO_SET_MISSION_CURRENT (224), DO_SET_HOME (179),
SET_MESSAGE_INTERVAL (511), GET_MESSAGE_INTERVAL (510), REQUEST_MESSAGE (512),
REQUEST_AUTOPILOT_CAPABILITIES (520), REQUEST_PROTOCOL_VERSION (519, deprecated: = REQUEST_MESSAGE
of PROTOCOL_VERSION, 300).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import Optional, Protocol

from pymavlink.dialects.v20 import ardupilotmega as mav


class Reason(enum.IntEnum):
    """COMMAND_ACK.result_param2 on DENIED (and the STATUSTEXT says it in words)."""

    NONE = 0
    NOT_FINITE = 1        # a parameter is NaN where required, or infinite
    OUT_OF_RANGE = 2      # a parameter is outside its documented range
    NOT_ARMED = 3         # needs the vehicle armed
    WRONG_STATE = 4       # not possible in the current mode / landed state
    NO_MISSION = 5        # mission command without a (flyable) mission
    NO_SETPOINT = 6       # OFFBOARD without a fresh setpoint stream
    UNKNOWN_MODE = 7      # DO_SET_MODE names no mode of this personality
    UNKNOWN_MESSAGE = 8   # message id this vehicle does not send


class Denied(Exception):
    """Raised by command handlers and FC operations: the command is refused."""

    def __init__(self, reason: Reason, text: str, result: int = mav.MAV_RESULT_DENIED) -> None:
        super().__init__(text)
        self.reason = reason
        self.text = text
        self.result = result


@dataclass(frozen=True)
class Command:
    """A decoded COMMAND_LONG or COMMAND_INT. For COMMAND_INT x/y are degE7 integers in p5/p6
    (as floats) and `frame` is set; for COMMAND_LONG frame is None and p5/p6 are degrees."""

    command: int
    p1: float
    p2: float
    p3: float
    p4: float
    p5: float
    p6: float
    p7: float
    frame: Optional[int]
    src_sys: int
    src_comp: int
    link: str

    @staticmethod
    def from_msg(m, link: str) -> "Command":
        if m.get_type() == "COMMAND_INT":
            return Command(m.command, m.param1, m.param2, m.param3, m.param4, float(m.x), float(m.y), m.z,
                           m.frame, m.get_srcSystem(), m.get_srcComponent(), link)
        return Command(m.command, m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7,
                       None, m.get_srcSystem(), m.get_srcComponent(), link)

    def lat_lon_deg(self) -> tuple[float, float]:
        """(lat, lon) in degrees from p5/p6 whatever the carrier; NaN if unset."""
        if self.frame is not None:
            if self.p5 == 0 and self.p6 == 0:
                return math.nan, math.nan
            return self.p5 / 1e7, self.p6 / 1e7
        return self.p5, self.p6


def unset(x: float) -> bool:
    """NaN means "not set / use the default"."""
    return x != x


def require_finite(name: str, x: float) -> float:
    if not math.isfinite(x):
        raise Denied(Reason.NOT_FINITE, f"{name} {x} not finite")
    return x


def reject_inf(cmd: Command) -> None:
    for i, p in enumerate((cmd.p1, cmd.p2, cmd.p3, cmd.p4, cmd.p5, cmd.p6, cmd.p7)):
        if math.isinf(p):
            raise Denied(Reason.NOT_FINITE, f"param{i + 1} is infinite")


class VehicleOps(Protocol):
    """What the dispatcher needs from the flight controller (implemented by core.FlightController)."""

    def op_arm(self, arm: bool, force: bool) -> None: ...
    def op_set_mode_do_set_mode(self, p1: float, p2: float, p3: float) -> None: ...
    def op_takeoff(self, alt_param: float) -> None: ...
    def op_land(self, lat: float, lon: float) -> None: ...
    def op_rtl(self) -> None: ...
    def op_hold_here(self) -> None: ...
    def op_reposition(self, speed: float, flags: float, yaw: float, lat: float, lon: float, alt: float, frame: Optional[int]) -> None: ...
    def op_change_speed(self, speed: float) -> None: ...
    def op_mission_start(self, first: float) -> None: ...
    def op_set_mission_current(self, seq: float) -> None: ...
    def op_set_home(self, use_current: bool, lat: float, lon: float, alt: float) -> None: ...
    def op_set_message_interval(self, link: str, msgid: float, interval_us: float) -> None: ...
    def op_get_message_interval(self, link: str, msgid: float) -> None: ...
    def op_request_message(self, link: str, msgid: float, p2: float, target: tuple[int, int]) -> None: ...


class CommandDispatcher:
    """Maps command ids to checks + FC operations; returns the ACK result."""

    def __init__(self, ops: VehicleOps) -> None:
        self.ops = ops
        self.table = {
            mav.MAV_CMD_COMPONENT_ARM_DISARM: self._arm,
            mav.MAV_CMD_DO_SET_MODE: self._set_mode,
            mav.MAV_CMD_NAV_TAKEOFF: self._takeoff,
            mav.MAV_CMD_NAV_LAND: self._land,
            mav.MAV_CMD_NAV_RETURN_TO_LAUNCH: lambda c: self.ops.op_rtl(),
            mav.MAV_CMD_NAV_LOITER_UNLIM: lambda c: self.ops.op_hold_here(),
            mav.MAV_CMD_DO_REPOSITION: self._reposition,
            mav.MAV_CMD_DO_CHANGE_SPEED: self._change_speed,
            mav.MAV_CMD_MISSION_START: lambda c: self.ops.op_mission_start(c.p1),
            mav.MAV_CMD_DO_SET_MISSION_CURRENT: lambda c: self.ops.op_set_mission_current(require_finite("seq", c.p1)),
            mav.MAV_CMD_DO_SET_HOME: self._set_home,
            mav.MAV_CMD_SET_MESSAGE_INTERVAL: self._set_interval,
            mav.MAV_CMD_GET_MESSAGE_INTERVAL: lambda c: self.ops.op_get_message_interval(c.link, require_finite("message id", c.p1)),
            mav.MAV_CMD_REQUEST_MESSAGE: lambda c: self.ops.op_request_message(
                c.link, require_finite("message id", c.p1), c.p2, (c.src_sys, c.src_comp)),
            mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: lambda c: self.ops.op_request_message(
                c.link, float(mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION), math.nan, (c.src_sys, c.src_comp)),
            mav.MAV_CMD_REQUEST_PROTOCOL_VERSION: lambda c: self.ops.op_request_message(
                c.link, 300.0, math.nan, (c.src_sys, c.src_comp)),
        }

    def supports(self, command: int) -> bool:
        return command in self.table

    def dispatch(self, cmd: Command) -> tuple[int, Reason, str]:
        """(MAV_RESULT, reason, text) for `cmd`; text is empty when accepted."""
        fn = self.table.get(cmd.command)
        if fn is None:
            return mav.MAV_RESULT_UNSUPPORTED, Reason.NONE, f"command {cmd.command} unsupported"
        try:
            reject_inf(cmd)
            fn(cmd)
        except Denied as d:
            return d.result, d.reason, d.text
        return mav.MAV_RESULT_ACCEPTED, Reason.NONE, ""

    def _arm(self, c: Command) -> None:
        if c.p1 not in (0.0, 1.0):
            raise Denied(Reason.OUT_OF_RANGE, f"arm param1 {c.p1} not 0 or 1")
        self.ops.op_arm(c.p1 == 1.0, c.p2 == 21196.0)

    def _set_mode(self, c: Command) -> None:
        require_finite("base mode", c.p1)
        require_finite("custom mode", c.p2)
        self.ops.op_set_mode_do_set_mode(c.p1, c.p2, c.p3)

    def _takeoff(self, c: Command) -> None:
        self.ops.op_takeoff(c.p7)

    def _land(self, c: Command) -> None:
        lat, lon = c.lat_lon_deg()
        self.ops.op_land(lat, lon)

    def _reposition(self, c: Command) -> None:
        lat, lon = c.lat_lon_deg()
        self.ops.op_reposition(c.p1, c.p2, c.p4, lat, lon, c.p7, c.frame)

    def _change_speed(self, c: Command) -> None:
        self.ops.op_change_speed(c.p2)

    def _set_home(self, c: Command) -> None:
        lat, lon = c.lat_lon_deg()
        self.ops.op_set_home(c.p1 == 1.0, lat, lon, c.p7)

    def _set_interval(self, c: Command) -> None:
        require_finite("message id", c.p1)
        require_finite("interval", c.p2)
        self.ops.op_set_message_interval(c.link, c.p1, c.p2)
