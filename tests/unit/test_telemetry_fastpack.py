"""Fast-packed telemetry: for every streamed message and a range of states (negative values,
saturated integer fields, payloads whose trailing zeros MAVLink 2 truncates, heading wrap), the
frame a link makes from a PackedMessage is byte for byte pymavlink's `msg.pack(mav)` of the same
message with the same sequence number, system and component id; signed links get pymavlink's
signed frame; the message reads like the pymavlink one."""

from __future__ import annotations

import copy
import math
import os
from itertools import product

os.environ.setdefault("MAVLINK20", "1")

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from airship_sitl.fc import telemetry as tm
from airship_sitl.fc.fastpack import PackedMessage, WireFormat
from airship_sitl.fc.geo import GeoPoint
from airship_sitl.fc.sensors import Cylinder, ObstacleSensor
from airship_sitl.links.tlog import TlogWriter
from airship_sitl.links.udp import MavlinkCodec
from airship_sitl.vehicle_api import ActuatorState, VehicleState

TWO_PI = 2.0 * math.pi
BIG = 1e9   # beyond every int16 / int32 field once scaled: saturates


def _state(t_s: float, p: tuple, v: tuple, rpy: tuple, w: tuple, airspeed: float) -> VehicleState:
    phi, theta, psi = rpy
    q = np.array([math.cos(psi / 2) * math.cos(theta / 2), math.sin(phi / 2), -math.sin(theta / 2), math.sin(psi / 2)])
    return VehicleState(
        t_s=t_s, p_ned_m=np.array(p, float), v_ned_mps=np.array(v, float), a_ned_mps2=np.zeros(3),
        q_ned_body=q / np.linalg.norm(q), rpy_rad=np.array(rpy, float), v_body_mps=np.array(v, float),
        omega_body_radps=np.array(w, float), wind_ned_mps=np.zeros(3), airspeed_mps=airspeed,
        actuators=ActuatorState(0.0, 0.0, 0.0, 0.0, False))


STATES = {
    "all zero": _state(0.0, (0, 0, 0), (0, 0, 0), (0, 0, 0), (0, 0, 0), 0.0),
    "cruise": _state(123.456, (812.3, -45.6, -150.0), (4.9, 0.3, -0.2), (0.02, -0.01, 1.2), (0.001, -0.002, 0.03), 5.1),
    "negative": _state(7.0, (-1e4, -2e4, 30.0), (-3.0, -4.0, 2.5), (-0.3, -0.2, -2.9), (-0.1, -0.2, -0.3), 0.4),
    "saturating": _state(4.3e6, (0, 0, -1e5), (BIG, -BIG, BIG), (0, 0, 0), (0, 0, 0), BIG),
    "heading just below 360": _state(1.0, (1, 2, -3), (0.05, -1e-9, 0), (0, 0, TWO_PI - 1e-7), (0, 0, 0), 0.05),
    "heading -pi": _state(1.0, (1, 2, -3), (-2.0, -1e-12, 0), (0, 0, -math.pi), (0, 0, 0), 2.0),
    "heading 359.5 deg": _state(1.0, (1, 2, -3), (1.0, -0.0087, 0), (0, 0, math.radians(359.5)), (0, 0, 0), 1.0),
}
GEOS = [GeoPoint(0.0, 0.0, 0.0), GeoPoint(47.397742, 8.545594, 488.2), GeoPoint(-89.9999999, -179.9999999, -412.0),
        GeoPoint(90.0, 180.0, 1e7)]   # 1e7 m: alt in mm saturates int32


