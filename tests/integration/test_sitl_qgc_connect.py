"""QGroundControl's connect sequence, replayed over loopback UDP against the real airship-sitl
process (QGroundControl itself cannot run on this machine: no display, no package).

The requests and their order are those of QGC's InitialConnectStateMachine
(mavlink/qgroundcontrol src/Vehicle/InitialConnectStateMachine.cc) for a vehicle that is not ArduPilot: AUTOPILOT_VERSION,
PROTOCOL_VERSION, component information, standard modes, the parameter list, the mission. QGC
listens on the GCS port as system 255 / component 190 and waits for each answer with retries, so
every request must get its answer (or a refusal) at once: a request left unanswered costs the
user seconds per retry, and an unanswered PROTOCOL_VERSION makes QGC switch all its links to
MAVLink 1.
"""

from __future__ import annotations

import math
import os
import socket
import struct
import time

os.environ.setdefault("MAVLINK20", "1")

import pymap3d
from pymavlink.dialects.v20 import ardupilotmega as mav
from pymavlink.generator.mavcrc import x25crc

from airship_common.mavframes import V2_MAGIC, decode_frame, split_frames

QGC_SYSID, QGC_COMPID = 255, 190
NAN = math.nan
HOME = (47.397742, 8.545594, 488.0)  # as in conftest.py
PROTOCOL_VERSION_ID = 300
COMPONENT_METADATA_ID = 397
COMPONENT_INFORMATION_ID = 395
AVAILABLE_MODES_ID = 435


class Qgc:
    """The GCS end QGC has: a UDP socket on the vehicle's GCS port, replies to where the
    vehicle's datagrams come from; every frame received is kept raw and decoded."""

    def __init__(self, sitl) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", sitl.gcs_port))
        self.sock.settimeout(0.2)
        self.vehicle_addr = ("127.0.0.1", sitl.gcs_local)
        self.enc = mav.MAVLink(None, srcSystem=QGC_SYSID, srcComponent=QGC_COMPID)
        self.dec = mav.MAVLink(None)
        self.target = sitl.sysid

    def send(self, msg) -> None:
        self.sock.sendto(msg.pack(self.enc), self.vehicle_addr)

    def frames(self, wall_s: float):
        """(msgid, raw frame, decoded message or None) of what the vehicle sends within wall_s."""
        deadline = time.monotonic() + wall_s
        while time.monotonic() < deadline:
            try:
                data, _ = self.sock.recvfrom(65535)
            except socket.timeout:
                continue
            for msgid, frame in split_frames(data):
                yield msgid, frame, decode_frame(self.dec, frame)

    def request_message(self, msgid: int, p2: float = 0.0):
        self.send(mav.MAVLink_command_long_message(self.target, 1, mav.MAV_CMD_REQUEST_MESSAGE, 0,
                                                   float(msgid), p2, 0, 0, 0, 0, 0))

    def ack_of(self, command: int, wall_s: float = 2.0, keep=None):
        """The COMMAND_ACK for command (the frames before it go to keep(msgid, frame, msg))."""
        for msgid, frame, msg in self.frames(wall_s):
            if keep is not None:
                keep(msgid, frame, msg)
            if msg is not None and msg.get_type() == "COMMAND_ACK" and msg.command == command:
                return msg
        return None

    def close(self) -> None:
        self.sock.close()


def _protocol_version_payload(frame: bytes) -> tuple[int, int, int]:
    """(version, min_version, max_version) of a PROTOCOL_VERSION frame, after checking it is a
    MAVLink 2 frame with a valid CRC (CRC_EXTRA 217, from common.xml)."""
    assert frame[0] == V2_MAGIC
    plen = frame[1]
    crc = x25crc(frame[1:10 + plen])
    crc.accumulate([217])
    assert struct.unpack_from("<H", frame, 10 + plen)[0] == crc.crc
    payload = frame[10:10 + plen] + bytes(22 - plen)   # MAVLink 2 truncates trailing zeros
    return struct.unpack_from("<HHH", payload)


