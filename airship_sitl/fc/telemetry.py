"""Telemetry: which message streams at what rate on which link, and how each is built.

Streams are on by default on every link (rates from the SR_* parameters, wall-clock Hz, because
clients judge rates in wall time) and adjustable per link with MAV_CMD_SET_MESSAGE_INTERVAL
(interval us; -1 off; 0 back to default) and REQUEST_DATA_STREAM (ArduPilot stream groups).
Every `time_boot_ms` / `time_usec` field carries **sim time**, so tests can wait on sim time.

Truth: every stream message of one instant is built from one `TelemetryFrame`, i.e. one physics
state; position, velocity, attitude and body rates therefore agree with each other
(velocity = d position / d time_boot_ms, up to the physics integration error).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mav

from airship_sitl.fc.fastpack import PackedMessage, WireFormat
from airship_sitl.fc.geo import GeoPoint
from airship_sitl.vehicle_api import VehicleState

M = mav
ID = {
    "HEARTBEAT": M.MAVLINK_MSG_ID_HEARTBEAT,
    "SYS_STATUS": M.MAVLINK_MSG_ID_SYS_STATUS,
    "SYSTEM_TIME": M.MAVLINK_MSG_ID_SYSTEM_TIME,
    "GPS_RAW_INT": M.MAVLINK_MSG_ID_GPS_RAW_INT,
    "ATTITUDE": M.MAVLINK_MSG_ID_ATTITUDE,
    "ATTITUDE_QUATERNION": M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION,
    "LOCAL_POSITION_NED": M.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
    "GLOBAL_POSITION_INT": M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
    "MISSION_CURRENT": M.MAVLINK_MSG_ID_MISSION_CURRENT,
    "VFR_HUD": M.MAVLINK_MSG_ID_VFR_HUD,
    "POSITION_TARGET_LOCAL_NED": M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED,
    "BATTERY_STATUS": M.MAVLINK_MSG_ID_BATTERY_STATUS,
    "AUTOPILOT_VERSION": M.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
    "HOME_POSITION": M.MAVLINK_MSG_ID_HOME_POSITION,
    "EXTENDED_SYS_STATE": M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
    "OBSTACLE_DISTANCE": M.MAVLINK_MSG_ID_OBSTACLE_DISTANCE,
    "GPS_GLOBAL_ORIGIN": M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN,
    "WIND_COV": M.MAVLINK_MSG_ID_WIND_COV,
}

# message id -> parameter holding its default rate (Hz)
STREAM_RATE_PARAM: dict[int, str] = {
    ID["GLOBAL_POSITION_INT"]: "SR_POS_HZ",
    ID["LOCAL_POSITION_NED"]: "SR_POS_HZ",
    ID["ATTITUDE"]: "SR_ATT_HZ",
    ID["ATTITUDE_QUATERNION"]: "SR_ATT_HZ",
    ID["SYS_STATUS"]: "SR_EXT_HZ",
    ID["GPS_RAW_INT"]: "SR_EXT_HZ",
    ID["BATTERY_STATUS"]: "SR_EXT_HZ",
    ID["EXTENDED_SYS_STATE"]: "SR_EXT_HZ",
    ID["MISSION_CURRENT"]: "SR_EXT_HZ",
    ID["SYSTEM_TIME"]: "SR_EXT_HZ",
    ID["VFR_HUD"]: "SR_HUD_HZ",
    ID["POSITION_TARGET_LOCAL_NED"]: "SR_HUD_HZ",
    ID["WIND_COV"]: "SR_HUD_HZ",
    ID["OBSTACLE_DISTANCE"]: "SR_OBST_HZ",
    ID["HOME_POSITION"]: "SR_HOME_HZ",
    ID["GPS_GLOBAL_ORIGIN"]: "SR_HOME_HZ",
}
STREAMED: tuple[int, ...] = tuple(STREAM_RATE_PARAM)

# REQUEST_DATA_STREAM group -> messages (ArduPilot's grouping, restricted to what we send)
DATA_STREAM_GROUPS: dict[int, tuple[int, ...]] = {
    M.MAV_DATA_STREAM_EXTENDED_STATUS: (
        ID["SYS_STATUS"], ID["GPS_RAW_INT"], ID["MISSION_CURRENT"], ID["EXTENDED_SYS_STATE"],
        ID["HOME_POSITION"], ID["GPS_GLOBAL_ORIGIN"]),
    M.MAV_DATA_STREAM_POSITION: (ID["GLOBAL_POSITION_INT"], ID["LOCAL_POSITION_NED"]),
    M.MAV_DATA_STREAM_EXTRA1: (ID["ATTITUDE"], ID["ATTITUDE_QUATERNION"]),
    M.MAV_DATA_STREAM_EXTRA2: (ID["VFR_HUD"],),
    M.MAV_DATA_STREAM_EXTRA3: (
        ID["SYSTEM_TIME"], ID["BATTERY_STATUS"], ID["OBSTACLE_DISTANCE"], ID["POSITION_TARGET_LOCAL_NED"],
        ID["WIND_COV"]),
}
DATA_STREAM_GROUPS[M.MAV_DATA_STREAM_ALL] = tuple(sorted({i for g in DATA_STREAM_GROUPS.values() for i in g}))


class StreamScheduler:
    """Per-link message intervals (wall s) and due times. None interval = use the default."""

    def __init__(self, links: list[str], default_interval_s: Callable[[int], float]) -> None:
        self.default_interval_s = default_interval_s
        self._override: dict[str, dict[int, float]] = {ln: {} for ln in links}
        self._next: dict[str, dict[int, float]] = {ln: {} for ln in links}
        # per link: (msgid, interval) of the streams that are on, and the earliest due time; both
        # rebuilt after any interval change (`invalidate`, set_interval_us)
        self._active: dict[str, list[tuple[int, float]]] = {}
        self._earliest: dict[str, float] = {}

    def invalidate(self) -> None:
        """Default intervals may have changed (a stream-rate parameter was set)."""
        self._active.clear()
        self._earliest.clear()

    def interval_s(self, link: str, msgid: int) -> float:
        """Current interval (s); math.inf = off."""
        ov = self._override.get(link, {}).get(msgid)
        if ov is not None:
            return ov
        return self.default_interval_s(msgid)

    def set_interval_us(self, link: str, msgid: int, interval_us: float) -> None:
        """MAV_CMD_SET_MESSAGE_INTERVAL semantics: -1 off, 0 default, > 0 interval in us."""
        ov = self._override[link]
        if interval_us == 0:
            ov.pop(msgid, None)
        elif interval_us < 0:
            ov[msgid] = math.inf
        else:
            ov[msgid] = interval_us * 1e-6
        self._next[link].pop(msgid, None)
        self._active.pop(link, None)
        self._earliest.pop(link, None)

    def set_rate_hz(self, link: str, msgid: int, hz: float) -> None:
        self.set_interval_us(link, msgid, -1 if hz <= 0 else 1e6 / hz)

    def due(self, link: str, now_s: float) -> list[int]:
        """Messages due on `link` at time now_s (s) (and schedules their next time)."""
        if now_s < self._earliest.get(link, -math.inf) - 1e-6:
            return []  # nothing due: the earliest stream's time has not come
        active = self._active.get(link)
        if active is None:
            active = [(i, iv) for i in STREAMED if math.isfinite(iv := self.interval_s(link, i))]
            self._active[link] = active
        out = []
        nxt = self._next[link]
        earliest = math.inf
        for msgid, iv in active:
            t = nxt.get(msgid)
            if t is None or now_s >= t - 1e-6:  # tolerance: float noise of accumulated times
                out.append(msgid)
                # Keep phase but never fall behind by more than one interval.
                t = nxt[msgid] = max((t if t is not None else now_s) + iv, now_s)
            if t < earliest:
                earliest = t
        self._earliest[link] = earliest
        return out


@dataclass
class TelemetryFrame:
    """Everything one round of telemetry is built from, sampled at one physics state."""

    state: VehicleState
    geo: GeoPoint                 # position of the airship
    home: GeoPoint
    home_ned: tuple[float, float, float]
    origin: GeoPoint
    armed: bool
    landed_state: int             # MAV_LANDED_STATE
    battery_v: float
    battery_a: float
    battery_mah: float
    battery_pct: int
    mission_seq: int
    mission_total: int
    mission_state: int
    mission_mode: int
    target_ned: Optional[tuple[float, float, float]] = None
    target_vel_ned: Optional[tuple[float, float, float]] = None
    target_yaw_rad: Optional[float] = None
    thrust_fraction: float = 0.0
    unix_epoch_s: float = 0.0
    sensors: int = 0
    obstacle: Optional[object] = None   # a built OBSTACLE_DISTANCE message or None
    comm_errors: dict = field(default_factory=dict)  # link receive error counters (all links)
    wind_estimate_ne: Optional[tuple[float, float]] = None   # the onboard wind estimate, m/s
    extras: dict = field(default_factory=dict)

    @property
    def time_boot_ms(self) -> int:
        return int(round(self.state.t_s * 1000.0)) & 0xFFFFFFFF

    @property
    def time_usec(self) -> int:
        return int(round(self.state.t_s * 1e6))


# MAV_SYS_STATUS bits present/enabled/healthy on the simulated vehicle (see mavlink_clients.md 3b)
SENSORS = (
    M.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | M.MAV_SYS_STATUS_SENSOR_3D_MAG
    | M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | M.MAV_SYS_STATUS_SENSOR_GPS
    | M.MAV_SYS_STATUS_AHRS
    | M.MAV_SYS_STATUS_SENSOR_BATTERY
    | M.MAV_SYS_STATUS_PREARM_CHECK
)


def _i32(x: float) -> int:
    return int(max(-(2**31), min(2**31 - 1, round(x))))


def _i16(x: float) -> int:
    return int(max(-32768, min(32767, round(x))))


def _global_position_int(f: TelemetryFrame) -> tuple:
    s = f.state
    hdg = math.degrees(s.rpy_rad[2]) % 360.0
    return (
        f.time_boot_ms, _i32(f.geo.lat_deg * 1e7), _i32(f.geo.lon_deg * 1e7),
        _i32(f.geo.alt_m * 1000.0), _i32((f.geo.alt_m - f.home.alt_m) * 1000.0),
        _i16(s.v_ned_mps[0] * 100.0), _i16(s.v_ned_mps[1] * 100.0), _i16(s.v_ned_mps[2] * 100.0),
        int(round(hdg * 100.0)) % 36000,
    )


def _local_position_ned(f: TelemetryFrame) -> tuple:
    p, v = f.state.p_ned_m, f.state.v_ned_mps
    return (f.time_boot_ms, float(p[0]), float(p[1]), float(p[2]), float(v[0]), float(v[1]), float(v[2]))


def _attitude(f: TelemetryFrame) -> tuple:
    r, w = f.state.rpy_rad, f.state.omega_body_radps
    return (f.time_boot_ms, float(r[0]), float(r[1]), float(r[2]), float(w[0]), float(w[1]), float(w[2]))


def _attitude_quaternion(f: TelemetryFrame) -> tuple:
    q, w = f.state.q_ned_body, f.state.omega_body_radps
    return (f.time_boot_ms, float(q[0]), float(q[1]), float(q[2]), float(q[3]),
            float(w[0]), float(w[1]), float(w[2]), [1.0, 0.0, 0.0, 0.0])


def _gps_raw_int(f: TelemetryFrame) -> tuple:
    s = f.state
    gs = s.ground_speed_mps
    cog = (math.degrees(math.atan2(s.v_ned_mps[1], s.v_ned_mps[0])) % 360.0) if gs > 0.1 else 0.0
    return (
        f.time_usec, M.GPS_FIX_TYPE_3D_FIX, _i32(f.geo.lat_deg * 1e7), _i32(f.geo.lon_deg * 1e7),
        _i32(f.geo.alt_m * 1000.0), 80, 120, int(min(65534, gs * 100.0)),
        int(round(cog * 100.0)) % 36000, 14, _i32(f.geo.alt_m * 1000.0), 500, 800, 100, 0, 0)


def _vfr_hud(f: TelemetryFrame) -> tuple:
    s = f.state
    hdg = int(round(math.degrees(s.rpy_rad[2]))) % 360
    return (
        float(s.airspeed_mps), float(s.ground_speed_mps), hdg,
        int(round(100.0 * max(0.0, min(1.0, f.thrust_fraction)))), float(f.geo.alt_m),
        float(-s.v_ned_mps[2]))


def _sys_status(f: TelemetryFrame) -> tuple:
    # errors_comm: every dropped frame; errors_count1..4: bad CRC, malformed, signature
    # (bad or missing), unknown message id (uint16 fields, saturating)
    e = f.comm_errors
    c = [min(65535, int(e.get(k, 0))) for k in ("rx_bad_crc", "rx_malformed", "rx_signature", "rx_unknown_msgid")]
    return (
        SENSORS, SENSORS, f.sensors or SENSORS, 100, int(f.battery_v * 1000.0),
        int(round(f.battery_a * 100.0)), f.battery_pct, 0, min(65535, sum(c)), c[0], c[1], c[2], c[3], 0, 0, 0)


def _battery_status(f: TelemetryFrame) -> tuple:
    cells_mv = int(round(f.battery_v * 1000.0 / 4.0))
    volts = [cells_mv] * 4 + [65535] * 6
    return (
        0, M.MAV_BATTERY_FUNCTION_ALL, M.MAV_BATTERY_TYPE_LIPO, 2500, volts,
        int(round(f.battery_a * 100.0)), int(round(f.battery_mah)), -1, f.battery_pct, 0,
        M.MAV_BATTERY_CHARGE_STATE_OK, [0, 0, 0, 0], 0, 0)


def _extended_sys_state(f: TelemetryFrame) -> tuple:
    return (M.MAV_VTOL_STATE_UNDEFINED, f.landed_state)


def _mission_current(f: TelemetryFrame) -> tuple:
    return (f.mission_seq, f.mission_total, f.mission_state, f.mission_mode)


def _system_time(f: TelemetryFrame) -> tuple:
    return (int(f.unix_epoch_s * 1e6), f.time_boot_ms)


def _home_position(f: TelemetryFrame) -> tuple:
    h, hn = f.home, f.home_ned
    return (
        _i32(h.lat_deg * 1e7), _i32(h.lon_deg * 1e7), _i32(h.alt_m * 1000.0),
        float(hn[0]), float(hn[1]), float(hn[2]), [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, f.time_usec)


def _position_target_local_ned(f: TelemetryFrame) -> Optional[tuple]:
    if f.target_ned is None and f.target_vel_ned is None:
        return None
    mask = 0x1C0  # accelerations ignored; yaw (bit 10) and yaw rate (bit 11) below
    x = y = z = vx = vy = vz = 0.0
    if f.target_ned is None:
        mask |= 0b111
    else:
        x, y, z = f.target_ned
    if f.target_vel_ned is None:
        mask |= 0b111000
    else:
        vx, vy, vz = f.target_vel_ned
    yaw = 0.0
    if f.target_yaw_rad is None:
        mask |= 1 << 10
    else:
        yaw = f.target_yaw_rad
    mask |= 1 << 11
    return (f.time_boot_ms, M.MAV_FRAME_LOCAL_NED, mask, x, y, z, vx, vy, vz, 0.0, 0.0, 0.0, yaw, 0.0)


def _wind_cov(f: TelemetryFrame) -> tuple:
    """WIND_COV (PX4's wind message): the low-level control's estimate of the air's velocity
    over ground (north, east; m/s), vertical 0; variances unknown, and the wind itself before
    there is an estimate (NaN, MAVLink's "unknown")."""
    nan = float("nan")
    w = f.wind_estimate_ne or (nan, nan)
    return (f.time_usec, float(w[0]), float(w[1]), 0.0, nan, nan, float(f.geo.alt_m), nan, nan)


def _gps_global_origin(f: TelemetryFrame) -> tuple:
    o = f.origin
    return (_i32(o.lat_deg * 1e7), _i32(o.lon_deg * 1e7), _i32(o.alt_m * 1000.0), f.time_usec)


# message id -> its field values for a frame (pymavlink constructor order, in the MAVLink fields'
# units: degE7, mm, cm/s, cdeg, ms / us of sim time), None = not sent now
_VALUES: dict[int, Callable[[TelemetryFrame], Optional[tuple]]] = {
    ID["GLOBAL_POSITION_INT"]: _global_position_int,
    ID["LOCAL_POSITION_NED"]: _local_position_ned,
    ID["ATTITUDE"]: _attitude,
    ID["ATTITUDE_QUATERNION"]: _attitude_quaternion,
    ID["GPS_RAW_INT"]: _gps_raw_int,
    ID["VFR_HUD"]: _vfr_hud,
    ID["SYS_STATUS"]: _sys_status,
    ID["BATTERY_STATUS"]: _battery_status,
    ID["EXTENDED_SYS_STATE"]: _extended_sys_state,
    ID["MISSION_CURRENT"]: _mission_current,
    ID["SYSTEM_TIME"]: _system_time,
    ID["HOME_POSITION"]: _home_position,
    ID["POSITION_TARGET_LOCAL_NED"]: _position_target_local_ned,
    ID["GPS_GLOBAL_ORIGIN"]: _gps_global_origin,
    ID["WIND_COV"]: _wind_cov,
}
FORMATS: dict[int, WireFormat] = {i: WireFormat(M.mavlink_map[i]) for i in _VALUES}
"""Wire format of every message built from a frame (all streamed ones but OBSTACLE_DISTANCE,
which the obstacle sensor builds)."""


def pack(msgid: int, f: TelemetryFrame):
    """The message `msgid` for frame `f` (a PackedMessage; OBSTACLE_DISTANCE: the sensor's
    pymavlink message), or None if this vehicle does not produce it now."""
    if msgid == ID["OBSTACLE_DISTANCE"]:
        return f.obstacle
    values = _VALUES.get(msgid)
    v = values(f) if values is not None else None
    return None if v is None else FORMATS[msgid].message(v)


def mission_current(seq: int, total: int, state: int, mode: int) -> PackedMessage:
    """MISSION_CURRENT (seq, total items, MISSION_STATE, mission mode 1 = running the mission),
    for the flight controller's event-driven sends outside the streams."""
    return FORMATS[ID["MISSION_CURRENT"]].message((seq, total, state, mode))


def euler_rates_from_body_rates(rpy_rad: np.ndarray, omega_body_radps: np.ndarray) -> np.ndarray:
    """(phi_dot, theta_dot, psi_dot) from body rates (p, q, r), Z-Y-X Euler (Fossen 2.29)."""
    phi, theta = float(rpy_rad[0]), float(rpy_rad[1])
    p, q, r = (float(v) for v in omega_body_radps)
    sp, cp, ct, tt = math.sin(phi), math.cos(phi), math.cos(theta), math.tan(theta)
    return np.array([p + sp * tt * q + cp * tt * r, cp * q - sp * r, (sp * q + cp * r) / ct])
