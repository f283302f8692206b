"""FlightController over the real airship physics, driven with fake time and fake links:
commands (and their bad inputs), flight modes, mission execution, params, setpoints,
failsafes, and the truth of the telemetry."""

from __future__ import annotations

import math
import os
import struct
from collections.abc import Callable
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")

import numpy as np
import pymap3d
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from airship_common.clock import ManualClock
from airship_common.mavlink_ids import MAV_CMD_FORMATION_SWITCH
from airship_sitl.airship import Airship
from airship_sitl.fc.commands import Reason
from airship_sitl.fc.core import FcConfig, FlightController
from airship_sitl.fc.geo import GeoPoint
from airship_sitl.fc.modes import FlightMode, Personality
from airship_sitl.fc.telemetry import euler_rates_from_body_rates

MODEL = Path(__file__).resolve().parents[2] / "configs" / "airships" / "as800.yaml"
ORIGIN = GeoPoint(47.4, 8.5, 500.0)
NAN = math.nan


class Vehicle:
    """A FlightController with a fake GCS on link "api" (sysid 245/190) and a ManualClock for
    both sim and protocol time."""

    def __init__(self, personality=Personality.PX4, start_h=0.0) -> None:
        self.clock = ManualClock()
        self.airship = Airship.from_model_file(MODEL, p0_ned_m=(0.0, 0.0, -start_h))
        self.fc = FlightController(self.airship, self.clock,
                                   FcConfig(sysid=3, origin=ORIGIN, personality=personality))
        self.client = mav.MAVLink(None, 245, 190)
        self.parser = mav.MAVLink(None, 0, 0)
        self.log: list = []   # (sim t, link, msg)

    def send(self, msg, link="api") -> None:
        self.fc.handle(self.parser.parse_char(msg.pack(self.client)), link)
        self._collect()

    def _collect(self) -> None:
        t = self.clock.now()
        self.log.extend((t, o.link, o.msg) for o in self.fc.drain())

    def run(self, seconds: float, step=0.1, until=None) -> None:
        end = self.clock.now() + seconds
        while self.clock.now() < end - 1e-9:
            self.clock.advance(step)
            self.fc.advance_to(self.clock.now())
            self._collect()
            if until is not None and until():
                return

    def cmd(self, command, *p, link="api"):
        p = list(p) + [NAN] * (7 - len(p))
        self.send(mav.MAVLink_command_long_message(3, 1, command, 0, *p), link)
        return self.last("COMMAND_ACK")

    def cmd_int(self, command, frame, p1, p2, p3, p4, x, y, z):
        self.send(mav.MAVLink_command_int_message(3, 1, frame, command, 0, 0, p1, p2, p3, p4, x, y, z))
        return self.last("COMMAND_ACK")

    def msgs(self, kind, link=None):
        return [m for _, ln, m in self.log if m.get_type() == kind and (link is None or ln in (link, None))]

    def last(self, kind):
        ms = self.msgs(kind)
        return ms[-1] if ms else None

    def texts(self):
        return [m.text for m in self.msgs("STATUSTEXT")]

    def takeoff(self, h=5.0) -> None:
        self.fc.params.set("MIS_TAKEOFF_ALT", h)
        assert self.cmd(400, 1).result == mav.MAV_RESULT_ACCEPTED
        assert self.cmd(22).result == mav.MAV_RESULT_ACCEPTED
        self.run(60, until=lambda: self.fc.mode is FlightMode.HOLD)
        assert self.fc.mode is FlightMode.HOLD


def test_heartbeat_identifies_an_airship_on_component_1() -> None:
    v = Vehicle()
    v.run(1.0)
    hb = v.last("HEARTBEAT")
    assert hb.type == mav.MAV_TYPE_AIRSHIP and hb.autopilot == mav.MAV_AUTOPILOT_PX4
    assert hb.custom_mode == 50593792 and not hb.base_mode & 128
    assert v.cmd(400, 1).result == mav.MAV_RESULT_ACCEPTED
    assert v.last("HEARTBEAT").base_mode & 128          # sent at once on arming
    ack = v.last("COMMAND_ACK")
    assert (ack.target_system, ack.target_component) == (245, 190)


@pytest.mark.parametrize("command, params, reason", [
    (400, (2,), Reason.OUT_OF_RANGE),                     # arm param1 must be 0/1
    (400, (math.inf,), Reason.NOT_FINITE),
    (22, (NAN,) * 6 + (math.inf,), Reason.NOT_FINITE),    # takeoff to infinity
    (176, (1, 9, 0), Reason.UNKNOWN_MODE),
    (176, (1, NAN, 0), Reason.NOT_FINITE),
    (178, (1, 100.0, -1), Reason.OUT_OF_RANGE),           # faster than u_max
    (511, (33, -5), Reason.OUT_OF_RANGE),                 # interval below -1
    (511, (12345, 1e5), Reason.UNKNOWN_MESSAGE),
    (512, (0.5,), Reason.OUT_OF_RANGE),                   # message id not an integer
    (512, (12345,), Reason.UNKNOWN_MESSAGE),
    (179, (0, 0, 0, 0, NAN, 8.5, 500), Reason.NOT_FINITE),  # set home, latitude NaN
    (179, (0, 0, 0, 0, 95.0, 8.5, 500), Reason.OUT_OF_RANGE),
    (300, (), Reason.NOT_ARMED),
])
def test_bad_commands_are_denied_with_reason(command, params, reason) -> None:
    v = Vehicle()
    ack = v.cmd(command, *params)
    assert ack.result == mav.MAV_RESULT_DENIED and ack.result_param2 == int(reason)
    assert any("denied" in t for t in v.texts())
    assert v.fc.counters["commands_denied"] == 1


