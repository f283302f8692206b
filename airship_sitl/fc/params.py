"""Flight-controller parameters: definitions, typed values, wire encoding, persistence.

Wire encoding follows the HEARTBEAT personality (mavlink_clients.md, section 3e): PX4 clients
expect integer parameters *bytewise* (the int32 bit pattern reinterpreted as the float in
PARAM_VALUE.param_value); ArduPilot clients expect a C cast (4242 -> 4242.0). Incoming PARAM_SET
is decoded with the parameter's own stored type, whatever type the client claims (MAVProxy sends
REAL32 for ArduPilot integers).

Persistence is a side effect at the edge: `ParamStore` calls `on_change(values)` after every
accepted set; `ParamFile` is the JSON file the runner wires to it.
"""

from __future__ import annotations

import json
import math
import os
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Optional

from pymavlink.dialects.v20 import ardupilotmega as mav

REAL32 = mav.MAV_PARAM_TYPE_REAL32
INT32 = mav.MAV_PARAM_TYPE_INT32


@dataclass(frozen=True)
class ParamDef:
    """One parameter: name (<= 16 chars), MAVLink type, default, inclusive range, meaning+unit."""

    name: str
    ptype: int
    default: float
    lo: float
    hi: float
    doc: str
    read_only: bool = False

    @property
    def is_int(self) -> bool:
        return self.ptype != REAL32


def default_param_defs(
    *,
    u_max_mps: float,
    sysid: int,
    climb_max_mps: float = 1.5,
    accept_radius_m: float = 8.0,
) -> list[ParamDef]:
    """The parameter table. Names follow PX4 where PX4 has the same concept (MAVSDK reads
    MIS_TAKEOFF_ALT and RTL_RETURN_ALT by name); `ASH_*` are this simulator's own. Defaults that
    depend on the vehicle scale come from its limits and its station-keeping radius."""
    acc = max(0.1, 2.0 * accept_radius_m)
    alt_rad = max(0.2, 0.375 * accept_radius_m)
    land = max(0.05, min(0.7, 0.5 * climb_max_mps))
    return [
        ParamDef("MAV_SYS_ID", INT32, sysid, 1, 254, "MAVLink system id = airship id (read-only; set by --id)", read_only=True),
        ParamDef("MIS_TAKEOFF_ALT", REAL32, 10.0, 0.5, 2000.0, "takeoff altitude above home, m"),
        ParamDef("RTL_RETURN_ALT", REAL32, 30.0, 1.0, 2000.0, "RTL cruise altitude above home, m"),
        ParamDef("RTL_LAND", INT32, 1, 0, 1, "after RTL arrives home: 1 land, 0 hold"),
        ParamDef("NAV_ACC_RAD", REAL32, acc, 0.1, 1000.0, "default waypoint acceptance radius (horizontal), m"),
        ParamDef("NAV_ALT_RAD", REAL32, alt_rad, 0.1, 1000.0, "waypoint altitude acceptance, m"),
        ParamDef("MPC_XY_CRUISE", REAL32, min(5.0, u_max_mps), 0.1, max(u_max_mps, 0.1), "mission / goto cruise speed, m/s (<= vehicle max)"),
        ParamDef("MPC_LAND_SPEED", REAL32, land, 0.05, 5.0, "descent rate in LAND and RTL-land, m/s"),
        ParamDef("ASH_MIS_COMP", INT32, 1, 0, 1, "MISSION mode: 1 = fresh companion-link setpoints steer while the vehicle sequences the mission"),
        ParamDef("ASH_MAX_DIST", REAL32, 50000.0, 10.0, 1.0e6, "max horizontal distance from home of any commanded target, m"),
        ParamDef("ASH_MAX_ALT", REAL32, 3000.0, 1.0, 20000.0, "max commanded altitude above home, m"),
        ParamDef("COM_OF_LOSS_T", REAL32, 1.0, 0.1, 60.0, "offboard setpoint loss timeout (wall s); also entry freshness"),
        ParamDef("COM_OBL_RC_ACT", INT32, 5, 0, 5, "offboard loss action: 0/5 hold, 3 RTL, 4 land (PX4 numbers)"),
        ParamDef("COM_DL_LOSS_T", REAL32, 10.0, 1.0, 300.0, "GCS link loss timeout since the last GCS HEARTBEAT (wall s)"),
        ParamDef("NAV_DLL_ACT", INT32, 0, 0, 3, "GCS link loss action: 0 disabled, 1 hold, 2 RTL, 3 land (PX4 numbers)"),
        ParamDef("SR_POS_HZ", REAL32, 5.0, 0.0, 50.0, "default rate GLOBAL_POSITION_INT, LOCAL_POSITION_NED, Hz of sim time"),
        ParamDef("SR_ATT_HZ", REAL32, 5.0, 0.0, 50.0, "default rate ATTITUDE, ATTITUDE_QUATERNION, Hz of sim time"),
        ParamDef("SR_EXT_HZ", REAL32, 1.0, 0.0, 50.0, "default rate SYS_STATUS, GPS_RAW_INT, BATTERY_STATUS, EXTENDED_SYS_STATE, MISSION_CURRENT, SYSTEM_TIME, Hz"),
        ParamDef("SR_HUD_HZ", REAL32, 4.0, 0.0, 50.0, "default rate VFR_HUD, POSITION_TARGET_LOCAL_NED, Hz of sim time"),
        ParamDef("SR_OBST_HZ", REAL32, 2.0, 0.0, 50.0, "default rate OBSTACLE_DISTANCE, Hz of sim time"),
        ParamDef("SR_HOME_HZ", REAL32, 0.5, 0.0, 10.0, "default rate HOME_POSITION, Hz of sim time"),
        ParamDef("MAV_SIGN_REQ", INT32, 1, 0, 1, "with a signing key configured: 1 refuse unsigned frames, 0 accept them"),
        ParamDef("BAT_CAPACITY", REAL32, 20000.0, 100.0, 1.0e6, "battery capacity, mAh"),
        ParamDef("BAT_I_IDLE", REAL32, 0.5, 0.0, 100.0, "battery current with thrusters off, A"),
        ParamDef("BAT_I_PER_N", REAL32, 0.2, 0.0, 100.0, "battery current per newton of thrust, A/N"),
    ]


