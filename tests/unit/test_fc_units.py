"""Modes, parameter encoding/persistence, obstacle sensor and setpoint parsing of the FC."""

from __future__ import annotations

import math
import os
import struct

os.environ.setdefault("MAVLINK20", "1")

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from airship_sitl.control.references import HeadingSpeedAltitude, PositionTarget, VelocityTarget
from airship_sitl.fc.modes import FlightMode, ModeCodec, Personality
from airship_sitl.fc.offboard import Bounds, SetpointRejected, VehicleNow, parse_attitude, parse_local_ned
from airship_sitl.fc.params import (
    INT32, REAL32, ParamError, ParamFile, ParamStore, decode_value, default_param_defs, encode_value)
from airship_sitl.fc.sensors import Cylinder, ObstacleSensor
from airship_sitl.vehicle_api import AirshipLimits

LIM = AirshipLimits(u_max_mps=4.0, u_min_mps=0.0, climb_max_mps=1.5, yaw_rate_max_radps=0.1,
                    T_side_max_n=30.0, T_stern_max_n=5.0)


def test_px4_custom_mode_matches_mavsdk_table() -> None:
    c = ModeCodec(Personality.PX4)
    assert c.autopilot == mav.MAV_AUTOPILOT_PX4
    assert c.custom_mode(FlightMode.HOLD) == 50593792
    assert c.custom_mode(FlightMode.MISSION) == 67371008
    assert c.custom_mode(FlightMode.OFFBOARD) == 393216
    assert c.custom_mode(FlightMode.RTL) == 84148224
    assert c.decode_do_set_mode(129, 4, 3) is FlightMode.HOLD       # MAVSDK hold()
    assert c.decode_do_set_mode(29, 4, 4) is FlightMode.MISSION     # pymavlink set_mode_px4
    assert c.decode_do_set_mode(1, 6, 0) is FlightMode.OFFBOARD
    assert c.decode_do_set_mode(1, 9, 0) is None                    # unknown main mode
    assert c.decode_do_set_mode(0, 4, 3) is None                    # custom mode flag missing
    assert c.decode_do_set_mode(1, math.nan, 0) is None


def test_ardupilot_uses_blimp_numbers() -> None:
    c = ModeCodec(Personality.ARDUPILOT)
    assert c.autopilot == mav.MAV_AUTOPILOT_ARDUPILOTMEGA
    assert c.custom_mode(FlightMode.HOLD) == 3 and c.custom_mode(FlightMode.MISSION) == 5
    assert c.decode_do_set_mode(1, 4, 0) is FlightMode.RTL
    assert c.decode_do_set_mode(1, 2, 0) is None                    # VELOCITY not offered
    base = c.base_mode(FlightMode.HOLD, armed=True)
    assert base & mav.MAV_MODE_FLAG_SAFETY_ARMED and base & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED


def test_param_wire_encoding_per_personality() -> None:
    assert encode_value(4242, INT32, bytewise=False) == 4242.0
    wire = encode_value(4242, INT32, bytewise=True)
    assert struct.unpack("<i", struct.pack("<f", wire))[0] == 4242
    assert decode_value(wire, INT32, True, INT32) == 4242
    assert decode_value(3.0, INT32, True, REAL32) == 3        # pymavlink's REAL32 default
    assert decode_value(3.0, INT32, False, REAL32) == 3       # MAVProxy/ArduPilot cast
    with pytest.raises(ParamError):
        decode_value(2.5, INT32, False, REAL32)
    assert decode_value(17.5, REAL32, True, REAL32) == 17.5