def test_takeoff_before_arming_px4_as_qgroundcontrol_sends_it_ardupilot_refuses() -> None:
    # QGC's PX4 Takeoff action: NAV_TAKEOFF disarmed (p1 -1, p4-p6 NaN, p7 AMSL), then arm
    v = Vehicle()
    assert v.cmd(22, -1, 0, 0, NAN, NAN, NAN, ORIGIN.alt_m + 6.0).result == mav.MAV_RESULT_ACCEPTED
    assert v.fc.mode is FlightMode.TAKEOFF and not v.fc.armed
    v.run(5.0)
    assert v.fc.state.h_up_m == pytest.approx(0.0, abs=0.05)      # disarmed: thrusters off
    assert v.cmd(400, 1).result == mav.MAV_RESULT_ACCEPTED
    v.run(120.0, until=lambda: v.fc.mode is FlightMode.HOLD)
    assert v.fc.mode is FlightMode.HOLD and "takeoff complete" in v.texts()   # within NAV_ALT_RAD
    v.run(60.0)
    assert v.fc.state.h_up_m == pytest.approx(6.0, abs=1.0)                  # and holds 6 m
    # Disarmed during the takeoff (on the ground): the takeoff is over, the next arm holds
    w = Vehicle()
    assert w.cmd(400, 1).result == 0 and w.cmd(22, -1, 0, 0, NAN, NAN, NAN, ORIGIN.alt_m + 6.0).result == 0
    assert w.cmd(400, 0).result == 0
    assert w.fc.mode is FlightMode.HOLD
    assert w.cmd(400, 1).result == 0
    w.run(30.0)
    assert w.fc.state.h_up_m < 0.5 and "takeoff complete" not in w.texts()
    # A takeoff never descends: floating at 20 m, a takeoff to MIS_TAKEOFF_ALT (10 m) holds 20 m
    hi = Vehicle(start_h=20.0)
    assert hi.cmd(22, -1, 0, 0, NAN, NAN, NAN, NAN).result == 0
    assert "already higher than takeoff altitude" in hi.texts()
    assert hi.cmd(400, 1).result == 0
    hi.run(30.0)
    assert hi.fc.state.h_up_m == pytest.approx(20.0, abs=1.0)
    # Taken disarmed with NaN altitude: MIS_TAKEOFF_ALT as it is when armed decides
    late = Vehicle()
    assert late.cmd(22, -1, 0, 0, NAN, NAN, NAN, NAN).result == 0
    late.fc.params.set("MIS_TAKEOFF_ALT", 4.0)
    assert late.cmd(400, 1).result == 0
    late.run(120.0, until=lambda: late.fc.mode is FlightMode.HOLD)
    late.run(60.0)
    assert late.fc.state.h_up_m == pytest.approx(4.0, abs=1.0) and "takeoff to 4.0 m" in late.texts()
    a = Vehicle(Personality.ARDUPILOT)
    ack = a.cmd(22, 0, 0, 0, NAN, NAN, NAN, 6.0)
    assert ack.result == mav.MAV_RESULT_DENIED and ack.result_param2 == int(Reason.NOT_ARMED)
    assert a.fc.mode is not FlightMode.TAKEOFF


def test_unknown_command_is_unsupported_not_silent() -> None:
    v = Vehicle()
    assert v.cmd(31999).result == mav.MAV_RESULT_UNSUPPORTED


@pytest.mark.slow
def test_takeoff_hold_reposition_rtl_land() -> None:
    v = Vehicle()
    v.takeoff(5.0)
    assert v.fc.state.h_up_m == pytest.approx(5.0, abs=3.0)
    assert "takeoff complete" in v.texts()
    lat, lon, _ = pymap3d.ned2geodetic(25.0, 0.0, -6.0, ORIGIN.lat_deg, ORIGIN.lon_deg, ORIGIN.alt_m)
    bad = v.cmd_int(192, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, -1, 1, 0, NAN, int(lat * 1e7), int(lon * 1e7), math.inf)
    assert bad.result == mav.MAV_RESULT_DENIED
    ok = v.cmd_int(192, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, -1, 1, 0, NAN, int(lat * 1e7), int(lon * 1e7), 6.0)
    assert ok.result == mav.MAV_RESULT_ACCEPTED
    acc = v.fc.params["NAV_ACC_RAD"]                  # as close as an airship reliably holds
    v.run(60, until=lambda: np.hypot(*(v.fc.state.p_ned_m[:2] - [25.0, 0.0])) < acc)
    assert np.hypot(*(v.fc.state.p_ned_m[:2] - [25.0, 0.0])) < acc
    assert v.fc.state.p_ned_m[0] > 8.0                # it did move towards the target
    v.fc.params.set("RTL_RETURN_ALT", 6.0)
    assert v.cmd(20).result == mav.MAV_RESULT_ACCEPTED
    v.run(200, until=lambda: not v.fc.armed)
    assert not v.fc.armed and "RTL: home reached, landing" in v.texts()
    assert np.hypot(*v.fc.state.p_ned_m[:2]) < 2 * v.fc.params["NAV_ACC_RAD"]  # drag-only braking
    assert v.last("HEARTBEAT").base_mode & 128 == 0
    v.run(2)
    assert v.last("EXTENDED_SYS_STATE").landed_state == mav.MAV_LANDED_STATE_ON_GROUND


