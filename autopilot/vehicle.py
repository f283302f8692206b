"""The formation module's MAVLink link to its own vehicle (companion link).

Reads the vehicle's state, obstacle sensor, mode and mission progress; downloads the mission
(non-blocking, one request per message received, so it works inside a lockstep tick); sends
setpoints and STATUSTEXT. Nothing is sent while reading (`poll`): an answer that needs one is
sent from `service`, in the tick's work phase, so in lockstep every request reaches the vehicle
at the start of the next tick and the mission download takes the same ticks in every run. Works against any MAVLink vehicle by URL: this project's SITL or an
ArduPilot/PX4 airship. No Zenoh here.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Optional

from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mav

from airship_common.geodesy import NedFrame
from airship_common.mavframes import datagrams, decode_frame, decode_frames, read_datagrams, sender_of, split_frames
from airship_common.mavlink2 import mavlink2_connection
from airship_common.mavlink_ids import FORMATION_MODULE_COMPONENT_ID, FC_COMPONENT_ID

POSITION_MESSAGES = ("GLOBAL_POSITION_INT", "ATTITUDE", "LOCAL_POSITION_NED")
_POSITION_IDS = {getattr(mav, f"MAVLINK_MSG_ID_{name}"): name for name in POSITION_MESSAGES}

# What the module asks of its companion link (MAV_CMD_SET_MESSAGE_INTERVAL, us; -1 = off): the
# position and attitude at the formation rate, mission progress and the obstacle sensor; the
# rest of the vehicle's default streams is for ground stations and costs the module parsing time.
COMPANION_STREAMS_US = {
    mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 100_000,
    mav.MAVLINK_MSG_ID_ATTITUDE: 100_000,
    mav.MAVLINK_MSG_ID_MISSION_CURRENT: 500_000,
    mav.MAVLINK_MSG_ID_OBSTACLE_DISTANCE: 500_000,
    mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED: -1,
    mav.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: -1,
    mav.MAVLINK_MSG_ID_GPS_RAW_INT: -1,
    mav.MAVLINK_MSG_ID_SYS_STATUS: -1,
    mav.MAVLINK_MSG_ID_BATTERY_STATUS: -1,
    mav.MAVLINK_MSG_ID_VFR_HUD: 100_000,      # airspeed: the controller's wind estimate
    mav.MAVLINK_MSG_ID_WIND_COV: 100_000,     # the vehicle's own wind estimate, where it has one
    mav.MAVLINK_MSG_ID_SYSTEM_TIME: -1,
    mav.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: -1,
}

# SET_POSITION_TARGET_LOCAL_NED type_mask: 1 = field ignored.
_IGNORE_XY = mav.POSITION_TARGET_TYPEMASK_X_IGNORE | mav.POSITION_TARGET_TYPEMASK_Y_IGNORE
_IGNORE_ACC = (mav.POSITION_TARGET_TYPEMASK_AX_IGNORE | mav.POSITION_TARGET_TYPEMASK_AY_IGNORE
               | mav.POSITION_TARGET_TYPEMASK_AZ_IGNORE)
MASK_VXY_Z = _IGNORE_XY | _IGNORE_ACC          # vx, vy, vz, z, yaw, yaw_rate used
MASK_POS_YAW = (mav.POSITION_TARGET_TYPEMASK_VX_IGNORE | mav.POSITION_TARGET_TYPEMASK_VY_IGNORE
                | mav.POSITION_TARGET_TYPEMASK_VZ_IGNORE | _IGNORE_ACC
                | mav.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE)


@dataclass(frozen=True)
class Origin:
    """Geodetic origin of the vehicle's local NED frame (deg, deg, m AMSL)."""

    lat_deg: float
    lon_deg: float
    alt_m: float
    _frame: NedFrame = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_frame", NedFrame(self.lat_deg, self.lon_deg, self.alt_m))

    def to_ned(self, lat_deg: float, lon_deg: float, alt_m: float) -> tuple[float, float, float]:
        return self._frame.to_ned(lat_deg, lon_deg, alt_m)