class ParamError(Exception):
    """A PARAM_SET that cannot be applied; `code` is a MAV_PARAM_ERROR value."""

    def __init__(self, code: int, text: str) -> None:
        super().__init__(text)
        self.code = code


def encode_value(value: float, ptype: int, bytewise: bool) -> float:
    """Value -> PARAM_VALUE.param_value float for the wire."""
    if ptype == REAL32:
        return float(value)
    if bytewise:
        return struct.unpack("<f", struct.pack("<i", int(value)))[0]
    return float(int(value))


def decode_value(wire: float, ptype: int, bytewise: bool, wire_type: int) -> float:
    """PARAM_SET.param_value -> value, using the stored type `ptype`. A bytewise client that
    sends REAL32 (pymavlink's default) for an int parameter means the plain float."""
    if ptype == REAL32:
        return float(wire)
    if bytewise and wire_type != REAL32:
        return float(struct.unpack("<i", struct.pack("<f", wire))[0])
    if not math.isfinite(wire):
        raise ParamError(mav.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE, f"value {wire} is not finite")
    if not float(wire).is_integer():
        raise ParamError(mav.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE, f"value {wire} is not an integer")
    return float(int(wire))


class ParamStore:
    """Typed parameter values. Set through `set()`, which validates and calls `on_change`."""

    def __init__(
        self,
        defs: Iterable[ParamDef],
        saved: Optional[dict[str, float]] = None,
        on_change: Optional[Callable[[dict[str, float]], None]] = None,
    ) -> None:
        self.defs: list[ParamDef] = list(defs)
        self._by_name = {d.name: d for d in self.defs}
        self._index = {d.name: i for i, d in enumerate(self.defs)}
        self._values: dict[str, float] = {d.name: float(d.default) for d in self.defs}
        self._on_change = on_change
        self.ignored_saved: list[str] = []
        for name, v in (saved or {}).items():
            d = self._by_name.get(name)
            if d is None or d.read_only:
                self.ignored_saved.append(name)
                continue
            try:
                self._check(d, float(v))
            except (ParamError, TypeError, ValueError):
                self.ignored_saved.append(name)
                continue
            self._values[name] = float(v)
        self._listeners: list[Callable[[str, float], None]] = []

    def __len__(self) -> int:
        return len(self.defs)

    def __getitem__(self, name: str) -> float:
        return self._values[name]

    def get(self, name: str) -> float:
        return self._values[name]

    def definition(self, name: str) -> Optional[ParamDef]:
        return self._by_name.get(name)

    def index_of(self, name: str) -> int:
        return self._index[name]

    def by_index(self, index: int) -> Optional[ParamDef]:
        return self.defs[index] if 0 <= index < len(self.defs) else None

    def add_listener(self, fn: Callable[[str, float], None]) -> None:
        """fn(name, value) after every accepted set."""
        self._listeners.append(fn)

    @staticmethod
    def _check(d: ParamDef, value: float) -> None:
        if not math.isfinite(value):
            raise ParamError(mav.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE, f"{d.name}: value {value} is not finite")
        if d.is_int and not float(value).is_integer():
            raise ParamError(mav.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE, f"{d.name}: {value} is not an integer")
        if not d.lo <= value <= d.hi:
            raise ParamError(
                mav.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE, f"{d.name}: {value:g} outside [{d.lo:g}, {d.hi:g}]"
            )

    def set(self, name: str, value: float) -> float:
        """Validate and store; returns the stored value. Raises ParamError (state unchanged)."""
        d = self._by_name.get(name)
        if d is None:
            raise ParamError(mav.MAV_PARAM_ERROR_DOES_NOT_EXIST, f"unknown parameter {name!r}")
        if d.read_only:
            raise ParamError(mav.MAV_PARAM_ERROR_READ_ONLY, f"{name} is read-only")
        self._check(d, value)
        self._values[name] = float(value)
        if self._on_change is not None:
            self._on_change(self.snapshot())
        for fn in self._listeners:
            fn(name, float(value))
        return self._values[name]

    def snapshot(self) -> dict[str, float]:
        """Non-read-only values, for persistence."""
        return {d.name: self._values[d.name] for d in self.defs if not d.read_only}


class ParamFile:
    """JSON persistence of one airship's parameters: <state_dir>/airship-<id>/params.json.
    Written atomically (temp file + rename) so a crash never leaves a torn file."""

    def __init__(self, state_dir: str | Path, sysid: int) -> None:
        self.path = Path(state_dir) / f"airship-{sysid}" / "params.json"

    def load(self) -> dict[str, float]:
        """Saved values ({} if none). A corrupt file is an error naming the file."""
        if not self.path.exists():
            return {}
        try:
            data = json.loads(self.path.read_text())
        except (OSError, json.JSONDecodeError) as e:
            raise ValueError(f"{self.path}: cannot read saved parameters: {e}") from e
        if not isinstance(data, dict):
            raise ValueError(f"{self.path}: expected a JSON object of name -> value")
        return {str(k): float(v) for k, v in data.items() if isinstance(v, (int, float))}

    def save(self, values: dict[str, float]) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.path.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(values, indent=1, sort_keys=True))
        os.replace(tmp, self.path)