def test_disarm_in_air_needs_force() -> None:
    v = Vehicle(start_h=20.0)
    v.cmd(400, 1)
    ack = v.cmd(400, 0)
    assert ack.result == mav.MAV_RESULT_DENIED and ack.result_param2 == Reason.WRONG_STATE
    assert v.cmd(400, 0, 21196).result == mav.MAV_RESULT_ACCEPTED and not v.fc.armed


def _upload(v: Vehicle, items) -> None:
    v.send(mav.MAVLink_mission_count_message(3, 1, len(items), 0))
    for it in items:
        v.send(it)
    assert v.last("MISSION_ACK").type == mav.MAV_MISSION_ACCEPTED


def _wp(seq, n, e, h, cmd=16, p1=0.0, frame=mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
    lat, lon, _ = pymap3d.ned2geodetic(n, e, 0.0, ORIGIN.lat_deg, ORIGIN.lon_deg, ORIGIN.alt_m)
    return mav.MAVLink_mission_item_int_message(3, 1, seq, frame, cmd, 0, 1, p1, 0, 0, NAN,
                                                int(lat * 1e7), int(lon * 1e7), h, 0)


def test_mission_runs_to_completion_with_formation_switch() -> None:
    v = Vehicle(start_h=8.0)
    _upload(v, [_wp(0, 20, 0, 8), _wp(1, 0, 0, 0, cmd=MAV_CMD_FORMATION_SWITCH, p1=2.0,
                                           frame=mav.MAV_FRAME_MISSION), _wp(2, 40, 0, 8)])
    assert v.cmd(400, 1).result == 0
    assert v.cmd(176, 129, 4, 4).result == 0           # MAVSDK start_mission()
    v.run(120, until=lambda: v.fc.sequencer.state == mav.MISSION_STATE_COMPLETE)
    assert [m.seq for m in v.msgs("MISSION_ITEM_REACHED")] == [0, 1, 2]
    assert "formation switch 2" in v.texts() and "mission complete" in v.texts()
    mc = v.last("MISSION_CURRENT")
    assert mc.mission_state == mav.MISSION_STATE_COMPLETE and mc.seq == 2 and mc.total == 3
    assert abs(v.fc.state.p_ned_m[0] - 40.0) < v.fc.params["NAV_ACC_RAD"] + 0.5


def test_mission_mode_without_mission_is_denied() -> None:
    v = Vehicle()
    ack = v.cmd(176, 1, 4, 4)
    assert ack.result == mav.MAV_RESULT_DENIED and ack.result_param2 == Reason.NO_MISSION


def test_ardupilot_personality_treats_seq0_as_home() -> None:
    v = Vehicle(Personality.ARDUPILOT, start_h=8.0)
    _upload(v, [_wp(0, 0, 0, 500.0, frame=mav.MAV_FRAME_GLOBAL), _wp(1, 15, 0, 8), _wp(2, 30, 0, 8)])
    mc = v.last("MISSION_CURRENT")
    assert (mc.seq, mc.total) == (1, 2)                # home neither current nor counted (ArduPilot)
    v.send(mav.MAVLink_mission_set_current_message(3, 1, 2))
    v.send(mav.MAVLink_mission_set_current_message(3, 1, 0))   # 0 (home): back to the first item
    assert v.last("MISSION_CURRENT").seq == 1 and v.fc.sequencer.current == 1
    v.cmd(400, 1)
    assert v.cmd(176, 1, 5).result == 0                # Blimp AUTO
    assert v.last("HEARTBEAT").custom_mode == 5
    v.run(160, until=lambda: v.fc.sequencer.state == mav.MISSION_STATE_COMPLETE)
    assert [m.seq for m in v.msgs("MISSION_ITEM_REACHED")] == [1, 2]
    mc = v.last("MISSION_CURRENT")
    assert (mc.seq, mc.total, mc.mission_state) == (2, 2, mav.MISSION_STATE_COMPLETE)


def test_params_protocol_encoding_and_errors() -> None:
    v = Vehicle()
    v.send(mav.MAVLink_param_request_list_message(3, 1))
    values = v.msgs("PARAM_VALUE")
    assert len(values) == len(v.fc.params) and {m.param_count for m in values} == {len(v.fc.params)}
    assert sorted(m.param_index for m in values) == list(range(len(v.fc.params)))
    wire = struct.unpack("<f", struct.pack("<i", 2))[0]
    v.send(mav.MAVLink_param_set_message(3, 1, b"NAV_DLL_ACT", wire, mav.MAV_PARAM_TYPE_INT32))
    echo = v.last("PARAM_VALUE")
    assert echo.param_id == "NAV_DLL_ACT" and echo.param_value == wire and v.fc.params["NAV_DLL_ACT"] == 2
    v.send(mav.MAVLink_param_request_read_message(3, 1, b"NO_SUCH", -1))
    err = v.last("PARAM_ERROR")
    assert err.error == mav.MAV_PARAM_ERROR_DOES_NOT_EXIST
    v.send(mav.MAVLink_param_set_message(3, 1, b"MIS_TAKEOFF_ALT", math.nan, mav.MAV_PARAM_TYPE_REAL32))
    assert v.last("PARAM_ERROR").error == mav.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE
    assert v.fc.params["MIS_TAKEOFF_ALT"] == 10.0


def test_request_message_and_message_interval() -> None:
    v = Vehicle()
    assert v.cmd(512, 148).result == 0
    av = v.last("AUTOPILOT_VERSION")
    assert av.capabilities & mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    assert av.capabilities & mav.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    assert av.uid != 0
    for command, p1 in ((512, 300), (519, 1)):   # PROTOCOL_VERSION, asked both ways
        v.log.clear()
        assert v.cmd(command, p1).result == 0
        pv = v.last("PROTOCOL_VERSION")
        assert (pv.version, pv.min_version, pv.max_version) == (200, 100, 200)
    assert v.cmd(512, mav.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN).result == 0
    go = v.last("GPS_GLOBAL_ORIGIN")
    assert (go.latitude, go.longitude, go.altitude) == (474000000, 85000000, 500000)
    for name in ("HOME_POSITION", "SYS_STATUS", "GLOBAL_POSITION_INT", "BATTERY_STATUS", "SYSTEM_TIME",
                 "EXTENDED_SYS_STATE", "ATTITUDE_QUATERNION", "GPS_RAW_INT", "VFR_HUD"):
        assert v.cmd(512, getattr(mav, f"MAVLINK_MSG_ID_{name}")).result == 0
        assert v.last(name) is not None
    v.log.clear()
    assert v.cmd(511, 33, 500_000, link="api").result == 0   # GLOBAL_POSITION_INT at 2 Hz on api
    assert v.cmd(511, 30, -1, link="api").result == 0        # ATTITUDE off on api
    v.log.clear()
    v.run(5.0)
    per_link = lambda link, kind: sum(1 for _, ln, m in v.log if ln == link and m.get_type() == kind)
    assert per_link("api", "GLOBAL_POSITION_INT") == pytest.approx(10, abs=1)
    assert per_link("gcs", "GLOBAL_POSITION_INT") == pytest.approx(25, abs=1)  # default SR_POS_HZ = 5
    assert per_link("api", "ATTITUDE") == 0 and per_link("gcs", "ATTITUDE") > 20
    v.send(mav.MAVLink_request_data_stream_message(3, 1, mav.MAV_DATA_STREAM_ALL, 2, 1), link="gcs")
    v.log.clear()
    v.run(5.0)
    assert per_link("gcs", "ATTITUDE") == pytest.approx(10, abs=1)


def test_timesync_request_is_answered_on_its_link_and_a_reply_is_not() -> None:
    """MAVSDK and MAVROS send TIMESYNC requests (tc1 = 0); the answer carries our clock in tc1
    and their ts1 back (it used to raise inside the handler: pymavlink's TIMESYNC has no target
    fields)."""
    v = Vehicle()
    v.run(2.5)
    v.log.clear()
    v.send(mav.MAVLink_timesync_message(0, 123_456_789), link="gcs")
    answers = v.msgs("TIMESYNC")
    assert [(ln, m.ts1) for _, ln, m in v.log if m.get_type() == "TIMESYNC"] == [("gcs", 123_456_789)]
    assert answers[0].tc1 == pytest.approx(2.5e9, abs=1e6)
    v.log.clear()
    v.send(mav.MAVLink_timesync_message(2_000_000_000, 123_456_789), link="gcs")
    assert v.msgs("TIMESYNC") == []
    assert v.fc.counters.get("handler_errors", 0) == 0


def test_a_stream_rate_parameter_set_over_mavlink_changes_the_stream_at_once() -> None:
    v = Vehicle()
    per_link = lambda link, kind: sum(1 for _, ln, m in v.log if ln == link and m.get_type() == kind)
    v.log.clear()
    v.run(5.0)
    assert per_link("gcs", "GLOBAL_POSITION_INT") == pytest.approx(25, abs=1)   # SR_POS_HZ = 5
    v.send(mav.MAVLink_param_set_message(3, 1, b"SR_POS_HZ", 10.0, mav.MAV_PARAM_TYPE_REAL32))
    v.log.clear()
    v.run(5.0)
    assert per_link("gcs", "GLOBAL_POSITION_INT") == pytest.approx(50, abs=1)
    v.send(mav.MAVLink_param_set_message(3, 1, b"SR_POS_HZ", 0.0, mav.MAV_PARAM_TYPE_REAL32))
    v.log.clear()
    v.run(2.0)
    assert per_link("gcs", "GLOBAL_POSITION_INT") == 0 and per_link("gcs", "ATTITUDE") > 5
    # A parameter that is no stream rate leaves the schedule alone.
    rebuilt = []
    v.fc.scheduler.invalidate = lambda: rebuilt.append(1)
    v.send(mav.MAVLink_param_set_message(3, 1, b"MIS_TAKEOFF_ALT", 12.0, mav.MAV_PARAM_TYPE_REAL32))
    assert rebuilt == []


def _batched_and_single(fly: Callable[[Vehicle], None], start_h: float, kinds: tuple[str, ...]):
    """`fly(v)` twice, with the tick's steps in one call and one at a time: per run (final
    state, battery mAh, the messages of `kinds` as (t, type, fields), `_step_batch` call sizes)."""
    runs = []
    for batched in (True, False):
        v = Vehicle(start_h=start_h)
        if not batched:
            v.fc._batchable = lambda: False
        calls: list[int] = []
        real = v.fc._step_batch
        v.fc._step_batch = lambda ends, real=real: (calls.append(len(ends)), real(ends))[1]
        fly(v)
        s = v.fc.state
        runs.append((np.concatenate([s.p_ned_m, s.v_ned_mps, s.q_ned_body, s.omega_body_radps]).tolist(),
                     v.fc._bat_mah,
                     [(t, m.get_type(), m.to_dict()) for t, _ln, m in v.log if m.get_type() in kinds],
                     calls))
    return runs


def test_offboard_steps_of_a_tick_in_one_call_fly_exactly_the_single_steps() -> None:
    """OFFBOARD in calm air takes a tick's physics steps in one compiled call (`_step_batch`):
    the state, the battery and the telemetry are those of one step at a time, bit for bit."""

    def fly(v: Vehicle) -> None:
        v.cmd(400, 1)
        for i in range(60):                                  # a turning, climbing setpoint at 10 Hz
            yaw = 0.02 * i
            v.send(mav.MAVLink_set_position_target_local_ned_message(
                0, 3, 1, mav.MAV_FRAME_LOCAL_NED, 0x09C7 & ~0x0400, 0, 0, -12.0 - 0.05 * i,
                2.0 * math.cos(yaw), 2.0 * math.sin(yaw), 0.0, 0, 0, 0, yaw, 0))
            if i == 1:
                assert v.cmd(176, 1, 6, 0).result == 0
            v.run(0.1)

    (x_b, bat_b, gpi_b, calls_b), (x_s, bat_s, gpi_s, calls_s) = _batched_and_single(
        fly, 10.0, ("GLOBAL_POSITION_INT",))
    assert calls_b and set(calls_b) == {5} and calls_s == []  # batched 5 steps per tick, or never
    assert x_b == x_s and bat_b == bat_s and gpi_b == gpi_s
    assert x_b[3] > 1.0                                     # it flew


def test_companion_steered_mission_steps_of_a_tick_in_one_call_fly_exactly_the_single_steps() -> None:
    """MISSION steered by the companion (the lead of a formation) takes a tick's steps in one
    compiled call too; the sequencer judges each step's position after it: the same items
    reached at the same steps (MISSION_ITEM_REACHED, MISSION_CURRENT, formation switch text, in
    order and tick), the same state, battery and telemetry as one step at a time."""
    companion = mav.MAVLink(None, 3, 191)
    mask = 0b0000_1101_1100_0011   # velocity + z + yaw + yaw rate

    def fly(v: Vehicle) -> None:
        _upload(v, [_wp(0, 15, 0, 8), _wp(1, 0, 0, 0, cmd=MAV_CMD_FORMATION_SWITCH, p1=2.0,
                                          frame=mav.MAV_FRAME_MISSION),
                    _wp(2, 30, 2, 8), _wp(3, 60, 0, 9)])
        assert v.cmd(400, 1).result == 0
        assert v.cmd(176, 129, 4, 4).result == 0
        for i in range(300):
            psi = 0.05 * math.sin(0.05 * i)
            sp = mav.MAVLink_set_position_target_local_ned_message(
                0, 3, 1, mav.MAV_FRAME_LOCAL_NED, mask, 0, 0, -8.0 - 0.003 * i,
                3.0 * math.cos(psi), 3.0 * math.sin(psi), 0.0, 0, 0, 0, psi, 0.0)
            v.fc.handle(v.parser.parse_char(sp.pack(companion)), "companion")
            v.run(0.1)

    (x_b, bat_b, seq_b, calls_b), (x_s, bat_s, seq_s, calls_s) = _batched_and_single(
        fly, 8.0, ("MISSION_ITEM_REACHED", "MISSION_CURRENT", "STATUSTEXT", "GLOBAL_POSITION_INT"))
    assert calls_b and set(calls_b) == {5} and calls_s == []
    assert [f["seq"] for _t, kind, f in seq_b if kind == "MISSION_ITEM_REACHED"] == [0, 1, 2, 3]
    assert x_b == x_s and bat_b == bat_s and seq_b == seq_s


def test_companion_steered_mission_with_a_landing_item_steps_one_step_at_a_time() -> None:
    """A landing item's judgement reads the live state (ground speed, landed), which one
    compiled call per tick would not show it: such a mission is not batched, and flies it."""
    companion = mav.MAVLink(None, 3, 191)
    mask = 0b0000_1101_1100_0011
    v = Vehicle(start_h=8.0)
    calls: list[int] = []
    real = v.fc._step_batch
    v.fc._step_batch = lambda ends: (calls.append(len(ends)), real(ends))[1]
    _upload(v, [_wp(0, 15, 0, 8), _wp(1, 30, 0, 0, cmd=mav.MAV_CMD_NAV_LAND)])
    assert v.cmd(400, 1).result == 0 and v.cmd(176, 129, 4, 4).result == 0
    for _ in range(100):
        sp = mav.MAVLink_set_position_target_local_ned_message(
            0, 3, 1, mav.MAV_FRAME_LOCAL_NED, mask, 0, 0, -8.0, 3.0, 0.0, 0.0, 0, 0, 0, 0.0, 0.0)
        v.fc.handle(v.parser.parse_char(sp.pack(companion)), "companion")
        v.run(0.1)
    assert v.fc.mode is FlightMode.MISSION and v.fc._companion_steers()
    assert [m.seq for m in v.msgs("MISSION_ITEM_REACHED")] == [0] and calls == []


def test_offboard_needs_stream_and_loss_fails_safe() -> None:
    v = Vehicle(start_h=10.0)
    v.cmd(400, 1)
    ack = v.cmd(176, 1, 6, 0)
    assert ack.result == mav.MAV_RESULT_DENIED and ack.result_param2 == Reason.NO_SETPOINT
    sp = lambda: mav.MAVLink_set_position_target_local_ned_message(
        0, 3, 1, mav.MAV_FRAME_LOCAL_NED, 0x09C7, 0, 0, 0, 2.0, 0.0, 0.0, 0, 0, 0, 0.0, 0)
    v.send(sp())
    assert v.cmd(176, 1, 6, 0).result == 0
    for _ in range(40):                                  # 20 Hz stream for 2 s
        v.send(sp())
        v.run(0.05, step=0.05)
    assert v.fc.mode is FlightMode.OFFBOARD and v.fc.state.v_ned_mps[0] > 0.5
    bad = mav.MAVLink_set_position_target_local_ned_message(
        0, 3, 1, mav.MAV_FRAME_LOCAL_NED, 0x09C7, 0, 0, 0, NAN, 0.0, 0.0, 0, 0, 0, 0.0, 0)
    v.send(bad)
    assert v.fc.counters["setpoints_rejected"] == 1 and any("setpoint rejected" in t for t in v.texts())
    v.run(1.5)                                           # stream stops: COM_OF_LOSS_T = 1 s
    assert v.fc.mode is FlightMode.HOLD and v.fc.failsafe
    assert any("failsafe: offboard setpoints lost" in t for t in v.texts())
    assert v.last("HEARTBEAT").system_status == mav.MAV_STATE_CRITICAL


def test_gcs_link_loss_triggers_configured_action() -> None:
    v = Vehicle(start_h=10.0)
    v.fc.params.set("NAV_DLL_ACT", 2)
    v.fc.params.set("COM_DL_LOSS_T", 3.0)
    v.cmd(400, 1)
    v.send(mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3), link="gcs")
    v.run(2.5)
    assert v.fc.mode is FlightMode.HOLD
    v.run(1.0)
    assert v.fc.mode is FlightMode.RTL and v.fc.counters["failsafe_gcs"] == 1
    assert any("GCS link lost" in t for t in v.texts())