@dataclass(frozen=True)
class Kinematics:
    """One airship's state from GLOBAL_POSITION_INT + ATTITUDE, in a given local NED frame."""

    t_boot_s: float                          # the vehicle's time_boot_ms / 1000 (its sim time)
    p_ned_m: tuple[float, float, float]
    v_ned_mps: tuple[float, float, float]
    psi_rad: float
    h_up_m: float
    r_radps: Optional[float] = None          # yaw rate (ATTITUDE.yawspeed), rad/s

    @property
    def u_mps(self) -> float:
        """Ground velocity along the heading (m/s): the forward speed the references command."""
        return self.v_ned_mps[0] * math.cos(self.psi_rad) + self.v_ned_mps[1] * math.sin(self.psi_rad)


class KinematicsDecoder:
    """Builds Kinematics from MAVLink position messages (own vehicle or a leader's frames)."""

    def __init__(self) -> None:
        self.gpi: Optional[object] = None
        self.att: Optional[object] = None

    def feed(self, msg) -> None:
        t = msg.get_type()
        if t == "GLOBAL_POSITION_INT":
            self.gpi = msg
        elif t == "ATTITUDE":
            self.att = msg

    def kinematics(self, origin: Origin) -> Optional[Kinematics]:
        g, a = self.gpi, self.att
        if g is None:
            return None
        p = origin.to_ned(g.lat * 1e-7, g.lon * 1e-7, g.alt * 1e-3)
        if a is not None:
            psi = float(a.yaw)
        elif g.hdg != 65535:
            psi = math.radians(g.hdg / 100.0)
        else:
            psi = math.atan2(g.vy, g.vx)
        v = (g.vx / 100.0, g.vy / 100.0, g.vz / 100.0)
        r = None if a is None else float(a.yawspeed)
        return Kinematics(g.time_boot_ms / 1000.0, p, v, (psi + math.pi) % (2 * math.pi) - math.pi, -p[2], r)


@dataclass
class MissionCache:
    """The vehicle's mission as downloaded with the mission protocol (MISSION_ITEM_INT), by seq,
    from `first_seq`: ArduPilot's home slot 0 is not downloaded, it is never flown (docs/mavlink.md,
    "ArduPilot numbering")."""

    count: Optional[int] = None
    items: dict[int, object] = field(default_factory=dict)
    requested_list_at: float = -math.inf
    next_request: int = 0
    first_seq: int = 0

    @property
    def complete(self) -> bool:
        return self.count is not None and len(self.items) == max(self.count - self.first_seq, 0)


@dataclass(frozen=True)
class SensedObstacle:
    """One OBSTACLE_DISTANCE sector: bearing relative to the heading (rad, clockwise), distance
    to the nearest surface (m) and the sector's half width (rad)."""

    bearing_rad: float
    distance_m: float
    half_width_rad: float


class _HeldSends:
    """pymavlink's writer while a lockstep tick's sends are held: frames collect here and go
    out together (`VehicleLink.send_held`)."""

    def __init__(self) -> None:
        self.frames: list[bytes] = []

    def write(self, buf) -> None:
        self.frames.append(bytes(buf))