def _frames() -> list[tm.TelemetryFrame]:
    out = []
    for (name, s), geo in product(STATES.items(), GEOS):
        zero = name == "all zero"
        out.append(tm.TelemetryFrame(
            state=s, geo=geo, home=GEOS[0] if zero else GEOS[1], home_ned=(0.0, 0.0, 0.0) if zero else (-3.5, 12.25, 0.5),
            origin=geo, armed=not zero, landed_state=0 if zero else mav.MAV_LANDED_STATE_IN_AIR,
            battery_v=0.0 if zero else 15.3, battery_a=0.0 if zero else 2.345, battery_mah=0.0 if zero else 1234.5,
            battery_pct=0 if zero else 87, mission_seq=0 if zero else 4, mission_total=0 if zero else 9,
            mission_state=0 if zero else mav.MISSION_STATE_ACTIVE, mission_mode=0 if zero else 1,
            target_ned=None if zero else (100.0, -50.0, -150.0), target_vel_ned=None if zero else (1.0, 0.0, 0.0),
            target_yaw_rad=None if zero else -1.0, thrust_fraction=-0.5 if zero else 1.7,
            unix_epoch_s=0.0 if zero else 1.7e9 + s.t_s,
            comm_errors={} if zero else {"rx_bad_crc": 70000, "rx_malformed": 3, "rx_signature": 0, "rx_unknown_msgid": 1}))
    # each target combination of POSITION_TARGET_LOCAL_NED (all None: not sent)
    f = out[len(GEOS) + 1]
    for tp, tv, ty in product((None, (0.0, 0.0, 0.0), (-1.5, 2.5, -3.5)), (None, (0.0, -0.0, 0.0), (3.0, -4.0, 0.5)),
                              (None, 0.0, math.pi)):
        out.append(tm.TelemetryFrame(**{**f.__dict__, "target_ned": tp, "target_vel_ned": tv, "target_yaw_rad": ty}))
    return out


FRAMES = _frames()
LINKS = [(0, 1, 1), (255, 3, 1), (17, 254, 190)]   # (seq, sysid, compid)


def _pymavlink(msgid: int, f: tm.TelemetryFrame):
    """The pymavlink message of the same values (the reference), or None."""
    m = tm.pack(msgid, f)
    return m.mavlink if isinstance(m, PackedMessage) else m


def _reference(msg, seq: int, sysid: int, compid: int) -> bytes:
    ref = mav.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    ref.seq = seq
    return bytes(msg.pack(ref))


@pytest.mark.parametrize("msgid", tm.STREAMED, ids=lambda i: mav.mavlink_map[i].msgname)
def test_every_streamed_message_frames_as_pymavlink_packs_it(msgid: int) -> None:
    built = 0
    for f in FRAMES:
        if msgid == tm.ID["OBSTACLE_DISTANCE"]:
            sensor = ObstacleSensor((Cylinder(40.0, -5.0, 6.0),), range_m=100.0, airship_radius_m=4.0)
            f = tm.TelemetryFrame(**{**f.__dict__, "obstacle": sensor.message(
                f.state.p_ned_m, float(f.state.rpy_rad[2]), f.time_usec)})
        fast = tm.pack(msgid, f)
        ref_msg = _pymavlink(msgid, f)
        if fast is None:
            assert ref_msg is None
            continue
        built += 1
        assert type(ref_msg) is mav.mavlink_map[msgid]
        for seq, sysid, compid in LINKS:
            codec = MavlinkCodec(sysid, compid)
            codec.mav.seq = seq
            assert codec.encode(fast) == _reference(ref_msg, seq, sysid, compid)
    no_target = sum(f.target_ned is None and f.target_vel_ned is None for f in FRAMES)
    assert built == len(FRAMES) - (no_target if msgid == tm.ID["POSITION_TARGET_LOCAL_NED"] else 0)