def test_telemetry_velocity_and_rates_agree_with_position_and_attitude() -> None:
    v = Vehicle(start_h=10.0)
    v.cmd(400, 1)
    sp = lambda vx, vy: mav.MAVLink_set_position_target_local_ned_message(
        0, 3, 1, mav.MAV_FRAME_LOCAL_NED, 0x0DC7, 0, 0, 0, vx, vy, -0.5, 0, 0, 0, 0, 0)
    v.send(sp(3.0, 0.0))
    v.cmd(176, 1, 6, 0)
    for k in range(300):                                 # 30 s: accelerate north, then turn east
        v.send(sp(3.0, 0.0) if k < 100 else sp(0.5, 3.0))
        v.run(0.1)
    lpn = v.msgs("LOCAL_POSITION_NED", link="api")[-250:]
    t = np.array([m.time_boot_ms for m in lpn]) / 1000.0
    p = np.array([[m.x, m.y, m.z] for m in lpn])
    vel = np.array([[m.vx, m.vy, m.vz] for m in lpn])
    dp = (p[2:] - p[:-2]) / (t[2:] - t[:-2])[:, None]
    assert np.max(np.abs(dp - vel[1:-1])) < 0.05 + 0.02 * np.max(np.abs(vel))
    assert np.max(np.abs(vel[:, 1])) > 1.0                # the turn really happened
    gpi = v.msgs("GLOBAL_POSITION_INT", link="api")[-250:]
    tg = np.array([m.time_boot_ms for m in gpi]) / 1000.0
    ned = np.array([pymap3d.geodetic2ned(m.lat / 1e7, m.lon / 1e7, m.alt / 1000.0, *ORIGIN.__dict__.values())
                    for m in gpi])
    vg = np.array([[m.vx, m.vy, m.vz] for m in gpi]) / 100.0
    dg = (ned[2:] - ned[:-2]) / (tg[2:] - tg[:-2])[:, None]
    assert np.max(np.abs(dg - vg[1:-1])) < 0.1
    att = v.msgs("ATTITUDE", link="api")[-250:]
    ta = np.array([m.time_boot_ms for m in att]) / 1000.0
    rpy = np.unwrap(np.array([[m.roll, m.pitch, m.yaw] for m in att]), axis=0)
    rates = np.array([euler_rates_from_body_rates(np.array([m.roll, m.pitch, m.yaw]),
                                                  np.array([m.rollspeed, m.pitchspeed, m.yawspeed])) for m in att])
    dr = (rpy[2:] - rpy[:-2]) / (ta[2:] - ta[:-2])[:, None]
    assert np.max(np.abs(rates[:, 2])) > 0.03             # it turned
    assert np.max(np.abs(dr - rates[1:-1])) < 0.01 + 0.05 * np.max(np.abs(rates))