class VehicleLink:
    """Companion-link MAVLink connection of the formation module to vehicle `sysid`."""

    def __init__(self, url: str, sysid: int, *, source_component: int = FORMATION_MODULE_COMPONENT_ID) -> None:
        self.sysid = sysid
        self.conn = mavlink2_connection(url, source_system=sysid, source_component=source_component,
                                        autoreconnect=True)
        self.conn.mav.robust_parsing = True
        self._datagrams = isinstance(self.conn, mavutil.mavudp)
        self.rx_dropped = 0
        """Frames refused on a datagram link (bad CRC or signature)."""
        self.own = KinematicsDecoder()
        self.airspeed_mps: Optional[float] = None
        self.wind_ne_mps: Optional[tuple[float, float]] = None
        """The vehicle's own wind estimate (WIND_COV wind_x, wind_y: m/s north/east)."""
        self.origin: Optional[Origin] = None
        self.home: Optional[Origin] = None
        self.heartbeat = None
        self.mission_current = None
        self.mission = MissionCache()
        self.mission_signature: Optional[tuple[int, int]] = None
        self.reached: list[int] = []
        self.obstacles: list[SensedObstacle] = []
        self.latest_frames: dict[str, bytes] = {}
        self._rx: list[bytes] = []   # datagrams received, not yet decoded
        self._last_hb_sent = -math.inf
        self._next_item_due = False
        self._asked_origin_at = -math.inf
        self._streams_pending = dict(COMPANION_STREAMS_US)
        self._streams_asked_at = -math.inf
        self.tick_request_ns: Optional[int] = None
        """ts1 (sim ns) of the newest TIMESYNC request from the vehicle not yet taken: the end of
        its telemetry of a lockstep tick (autopilot.vehicle_clock)."""

    # -- receiving -------------------------------------------------------------------------

    def receive(self) -> None:
        """Drain a datagram link's socket without decoding, keeping the newest position frame of
        each type from the vehicle for `take_position_frames`, found by its header: the module
        can pass its position on before it decodes anything. The frames go on as received (as a
        MAVLink router forwards them); CRC and signature are checked where they are decoded
        (`poll` here, the followers' decode_frames). Stream links are read by `poll` only."""
        if not self._datagrams:
            return
        for data in read_datagrams(self.conn):
            self._rx.append(data)
            for msgid, frame in split_frames(data):
                name = _POSITION_IDS.get(msgid)
                if name is not None and sender_of(frame)[0] == self.sysid:
                    self.latest_frames[name] = frame
                elif msgid == mav.MAVLINK_MSG_ID_TIMESYNC and sender_of(frame)[0] == self.sysid:
                    # Decoded here (CRC, signature): it ends the tick. Once per tick.
                    msg = decode_frame(self.conn.mav, frame)
                    if msg is not None and msg.tc1 == 0:
                        self.tick_request_ns = int(msg.ts1)

    def poll(self) -> int:
        """Read every queued message without blocking; returns how many were handled."""
        n = 0
        if self._datagrams:   # whole frames per datagram: decoded frame by frame (mavframes)
            self.receive()
            rx, self._rx = self._rx, []
            for data in rx:
                msgs, dropped = decode_frames(self.conn.mav, data)
                self.rx_dropped += dropped
                for msg in msgs:
                    if msg.get_srcSystem() == self.sysid:
                        n += 1
                        self._handle(msg)
            return n
        while True:
            msg = self.conn.recv_match(blocking=False)
            if msg is None:
                return n
            if msg.get_srcSystem() != self.sysid or msg.get_type() == "BAD_DATA":
                continue
            n += 1
            self._handle(msg)

    def _handle(self, msg) -> None:
        t = msg.get_type()
        if t in POSITION_MESSAGES:
            self.own.feed(msg)
            if not self._datagrams:   # (datagram links: taken by their headers in `receive`)
                self.latest_frames[t] = bytes(msg.get_msgbuf())
        elif t == "VFR_HUD":
            self.airspeed_mps = float(msg.airspeed)
        elif t == "WIND_COV":
            w = (float(msg.wind_x), float(msg.wind_y))
            self.wind_ne_mps = w if all(math.isfinite(v) and abs(v) < 100.0 for v in w) else None
        elif t == "HEARTBEAT" and msg.get_srcComponent() == FC_COMPONENT_ID:
            self.heartbeat = msg
        elif t == "GPS_GLOBAL_ORIGIN":
            self.origin = Origin(msg.latitude * 1e-7, msg.longitude * 1e-7, msg.altitude * 1e-3)
        elif t == "HOME_POSITION":
            self.home = Origin(msg.latitude * 1e-7, msg.longitude * 1e-7, msg.altitude * 1e-3)
        elif t == "COMMAND_ACK" and msg.command == mav.MAV_CMD_SET_MESSAGE_INTERVAL:
            pass
        elif t == "MESSAGE_INTERVAL":
            want = self._streams_pending.get(int(msg.message_id))
            if want is not None and int(msg.interval_us) == want:
                del self._streams_pending[int(msg.message_id)]
        elif t == "MISSION_CURRENT":
            self.mission_current = msg
            sig = (int(getattr(msg, "total", 0) or 0), int(getattr(msg, "mission_id", 0) or 0))
            if sig != self.mission_signature:
                self.mission_signature = sig
                self.mission = MissionCache()
        elif t == "MISSION_ITEM_REACHED":
            self.reached.append(int(msg.seq))
        elif t == "MISSION_COUNT" and msg.mission_type == mav.MAV_MISSION_TYPE_MISSION:
            self.mission.count = int(msg.count)
            self.mission.items.clear()
            self.mission.first_seq = self.mission.next_request = self.first_mission_seq
            self._next_item_due = True
        elif t == "MISSION_ITEM_INT" and msg.mission_type == mav.MAV_MISSION_TYPE_MISSION:
            if self.mission.count is not None and self.mission.first_seq <= msg.seq < self.mission.count:
                self.mission.items[int(msg.seq)] = msg
                self.mission.next_request = int(msg.seq) + 1
                self._next_item_due = True
        elif t == "OBSTACLE_DISTANCE":
            self.obstacles = _sectors(msg)

    def _request_next_item(self) -> None:
        m = self.mission
        if m.count is None:
            return
        if m.next_request < m.count:
            self.conn.mav.mission_request_int_send(self.sysid, FC_COMPONENT_ID, m.next_request,
                                                   mav.MAV_MISSION_TYPE_MISSION)
        else:
            self.conn.mav.mission_ack_send(self.sysid, FC_COMPONENT_ID, mav.MAV_MISSION_ACCEPTED,
                                           mav.MAV_MISSION_TYPE_MISSION)

    # -- housekeeping (wall-clock protocol timers) ------------------------------------------

    def service(self, want_mission: bool) -> None:
        """Heartbeat at 1 Hz, origin request, mission (re)download when needed. Wall time: these
        are protocol timers the vehicle judges in wall time, not control timers."""
        now = time.monotonic()
        if now - self._last_hb_sent >= 1.0:
            self.send_heartbeat()
        if self.origin is None and now - self._asked_origin_at > 1.0:
            self._asked_origin_at = now
            self.conn.mav.command_long_send(self.sysid, FC_COMPONENT_ID, mav.MAV_CMD_REQUEST_MESSAGE, 0,
                                            mav.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN, 0, 0, 0, 0, 0, 0)
        # Asked as soon as the first position arrives (a sim-time stream), not on the wall-clock
        # heartbeat: when the rates change must not depend on the machine's speed.
        if self._streams_pending and self.own.gpi is not None and now - self._streams_asked_at > 1.0:
            self._streams_asked_at = now
            for msgid, interval in list(self._streams_pending.items()):
                self.conn.mav.command_long_send(self.sysid, FC_COMPONENT_ID, mav.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                                msgid, interval, 0, 0, 0, 0, 0)
                self.conn.mav.command_long_send(self.sysid, FC_COMPONENT_ID, mav.MAV_CMD_GET_MESSAGE_INTERVAL, 0,
                                                msgid, 0, 0, 0, 0, 0, 0)
        m = self.mission
        if self._next_item_due:
            self._next_item_due = False
            self._request_next_item()
            m.requested_list_at = now
        # Asked once the vehicle's HEARTBEAT tells how it numbers its mission (first_mission_seq).
        if want_mission and self.heartbeat is not None and not m.complete and now - m.requested_list_at > 1.0:
            m.requested_list_at = now
            if m.count is None:
                self.conn.mav.mission_request_list_send(self.sysid, FC_COMPONENT_ID, mav.MAV_MISSION_TYPE_MISSION)
            else:
                self._request_next_item()

    # -- state --------------------------------------------------------------------------------

    @property
    def frame_origin(self) -> Optional[Origin]:
        return self.origin or self.home

    def kinematics(self) -> Optional[Kinematics]:
        o = self.frame_origin
        return None if o is None else self.own.kinematics(o)

    @property
    def first_mission_seq(self) -> int:
        """The first slot of the vehicle's mission it flies: 1 on ArduPilot (HEARTBEAT.autopilot
        3), which keeps home in slot 0 (docs/mavlink.md, "ArduPilot numbering"), else 0."""
        hb = self.heartbeat
        return 1 if hb is not None and hb.autopilot == mav.MAV_AUTOPILOT_ARDUPILOTMEGA else 0

    @property
    def armed(self) -> bool:
        hb = self.heartbeat
        return hb is not None and bool(hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)

    def take_position_frames(self) -> bytes:
        """The position messages received since the last call (newest of each type), as
        concatenated MAVLink 2 frames; empty when the vehicle said nothing new, so a dead vehicle
        is never republished as a live one."""
        out = b"".join(self.latest_frames[k] for k in POSITION_MESSAGES if k in self.latest_frames)
        self.latest_frames.clear()
        return out

    def take_reached(self) -> list[int]:
        out, self.reached = self.reached, []
        return out

    # -- sending ------------------------------------------------------------------------------

    def send_references(self, t_s: float, psi_rad: float, u_mps: float, h_up_m: float,
                        r_ff_radps: float, h_dot_ff_mps: float) -> None:
        """Heading/speed/altitude references as SET_POSITION_TARGET_LOCAL_NED: velocity
        u (cos psi, sin psi), altitude as z, yaw psi and yaw rate as feed-forward."""
        self.conn.mav.set_position_target_local_ned_send(
            int(t_s * 1000) & 0xFFFFFFFF, self.sysid, FC_COMPONENT_ID, mav.MAV_FRAME_LOCAL_NED, MASK_VXY_Z,
            0.0, 0.0, -h_up_m, u_mps * math.cos(psi_rad), u_mps * math.sin(psi_rad), -h_dot_ff_mps,
            0.0, 0.0, 0.0, psi_rad, r_ff_radps)

    def send_hold(self, t_s: float, p_ned_m: tuple[float, float, float], psi_rad: Optional[float]) -> None:
        """Hold position p_ned_m with heading psi_rad, or (None) with the heading the vehicle's
        station keeping chooses (into the wind)."""
        mask = MASK_POS_YAW if psi_rad is not None else MASK_POS_YAW | mav.POSITION_TARGET_TYPEMASK_YAW_IGNORE
        self.conn.mav.set_position_target_local_ned_send(
            int(t_s * 1000) & 0xFFFFFFFF, self.sysid, FC_COMPONENT_ID, mav.MAV_FRAME_LOCAL_NED, mask,
            p_ned_m[0], p_ned_m[1], p_ned_m[2], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
            0.0 if psi_rad is None else psi_rad, 0.0)

    def send_heartbeat(self) -> None:
        """HEARTBEAT as an onboard controller (the 1 Hz one of `service`, or a hello)."""
        self._last_hb_sent = time.monotonic()
        self.conn.mav.heartbeat_send(mav.MAV_TYPE_ONBOARD_CONTROLLER, mav.MAV_AUTOPILOT_INVALID, 0, 0,
                                     mav.MAV_STATE_ACTIVE)

    def heard(self) -> bool:
        """The link can reach the vehicle: a ``udpin`` end once a datagram came from it (pymavlink
        sends only to the clients it has heard), any other link at once."""
        return not (self._datagrams and self.conn.udp_server) or bool(self.conn.clients)

    def hold_sends(self) -> None:
        """Collect what is sent from now on until `send_held` (a datagram link's tick: one
        datagram instead of one per message, fewer system calls on both ends)."""
        if self._datagrams and not isinstance(self.conn.mav.file, _HeldSends):
            self.conn.mav.file = _HeldSends()

    def send_held(self) -> None:
        """Send what `hold_sends` collected, in order, in as few datagrams as fit (as the SITL
        sends: mavframes.datagrams), and send directly again."""
        held = self.conn.mav.file
        if not isinstance(held, _HeldSends):
            return
        self.conn.mav.file = self.conn
        for gram in datagrams(held.frames):
            self.conn.write(gram)

    def answer_tick(self, ts1_ns: int, t_s: float) -> None:
        """Answer the vehicle's TIMESYNC request ts1_ns (TIMESYNC tc1 = t_s in ns, never 0):
        everything of this tick is sent."""
        self.conn.mav.timesync_send(max(1, round(t_s * 1e9)), ts1_ns)

    def statustext(self, severity: int, text: str) -> None:
        self.conn.mav.statustext_send(severity, text.encode()[:50])

    def close(self) -> None:
        self.send_held()
        self.conn.close()


def _sectors(msg) -> list[SensedObstacle]:
    inc = float(msg.increment_f) if getattr(msg, "increment_f", 0.0) else float(msg.increment)
    if inc <= 0.0:
        return []
    out = []
    offset = float(getattr(msg, "angle_offset", 0.0) or 0.0)
    for i, d_cm in enumerate(msg.distances):
        if d_cm == 65535 or d_cm < msg.min_distance or d_cm > msg.max_distance:
            continue
        if d_cm == msg.max_distance + 1:
            continue
        out.append(SensedObstacle(math.radians(offset + i * inc), d_cm / 100.0, math.radians(inc) / 2.0))
    return out