def test_the_states_reach_the_edge_cases() -> None:
    """The frames above do exercise truncation, saturation and heading wrap."""
    def packed(name):
        return [tm.pack(tm.ID[name], f) for f in FRAMES]

    ext = packed("EXTENDED_SYS_STATE")
    assert any(m.payload == b"\x00" for m in ext)                      # all-zero payload: 1 byte left
    full = mav.MAVLink_global_position_int_message.unpacker.size
    gpi = packed("GLOBAL_POSITION_INT")
    assert any(len(m.payload) < full for m in gpi)                     # hdg 0: trailing zeros cut
    assert {m.vx for m in gpi} | {m.vy for m in gpi} >= {32767, -32768}  # int16 saturation
    assert {m.alt for m in gpi} >= {2**31 - 1}                          # int32 saturation
    assert {m.hdg for m in gpi} >= {0, 35950}                           # 359.99999 deg wraps to 0
    assert min(m.hdg for m in gpi) >= 0 and max(m.hdg for m in gpi) < 36000
    assert any(m.cog == 0 for m in packed("GPS_RAW_INT"))
    assert {m.heading for m in packed("VFR_HUD")} >= {0, 180}
    assert {m.errors_comm for m in packed("SYS_STATUS")} >= {0, 65535}
    assert any(m is None for m in packed("POSITION_TARGET_LOCAL_NED"))


def test_a_signed_link_sends_pymavlink_signed_frames() -> None:
    key = bytes(range(32))
    codec = MavlinkCodec(3, signing_key=key, link_id=2)
    ref = mav.MAVLink(None, srcSystem=3, srcComponent=1)
    ref.signing.secret_key, ref.signing.sign_outgoing, ref.signing.link_id = key, True, 2
    for msgid in tm.FORMATS:
        m = tm.pack(msgid, FRAMES[len(GEOS) + 1])
        ref.seq, ref.signing.timestamp = codec.mav.seq, codec.mav.signing.timestamp
        want = bytes(_pymavlink(msgid, FRAMES[len(GEOS) + 1]).pack(ref))
        got = codec.encode(m, {})
        assert got == want and got[2] & mav.MAVLINK_IFLAG_SIGNED


def test_a_batch_tlogs_every_frame_as_encode_does(tmp_path) -> None:
    msgs = [tm.pack(i, FRAMES[len(GEOS) + 1]) for i in tm.FORMATS]
    one, many = MavlinkCodec(3, tlog=TlogWriter(tmp_path / "one.tlog")), MavlinkCodec(3, tlog=TlogWriter(tmp_path / "many.tlog"))
    frames = [one.encode(m, {}, 1.7e9) for m in msgs]
    assert many.encode_batch(msgs, {}, 1.7e9) == frames
    one.tlog.close()
    many.tlog.close()
    assert (tmp_path / "one.tlog").read_bytes() == (tmp_path / "many.tlog").read_bytes()
    assert many.tlog.frames == len(msgs) and many.mav.seq == len(msgs)


def test_a_packed_message_reads_like_its_pymavlink_message() -> None:
    f = FRAMES[len(GEOS) + 1]
    m = tm.pack(tm.ID["ATTITUDE_QUATERNION"], f)
    assert isinstance(m, PackedMessage)
    assert m.get_type() == "ATTITUDE_QUATERNION" and m.get_msgId() == tm.ID["ATTITUDE_QUATERNION"]
    assert m.q1 == float(f.state.q_ned_body[0]) and m.repr_offset_q == [1.0, 0.0, 0.0, 0.0]
    assert m.to_dict() == _pymavlink(tm.ID["ATTITUDE_QUATERNION"], f).to_dict()
    assert str(m) == str(_pymavlink(tm.ID["ATTITUDE_QUATERNION"], f))
    assert tm.mission_current(2, 5, 3, 1).to_dict() == mav.MAVLink_mission_current_message(2, 5, 3, 1).to_dict()


def test_a_packed_message_copies() -> None:
    m = tm.mission_current(2, 5, 3, 1)
    c = copy.copy(m)
    assert c.payload == m.payload and c.seq == 2


def test_char_fields_are_refused() -> None:
    with pytest.raises(ValueError):
        WireFormat(mav.MAVLink_statustext_message)