def test_obstacle_distance_sees_other_airships() -> None:
    v = Vehicle(start_h=10.0)
    v.fc.set_other_airships({3: (0.0, 0.0, -10.0), 4: (30.0, 0.0, -10.0)})  # own id ignored
    v.run(1.0)
    od = v.last("OBSTACLE_DISTANCE")
    assert od.distances[0] == 2500 and od.frame == mav.MAV_FRAME_BODY_FRD


def test_manual_control_drives_speed_and_heading() -> None:
    v = Vehicle(start_h=10.0)
    v.cmd(400, 1)
    assert v.cmd(176, 1, 1, 0).result == 0                       # PX4 MANUAL
    for _ in range(100):                                          # 10 s full forward, yaw right
        v.send(mav.MAVLink_manual_control_message(3, 1000, 0, 500, 500, 0))
        v.run(0.1)
    s = v.fc.state
    assert s.v_body_mps[0] > 1.0 and s.rpy_rad[2] > 0.2
    assert abs(s.h_up_m - 10.0) < 1.0                             # z = 500: hold altitude


def test_attitude_target_flies_heading_and_speed_in_offboard() -> None:
    v = Vehicle(start_h=10.0)
    v.cmd(400, 1)
    psi = 0.6
    q = [math.cos(psi / 2), 0.0, 0.0, math.sin(psi / 2)]
    att = lambda: mav.MAVLink_set_attitude_target_message(0, 3, 1, 0x07, q, 0, 0, 0, 0.5)
    v.send(att())
    assert v.cmd(176, 1, 6, 0).result == 0
    for _ in range(100):
        v.send(att())
        v.run(0.1)
    ref = v.fc.reference
    assert ref.psi_rad == pytest.approx(psi) and ref.u_mps == pytest.approx(2.0) and ref.h_up_m == pytest.approx(10.0, abs=0.01)
    assert v.fc.state.v_body_mps[0] > 1.0