def test_param_store_validates_and_persists(tmp_path) -> None:
    f = ParamFile(tmp_path, 7)
    store = ParamStore(default_param_defs(u_max_mps=4.0, sysid=7), f.load(), on_change=f.save)
    store.set("MIS_TAKEOFF_ALT", 17.5)
    for bad in (math.nan, math.inf, -1.0, 1e9):
        with pytest.raises(ParamError):
            store.set("MIS_TAKEOFF_ALT", bad)
    with pytest.raises(ParamError) as e:
        store.set("NO_SUCH_PARAM", 1.0)
    assert e.value.code == mav.MAV_PARAM_ERROR_DOES_NOT_EXIST
    with pytest.raises(ParamError):
        store.set("MAV_SYS_ID", 3)                            # read-only
    assert store["MIS_TAKEOFF_ALT"] == 17.5
    again = ParamStore(default_param_defs(u_max_mps=4.0, sysid=7), ParamFile(tmp_path, 7).load())
    assert again["MIS_TAKEOFF_ALT"] == 17.5                   # a restarted SITL keeps it
    assert again["MAV_SYS_ID"] == 7
    (tmp_path / "airship-7" / "params.json").write_text('{"MIS_TAKEOFF_ALT": -5, "BOGUS": 1}')
    third = ParamStore(default_param_defs(u_max_mps=4.0, sysid=7), ParamFile(tmp_path, 7).load())
    assert third["MIS_TAKEOFF_ALT"] == 10.0 and set(third.ignored_saved) == {"MIS_TAKEOFF_ALT", "BOGUS"}


def test_obstacle_sensor_ranges_are_exact_ray_circle_hits() -> None:
    s = ObstacleSensor([Cylinder(20.0, 0.0, 5.0)], range_m=100.0)
    r = s.ranges_m((0.0, 0.0, -10.0), yaw_rad=0.0)
    assert r[0] == pytest.approx(15.0)                         # straight ahead: 20 - 5
    assert math.isinf(r[18])                                   # 90 deg right: nothing
    r_yawed = s.ranges_m((0.0, 0.0, -10.0), yaw_rad=math.pi / 2)  # nose east: obstacle on the left
    assert r_yawed[54] == pytest.approx(15.0)                  # sector 54 = 270 deg body
    s.set_other_airships({2: (0.0, 30.0, -10.0)})
    r2 = s.ranges_m((0.0, 0.0, -10.0), 0.0)
    assert r2[18] == pytest.approx(25.0)                       # other airship, radius 5, 30 m east
    s.set_other_airships({2: (0.0, 30.0, -200.0)})             # far below: not in the scan plane
    assert math.isinf(s.ranges_m((0.0, 0.0, -10.0), 0.0)[18])
    msg = s.message((0.0, 0.0, -10.0), 0.0, 0)
    assert msg.distances[0] == 1500 and msg.distances[18] == msg.max_distance + 1
    with pytest.raises(ValueError):
        Cylinder(0.0, 0.0, -1.0)


BOUNDS = Bounds(LIM, (0.0, 0.0, 0.0), 1000.0, 500.0)
NOW = VehicleNow((0.0, 0.0, -10.0), 0.0)


def _sp(mask, x=0.0, y=0.0, z=0.0, vx=0.0, vy=0.0, vz=0.0, yaw=0.0, yaw_rate=0.0, frame=mav.MAV_FRAME_LOCAL_NED):
    return mav.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, frame, mask, x, y, z, vx, vy, vz, 0.0, 0.0, 0.0, yaw, yaw_rate)