def test_qgroundcontrol_connect_sequence_is_answered_at_once(sitl_factory) -> None:
    s = sitl_factory(3, speedup=1.0)
    q = Qgc(s)
    try:
        hb = next(m for _i, _f, m in q.frames(10.0) if m is not None and m.get_type() == "HEARTBEAT")
        # QGC takes a vehicle from a non-GCS heartbeat of a nonzero sysid; PX4 firmware plugin
        assert hb.get_srcSystem() == 3 and hb.get_srcComponent() == 1
        assert hb.type == mav.MAV_TYPE_AIRSHIP and hb.autopilot == mav.MAV_AUTOPILOT_PX4
        q.send(mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3))

        # 1. AUTOPILOT_VERSION: the capabilities decide MAVLink 2, MISSION_INT, COMMAND_INT
        got: dict[int, list] = {}
        keep = lambda i, f, m: got.setdefault(i, []).append((f, m))
        q.request_message(mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
        t0 = time.monotonic()
        ack = q.ack_of(mav.MAV_CMD_REQUEST_MESSAGE, keep=keep)
        assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED
        assert time.monotonic() - t0 < 1.0
        av = got[mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION][0][1]
        need = (mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT
                | mav.MAV_PROTOCOL_CAPABILITY_COMMAND_INT)
        assert av.capabilities & need == need and av.uid != 0

        # 2. PROTOCOL_VERSION (MAVLink 2 only, not in pymavlink's dialect): without it QGC falls
        #    back to MAVLink 1 on every link
        got.clear()
        t0 = time.monotonic()
        q.request_message(PROTOCOL_VERSION_ID)
        ack = q.ack_of(mav.MAV_CMD_REQUEST_MESSAGE, keep=keep)
        assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED
        assert time.monotonic() - t0 < 1.0
        frames = [f for f, _m in got.get(PROTOCOL_VERSION_ID, [])]
        assert frames, "no PROTOCOL_VERSION"
        assert (frames[0][5], frames[0][6]) == (3, 1)          # from the autopilot component
        version, min_version, max_version = _protocol_version_payload(frames[0])
        assert max_version >= 200 and min_version <= 100 < version <= max_version
        # The deprecated command older QGC versions send gets the same answer
        got.clear()
        q.send(mav.MAVLink_command_long_message(3, 1, mav.MAV_CMD_REQUEST_PROTOCOL_VERSION, 0, 1, 0, 0, 0, 0, 0, 0))
        ack = q.ack_of(mav.MAV_CMD_REQUEST_PROTOCOL_VERSION, keep=keep)
        assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED and got.get(PROTOCOL_VERSION_ID)

        # 3-4. Component information and standard modes: not offered, refused at once (QGC goes on
        #      on the refusal; silence would cost it its retries)
        for msgid in (COMPONENT_METADATA_ID, COMPONENT_INFORMATION_ID, AVAILABLE_MODES_ID):
            t0 = time.monotonic()
            q.request_message(msgid)
            ack = q.ack_of(mav.MAV_CMD_REQUEST_MESSAGE)
            # DENIED with reason 8 (UNKNOWN_MESSAGE): final, not IN_PROGRESS or TEMPORARILY_REJECTED,
            # which would make QGC wait or retry
            assert ack is not None and (ack.result, ack.result_param2) == (mav.MAV_RESULT_DENIED, 8), msgid
            assert time.monotonic() - t0 < 1.0

        # 5. Parameters: every index once, one count
        q.send(mav.MAVLink_param_request_list_message(3, 1))
        values = {}
        for _i, _f, m in q.frames(3.0):
            if m is not None and m.get_type() == "PARAM_VALUE":
                values[m.param_index] = m
                if len(values) == m.param_count:
                    break
        counts = {m.param_count for m in values.values()}
        assert len(counts) == 1 and sorted(values) == list(range(counts.pop()))

        # 6. Mission: the count of the plan type asked for (none uploaded yet)
        q.send(mav.MAVLink_mission_request_list_message(3, 1, mav.MAV_MISSION_TYPE_MISSION))
        mc = next((m for _i, _f, m in q.frames(2.0) if m is not None and m.get_type() == "MISSION_COUNT"), None)
        assert mc is not None and mc.count == 0 and mc.mission_type == mav.MAV_MISSION_TYPE_MISSION
    finally:
        q.close()


def _px4_mode(main: int, sub: int) -> int:
    return (main << 16) | (sub << 24)


PX4_TAKEOFF, PX4_HOLD, PX4_RTL = _px4_mode(4, 2), _px4_mode(4, 3), _px4_mode(4, 5)


def test_qgroundcontrol_guided_actions_fly_the_vehicle(sitl_factory) -> None:
    """QGC's Fly View actions for a PX4 vehicle, as PX4FirmwarePlugin sends them: Takeoff
    (NAV_TAKEOFF disarmed, AMSL; arm once accepted), Change Altitude (DO_REPOSITION, lat/lon NaN),
    Go To Location (COMMAND_INT DO_REPOSITION, frame GLOBAL, AMSL), Pause (SET_MODE Hold), Return
    (SET_MODE RTL). Judged on what the vehicle reports: COMMAND_ACKs, the heartbeat's mode and
    armed bit, GLOBAL_POSITION_INT."""
    s = sitl_factory(3, speedup=20.0)
    q = Qgc(s)
    state: dict = {}

    def watch(wall_s: float, until=None):
        for _i, _f, m in q.frames(wall_s):
            if m is None or m.get_srcSystem() != 3:
                continue
            if m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1:
                state["mode"], state["armed"] = m.custom_mode, bool(m.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
            elif m.get_type() == "GLOBAL_POSITION_INT":
                state["gpi"] = m
            elif m.get_type() == "COMMAND_ACK":
                state.setdefault("acks", []).append((m.command, m.result))
            if until is not None and until():
                return True
        return False

    def command(cmd: int, *p, frame=None):
        state["acks"] = []
        p = list(p) + [0.0] * (7 - len(p))
        if frame is None:
            q.send(mav.MAVLink_command_long_message(3, 1, cmd, 0, *p))
        else:
            q.send(mav.MAVLink_command_int_message(3, 1, frame, cmd, 0, 0, *p[:4], int(p[4]), int(p[5]), p[6]))
        assert watch(3.0, lambda: any(c == cmd for c, _r in state.get("acks", [])))
        return next(r for c, r in state["acks"] if c == cmd)

    def set_mode(custom_mode: int) -> None:
        q.send(mav.MAVLink_set_mode_message(3, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, custom_mode))
        assert watch(3.0, lambda: state.get("mode") == custom_mode), state.get("mode")

    def h_rel() -> float:
        return state["gpi"].relative_alt / 1000.0

    try:
        assert watch(10.0, lambda: "gpi" in state and "mode" in state)
        home_amsl = HOME[2]
        # Takeoff: accepted disarmed, then armed by QGC, the vehicle climbs to 6 m and holds
        assert command(mav.MAV_CMD_NAV_TAKEOFF, -1, 0, 0, NAN, NAN, NAN, home_amsl + 6.0) == mav.MAV_RESULT_ACCEPTED
        assert watch(2.0, lambda: state.get("mode") == PX4_TAKEOFF) and not state["armed"]
        assert command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mav.MAV_RESULT_ACCEPTED
        assert watch(20.0, lambda: state.get("mode") == PX4_HOLD), "takeoff never completed"
        assert state["armed"]          # "takeoff complete" within NAV_ALT_RAD, then it holds 6 m
        assert watch(20.0, lambda: abs(h_rel() - 6.0) < 1.0), h_rel()
        # Change Altitude: +4 m at the current position
        assert command(mav.MAV_CMD_DO_REPOSITION, -1, mav.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, 0,
                       NAN, NAN, NAN, home_amsl + 10.0) == mav.MAV_RESULT_ACCEPTED
        assert watch(20.0, lambda: abs(h_rel() - 10.0) < 1.0), h_rel()
        # Go To Location: 40 m north of home, same altitude
        lat, lon, _ = pymap3d.ned2geodetic(40.0, 0.0, 0.0, *HOME)
        assert command(mav.MAV_CMD_DO_REPOSITION, -1, mav.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, 0, NAN,
                       lat * 1e7, lon * 1e7, home_amsl + 10.0, frame=mav.MAV_FRAME_GLOBAL) == mav.MAV_RESULT_ACCEPTED

        def north_m() -> float:
            g = state["gpi"]
            n, _e, _d = pymap3d.geodetic2ned(g.lat / 1e7, g.lon / 1e7, g.alt / 1000.0, *HOME)
            return n
        assert watch(30.0, lambda: north_m() > 30.0), north_m()
        assert state["mode"] == PX4_HOLD
        # Return, then Pause: modes as QGC sets them for PX4 (SET_MODE, no ack: the heartbeat says)
        set_mode(PX4_RTL)
        assert watch(30.0, lambda: north_m() < 25.0), north_m()   # heading home
        set_mode(PX4_HOLD)                                          # from RTL: a real change
        n_pause = north_m()
        # It holds where it was paused (drag alone brakes an AS800: it coasts on, then comes back)
        assert watch(20.0, lambda: abs(north_m() - n_pause) < 5.0 and state["gpi"].vx ** 2 + state["gpi"].vy ** 2 < 400)
        assert state["mode"] == PX4_HOLD and state["armed"]
    finally:
        q.close()


PX4_MISSION = _px4_mode(4, 4)


def test_qgroundcontrol_plan_upload_and_start_mission(sitl_factory) -> None:
    """A plan as QGC uploads it to a PX4 vehicle (MISSION_COUNT with QGC's opaque_id extension,
    MISSION_ITEM_INT in frame GLOBAL_RELATIVE_ALT, a Takeoff item first) and its Start Mission
    (SET_MODE Mission while disarmed, then arm, PX4FirmwarePlugin::startMission). Judged on
    MISSION_ACK, MISSION_ITEM_REACHED, MISSION_CURRENT and GLOBAL_POSITION_INT."""
    s = sitl_factory(3, speedup=20.0)
    q = Qgc(s)
    try:
        assert any(m is not None and m.get_type() == "HEARTBEAT" for _i, _f, m in q.frames(5.0))
        wps = [(mav.MAV_CMD_NAV_TAKEOFF, 0.0), (mav.MAV_CMD_NAV_WAYPOINT, 40.0), (mav.MAV_CMD_NAV_WAYPOINT, 80.0)]
        # MISSION_COUNT with opaque_id (uint32 extension of newer MAVLink, unknown to pymavlink
        # 2.4.50): QGC 4.4+ sends it; the vehicle must read the count regardless
        count = mav.MAVLink_mission_count_message(3, 1, len(wps), mav.MAV_MISSION_TYPE_MISSION)
        frame = bytearray(count.pack(q.enc))
        payload = struct.pack("<HBBBI", len(wps), 3, 1, 0, 0x0BADCAFE)
        frame = bytearray([0xFD, len(payload)]) + frame[2:10] + payload
        crc = x25crc(frame[1:])
        crc.accumulate([mav.MAVLink_mission_count_message.crc_extra])
        q.sock.sendto(bytes(frame) + struct.pack("<H", crc.crc), q.vehicle_addr)
        ack = None
        for _i, _f, m in q.frames(5.0):
            if m is None:
                continue
            if m.get_type() in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
                cmd, north = wps[m.seq]
                lat, lon, _ = pymap3d.ned2geodetic(north, 0.0, 0.0, *HOME)
                q.send(mav.MAVLink_mission_item_int_message(
                    3, 1, m.seq, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT, cmd, 0, 1, 0, 0, 0, NAN,
                    int(lat * 1e7), int(lon * 1e7), 8.0, mav.MAV_MISSION_TYPE_MISSION))
            elif m.get_type() == "MISSION_ACK":
                ack = m
                break
        assert ack is not None and ack.type == mav.MAV_MISSION_ACCEPTED
        # Start Mission: the mode first (disarmed), then arm
        q.send(mav.MAVLink_set_mode_message(3, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, PX4_MISSION))
        assert any(m is not None and m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1
                   and m.custom_mode == PX4_MISSION for _i, _f, m in q.frames(3.0))
        q.send(mav.MAVLink_command_long_message(3, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0))
        reached, complete, north = set(), False, 0.0
        for _i, _f, m in q.frames(40.0):
            if m is None or m.get_srcSystem() != 3:
                continue
            t = m.get_type()
            if t == "MISSION_ITEM_REACHED":
                reached.add(m.seq)
            elif t == "MISSION_CURRENT" and m.mission_state == mav.MISSION_STATE_COMPLETE:
                complete = True
            elif t == "GLOBAL_POSITION_INT":
                north = pymap3d.geodetic2ned(m.lat / 1e7, m.lon / 1e7, m.alt / 1000.0, *HOME)[0]
            if complete and reached >= {0, 1, 2}:
                break
        assert reached >= {0, 1, 2} and complete, (reached, complete, north)
        for _i, _f, m in q.frames(3.0):        # completed at the acceptance radius: it comes to rest at the last waypoint
            if m is not None and m.get_type() == "GLOBAL_POSITION_INT":
                north = pymap3d.geodetic2ned(m.lat / 1e7, m.lon / 1e7, m.alt / 1000.0, *HOME)[0]
        assert abs(north - 80.0) < 10.0, north
    finally:
        q.close()