def test_takeoff_altitude_semantics_per_personality() -> None:
    px4 = Vehicle()
    px4.cmd(400, 1)
    assert px4.cmd(22, *([NAN] * 6), ORIGIN.alt_m + 7.0).result == 0     # PX4: AMSL
    assert px4.fc._takeoff_target[2] == pytest.approx(-7.0, abs=0.01)
    ap = Vehicle(Personality.ARDUPILOT)
    ap.cmd(400, 1)
    assert ap.cmd(22, 0, 0, 0, 0, 0, 0, 7.0).result == 0                 # ArduPilot: relative
    assert ap.fc._takeoff_target[2] == pytest.approx(-7.0, abs=0.01)
    low = Vehicle()
    low.cmd(400, 1)
    ack = low.cmd(22, *([NAN] * 6), 15.0)                                 # 15 m AMSL: below home
    assert ack.result == mav.MAV_RESULT_DENIED and ack.result_param2 == Reason.OUT_OF_RANGE


def test_set_home_moves_home_and_rtl_target() -> None:
    v = Vehicle(start_h=10.0)
    lat, lon, _ = pymap3d.ned2geodetic(100.0, 50.0, 0.0, ORIGIN.lat_deg, ORIGIN.lon_deg, ORIGIN.alt_m)
    assert v.cmd(179, 0, 0, 0, 0, lat, lon, ORIGIN.alt_m).result == 0
    hp = v.last("HOME_POSITION")
    assert hp.x == pytest.approx(100.0, abs=0.5) and hp.y == pytest.approx(50.0, abs=0.5)  # float32 lat/lon
    v.cmd(400, 1)
    v.cmd(20)
    v.run(0.2)
    assert v.fc.reference.chi_rad == pytest.approx(math.atan2(50.0, 100.0), abs=0.01)