def test_setpoint_type_masks_map_to_references() -> None:
    ref, p, v = parse_local_ned(_sp(0x09C7, vx=2.0, vy=1.0, yaw=0.5), NOW, BOUNDS)   # MAVSDK velocity
    assert isinstance(ref, VelocityTarget) and ref.v_ned_mps == (2.0, 1.0, 0.0) and ref.yaw_rad == 0.5
    ref, p, v = parse_local_ned(_sp(0x09F8, x=10.0, y=20.0, z=-15.0), NOW, BOUNDS)   # MAVSDK position
    assert isinstance(ref, PositionTarget) and ref.p_ned_m == (10.0, 20.0, -15.0)
    mask = 0b011 | (0b100 << 3) | 0x1C0 | (1 << 10) | (1 << 11)                       # vx, vy, z
    ref, _, _ = parse_local_ned(_sp(mask, z=-12.0, vx=0.0, vy=3.0), NOW, BOUNDS)
    assert isinstance(ref, HeadingSpeedAltitude)
    assert ref.psi_rad == pytest.approx(math.pi / 2) and ref.u_mps == pytest.approx(3.0) and ref.h_up_m == 12.0
    ref, _, _ = parse_local_ned(_sp(0x09C7, vx=2.0, frame=mav.MAV_FRAME_BODY_NED), VehicleNow((0, 0, -10), math.pi / 2), BOUNDS)
    assert ref.v_ned_mps[0] == pytest.approx(0.0, abs=1e-9) and ref.v_ned_mps[1] == pytest.approx(2.0)


@pytest.mark.parametrize("kwargs, why", [
    (dict(mask=0x09C7, vx=math.nan), "not finite"),
    (dict(mask=0x09C7, vx=math.inf), "not finite"),
    (dict(mask=0x09C7, vx=40.0), "u_max"),
    (dict(mask=0x09C7, vz=9.0), "climb_max"),
    (dict(mask=0x09F8, x=1e7), "from home"),
    (dict(mask=0x09F8, z=-1e5), "altitude"),
    (dict(mask=0x09C7 & ~(1 << 11), yaw_rate=5.0), "yaw rate"),
    (dict(mask=0x0C3F), "acceleration"),
    (dict(mask=0x0E3F), "force"),
    (dict(mask=0x09FE), "not a supported"),
])
def test_bad_setpoints_are_refused_with_a_reason(kwargs, why) -> None:
    mask = kwargs.pop("mask")
    with pytest.raises(SetpointRejected, match=why):
        parse_local_ned(_sp(mask, **kwargs), NOW, BOUNDS)


def test_attitude_target_sets_heading_and_speed() -> None:
    psi = 0.7
    q = [math.cos(psi / 2), 0.0, 0.0, math.sin(psi / 2)]
    m = mav.MAVLink_set_attitude_target_message(0, 1, 1, 0x07, q, 0.0, 0.0, 0.0, 0.5)
    ref = parse_attitude(m, NOW, BOUNDS, hold_h_up_m=10.0)
    assert ref.psi_rad == pytest.approx(psi) and ref.u_mps == pytest.approx(2.0) and ref.h_up_m == 10.0
    bad = mav.MAVLink_set_attitude_target_message(0, 1, 1, 0x07, q, 0.0, 0.0, 0.0, 1.5)
    with pytest.raises(SetpointRejected, match="thrust"):
        parse_attitude(bad, NOW, BOUNDS, 10.0)


def test_small_excess_over_a_limit_is_clamped_larger_is_refused() -> None:
    ref, _, _ = parse_local_ned(_sp(0x09C7, vx=4.15), NOW, BOUNDS)          # u_max 4.0, within 5 %
    assert ref.v_ned_mps[0] == pytest.approx(4.0)
    with pytest.raises(SetpointRejected, match="u_max"):
        parse_local_ned(_sp(0x09C7, vx=4.5), NOW, BOUNDS)
    formation = 0b011 | 0x1C0                                                # the formation module's mask
    ref, _, _ = parse_local_ned(_sp(formation, z=-20.0, vx=3.0, vy=0.0, vz=-0.2, yaw=0.1, yaw_rate=0.104),
                                NOW, BOUNDS)
    assert isinstance(ref, HeadingSpeedAltitude)
    assert (ref.psi_rad, ref.u_mps, ref.h_up_m) == (0.1, pytest.approx(3.0), 20.0)
    assert ref.r_ff_radps == pytest.approx(0.1) and ref.h_dot_ff_mps == pytest.approx(0.2)