def test_companion_setpoints_steer_mission_mode_while_the_vehicle_sequences() -> None:
    """A formation module streaming on the companion link steers the lead in MISSION; the
    vehicle still sequences the mission; when the stream stops it flies its own guidance."""
    v = Vehicle(start_h=8.0)
    _upload(v, [_wp(0, 200, 0, 8), _wp(1, 400, 0, 8)])
    assert v.cmd(400, 1).result == 0
    assert v.cmd(176, 129, 4, 4).result == 0
    companion = mav.MAVLink(None, 3, 191)
    mask = 0b0000_1101_1100_0011   # x, y, accelerations ignored: velocity + z + yaw + yaw rate
    psi = math.radians(30.0)

    def stream(seconds: float) -> None:
        for _ in range(int(seconds / 0.1)):
            sp = mav.MAVLink_set_position_target_local_ned_message(
                0, 3, 1, mav.MAV_FRAME_LOCAL_NED, mask, 0, 0, -8.0,
                2.0 * math.cos(psi), 2.0 * math.sin(psi), 0.0, 0, 0, 0, psi, 0.0)
            v.fc.handle(v.parser.parse_char(sp.pack(companion)), "companion")
            v.run(0.1)

    stream(3.0)
    ref = v.fc.reference
    assert ref.psi_rad == pytest.approx(psi) and ref.u_mps == pytest.approx(2.0)
    v.run(3.0)   # stream gone: COM_OF_LOSS_T later the vehicle's own waypoint guidance is back

    def own_guidance() -> bool:
        ref = v.fc.reference   # toward the waypoint due north, not the companion's 30 deg
        return getattr(ref, "psi_rad", None) is None or abs(ref.psi_rad) < math.radians(10.0)

    assert own_guidance() and v.fc.mode is FlightMode.MISSION
    v.fc.params.set("ASH_MIS_COMP", 0)
    stream(1.0)
    assert own_guidance()


def test_formation_module_statustext_is_forwarded_to_ground_links() -> None:
    v = Vehicle()
    module = mav.MAVLink(None, 3, 191)
    st = mav.MAVLink_statustext_message(mav.MAV_SEVERITY_WARNING, b"leader 1 lost: holding position", 0, 0)
    v.fc.handle(v.parser.parse_char(st.pack(module)), "companion")
    v._collect()
    forwarded = [(ln, m.text) for _, ln, m in v.log if m.get_type() == "STATUSTEXT"]
    assert ("gcs", "leader 1 lost: holding position") in forwarded
    assert ("api", "leader 1 lost: holding position") in forwarded
    assert all(ln != "companion" for ln, _ in forwarded)


def test_guided_mission_item_current_2_repositions() -> None:
    v = Vehicle(Personality.ARDUPILOT, start_h=10.0)
    lat, lon, _ = pymap3d.ned2geodetic(80.0, 0.0, 0.0, ORIGIN.lat_deg, ORIGIN.lon_deg, ORIGIN.alt_m)
    item = lambda z: mav.MAVLink_mission_item_int_message(
        3, 1, 0, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 16, 2, 1, 0, 0, 0, 0, int(lat * 1e7), int(lon * 1e7), z, 0)
    v.send(item(12.0))
    assert v.last("MISSION_ACK").type == mav.MAV_MISSION_DENIED             # disarmed
    v.cmd(400, 1)
    v.send(item(12.0))
    assert v.last("MISSION_ACK").type == mav.MAV_MISSION_ACCEPTED
    assert v.fc.mode is FlightMode.HOLD and v.fc._hold_target[0] == pytest.approx(80.0, abs=0.01)
    assert v.fc._hold_target[2] == pytest.approx(-12.0, abs=0.01)
    assert v.fc.mission.mission == []                                        # not a mission upload


def test_indoor_blimp_flies_a_short_mission_with_scaled_defaults() -> None:
    indoor = MODEL.parent / "indoor_blimp.yaml"
    clock = ManualClock()
    airship = Airship.from_model_file(indoor, p0_ned_m=(0.0, 0.0, -1.5))
    fc = FlightController(airship, clock, FcConfig(sysid=3, origin=ORIGIN, accept_radius_m=0.5))
    assert fc.params["NAV_ACC_RAD"] == pytest.approx(1.0) and fc.params["MPC_XY_CRUISE"] == pytest.approx(1.2)
    v = Vehicle.__new__(Vehicle)
    v.clock, v.airship, v.fc = clock, airship, fc
    v.client, v.parser, v.log = mav.MAVLink(None, 245, 190), mav.MAVLink(None, 0, 0), []
    _upload(v, [_wp(0, 4.0, 0.0, 1.5), _wp(1, 4.0, 3.0, 2.0)])
    v.cmd(400, 1)
    v.cmd(176, 129, 4, 4)
    v.run(120, until=lambda: fc.sequencer.state == mav.MISSION_STATE_COMPLETE)
    assert [m.seq for m in v.msgs("MISSION_ITEM_REACHED")] == [0, 1]
    assert math.hypot(fc.state.p_ned_m[0] - 4.0, fc.state.p_ned_m[1] - 3.0) < 1.5 * fc.params["NAV_ACC_RAD"]
