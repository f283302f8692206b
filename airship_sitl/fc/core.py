"""The flight controller: modes, commands, mission, parameters, setpoints, telemetry and failsafes
over one `SimulatedAirship`, with no sockets and no wall clock inside.

Two injected clocks:
- `clock` (sim time): physics steps, mission hold times, SYSTEM_TIME / time_boot_ms.
- `clock` also paces the telemetry streams and the offboard-loss timeout: a vehicle streams N
  messages per second of *its* time, so a lockstep swarm sees the same data at any speed-up (with
  streams in wall time, a formation module at 15x saw positions at 0.7 Hz of sim time and the
  formations fell apart), and the setpoint stream it judges is the one its formation module
  sends once per sim tick.
- `link_clock` (protocol time, wall time in real-time runs): HEARTBEAT at 1 Hz, mission-transfer
  retries and the GCS-loss timeout. These are judged against clients that live in wall time
  (mavlink_clients.md).

Use: `handle(msg, link)` for every decoded message, `advance_to(t_s)` to step physics up to sim
time t_s and run every timer due, `drain()` for the messages to send (each addressed to one link
by name, or to every link).

Failsafes (documented actions, PX4 numbering):
- Offboard loss: in OFFBOARD, no setpoint for COM_OF_LOSS_T s -> COM_OBL_RC_ACT
  (3 RTL, 4 land, anything else hold at the current position).
- GCS link loss: once a GCS HEARTBEAT (MAV_TYPE_GCS) has been seen, none for COM_DL_LOSS_T s
  while armed -> NAV_DLL_ACT (0 nothing, 1 hold, 2 RTL, 3 land). Re-armed when a GCS
  heartbeat is heard again.
Each trigger sends STATUSTEXT (severity CRITICAL) and HEARTBEAT.system_status = CRITICAL until
the next mode change requested by a client.
"""

from __future__ import annotations

import dataclasses
import math
import struct
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Mapping, Optional, Sequence

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mav

from airship_common.clock import Clock
from airship_sitl.control.references import (
    CourseSpeedAltitude,
    HeadingSpeedAltitude,
    Idle,
    PositionTarget,
    Reference,
    VelocityTarget,
)
from airship_sitl.fc import telemetry as tm
from airship_sitl.fc.commands import Command, CommandDispatcher, Denied, Reason, unset
from airship_sitl.fc.extra_messages import MAVLINK_MSG_ID_PROTOCOL_VERSION, MAVLink_protocol_version_message
from airship_sitl.fc.geo import GeoPoint, LocalFrame
from airship_sitl.fc.guidance import Goto
from airship_sitl.fc.home_slot import HomeSlot
from airship_sitl.fc.mission import (
    GLOBAL_FRAMES,
    MissionItem,
    MissionSequencer,
    MissionServer,
    SequencerContext,
    ValidationLimits,
)
from airship_sitl.fc.modes import FlightMode, ModeCodec, Personality
from airship_sitl.fc.offboard import (
    Bounds,
    SetpointRejected,
    VehicleNow,
    check_position,
    parse_attitude,
    parse_global_int,
    parse_local_ned,
)
from airship_sitl.fc.outbox import Outbox, Outgoing
from airship_sitl.fc.params import ParamDef, ParamError, ParamStore, decode_value, default_param_defs, encode_value
from airship_sitl.fc.sensors import Cylinder, ObstacleSensor
from airship_sitl.vehicle_api import SimulatedAirship, VehicleState

FLIGHT_SW_VERSION = (0 << 24) | (1 << 16) | (0 << 8) | 255   # 0.1.0 release
LANDED_H_M = 0.3        # within this height above home and ...
LANDED_VZ_MPS = 0.3     # ... slower than this vertically counts as on the ground
FORCE_MAGIC = 21196
_OBSTACLE_ID = tm.ID["OBSTACLE_DISTANCE"]


@dataclass(frozen=True)
class FcConfig:
    """Static configuration of one flight controller."""

    sysid: int
    origin: GeoPoint                        # local NED origin (scenario origin)
    home: Optional[GeoPoint] = None         # home / ground point (default: the origin)
    personality: Personality = Personality.PX4
    links: tuple[str, ...] = ("gcs", "api", "companion")
    uid: int = 0                            # AUTOPILOT_VERSION.uid (0: derived from sysid)
    unix_epoch0_s: float = 0.0              # SYSTEM_TIME.time_unix_usec = epoch0 + sim time
    obstacles: tuple[Cylinder, ...] = ()
    sensor_range_m: float = 100.0
    airship_radius_m: float = 5.0
    obstacle_sensor: bool = True
    accept_radius_m: float = 8.0            # the model's station-keeping radius (NAV_ACC_RAD default 2x)

    def __post_init__(self) -> None:
        if not 1 <= self.sysid <= 254:
            raise ValueError(f"sysid {self.sysid} outside 1..254")


def _not_flown(*_args: Any) -> None:
    """SequencerContext.goto while the companion steers: the sequencer's reference is unused."""
    return None


class FlightController:
    """One airship's flight controller. See the module docstring for the contract."""

    def __init__(
        self,
        airship: SimulatedAirship,
        clock: Clock,
        config: FcConfig,
        *,
        link_clock: Optional[Clock] = None,
        params: Optional[ParamStore] = None,
    ) -> None:
        self.airship = airship
        self.clock = clock
        self.link_clock = link_clock or clock
        self.cfg = config
        self.sysid = config.sysid
        self.codec = ModeCodec(config.personality)
        self.bytewise = config.personality is Personality.PX4
        self.frame = LocalFrame(config.origin)
        self.home = config.home or config.origin
        self.home_ned = self.frame.to_ned(self.home.lat_deg, self.home.lon_deg, self.home.alt_m)
        lim = airship.limits
        self.params = params or ParamStore(default_param_defs(
            u_max_mps=lim.u_max_mps, sysid=config.sysid, climb_max_mps=lim.climb_max_mps,
            accept_radius_m=config.accept_radius_m))
        self.outbox = Outbox()
        self.links = list(config.links)
        self.mode = FlightMode.HOLD
        self.armed = False
        self.failsafe = False
        self.counters: dict[str, int] = {
            "commands": 0, "commands_denied": 0, "commands_unsupported": 0,
            "setpoints": 0, "setpoints_rejected": 0, "params_rejected": 0,
            "failsafe_offboard": 0, "failsafe_gcs": 0, "ignored_other_target": 0,
        }
        self.comm_errors: dict[str, int] = {}
        """Frame-level receive errors of the links (set by the run loop): reported in SYS_STATUS."""
        self.last_denial = ""
        self.last_setpoint_rejection = ""
        self.dispatcher = CommandDispatcher(self)
        self.scheduler = tm.StreamScheduler(self.links, self._default_interval_s)
        rate_params = frozenset(tm.STREAM_RATE_PARAM.values())
        self.params.add_listener(lambda name, _v: self.scheduler.invalidate() if name in rate_params else None)
        # ArduPilot keeps home in mission slot 0 and flies from seq 1 (home_slot, docs/mavlink.md).
        home_slot = HomeSlot(lambda: self.home) if config.personality is Personality.ARDUPILOT else None
        self.sequencer = MissionSequencer(first_seq=home_slot.first_flown_seq if home_slot else 0)
        self._guidance = Goto(airship.limits.yaw_rate_max_radps)
        self.mission = MissionServer(
            self.outbox, self.link_clock.now, self._validation_limits, self._on_mission_commit,
            self._on_mission_set_current, home_slot=home_slot)
        self.sensor = ObstacleSensor(
            config.obstacles, range_m=config.sensor_range_m, airship_radius_m=config.airship_radius_m)
        # navigation state
        self._hold_target: Optional[tuple[float, float, float]] = None
        self._hold_yaw: Optional[float] = None
        self._speed_override: Optional[float] = None
        self._takeoff_target: Optional[tuple[float, float, float]] = None
        self._takeoff_param = math.nan   # NAV_TAKEOFF param7 of the takeoff in progress
        self._land_ne: Optional[tuple[float, float]] = None
        self._land_descending = False
        self._land_d = 0.0
        self._rtl_phase = 0
        self._reference: Reference = Idle()
        self._manual = (0.0, 0.0, 0.0)  # forward fraction, yaw-rate fraction, climb fraction
        self._manual_psi: Optional[float] = None
        self._manual_h: Optional[float] = None
        # offboard
        self._sp_ref: Optional[Reference] = None
        self._sp_t: float = -math.inf
        self._sp_link: Optional[str] = None
        self._sp_target_p: Optional[tuple] = None
        self._sp_target_v: Optional[tuple] = None
        self._att_h: Optional[float] = None
        # failsafes / links
        self._last_gcs_hb: Optional[float] = None
        self._gcs_loss_fired = False
        self._next_hb = -math.inf
        # battery
        self._bat_mah = 0.0
        self._bat_a = 0.0
        # telemetry frame cache
        self._geo_cache: tuple[float, GeoPoint] | None = None
        self._last_step_t = self.airship.state.t_s
        self._last_landed_state = -1

    # ------------------------------------------------------------------ public API
    def handle(self, m: Any, link: str) -> None:
        """Process one decoded message that arrived on `link`."""
        t = m.get_type()
        if t == "BAD_DATA" or t.startswith("UNKNOWN"):
            return
        if m.get_srcSystem() == self.sysid and m.get_srcComponent() == 1:
            return  # our own echo (e.g. a shared UDP port)
        tgt_sys = getattr(m, "target_system", None)
        if tgt_sys is not None and tgt_sys not in (0, self.sysid):
            self.counters["ignored_other_target"] += 1
            return
        tgt_comp = getattr(m, "target_component", None)
        if tgt_comp is not None and tgt_comp not in (0, 1) and t not in ("HEARTBEAT",):
            self.counters["ignored_other_target"] += 1
            return
        if t == "STATUSTEXT" and link == "companion" and m.get_srcSystem() == self.sysid:
            # What the onboard formation module says reaches the ground stations, as a MAVLink
            # router on the vehicle would forward it.
            text = m.text if isinstance(m.text, str) else bytes(m.text).decode("utf-8", "replace")
            for other in self.links:
                if other != "companion":
                    self.outbox.statustext(m.severity, text.rstrip("\x00"), other)
            return
        if t == "HEARTBEAT":
            if m.type == mav.MAV_TYPE_GCS:
                self._last_gcs_hb = self.link_clock.now()
                self._gcs_loss_fired = False
            return
        if t in ("COMMAND_LONG", "COMMAND_INT"):
            self._handle_command(Command.from_msg(m, link))
            return
        if t in ("MISSION_ITEM_INT", "MISSION_ITEM") and m.current == 2 and not self.mission.upload_in_progress:
            self._guided_item(m, link)
            return
        if self.mission.handle(m, link):
            return
        if t in ("PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET"):
            self._handle_param(m, link)
            return
        if t in ("SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT", "SET_ATTITUDE_TARGET"):
            self._handle_setpoint(m, link)
            return
        if t == "SET_MODE":
            self._handle_set_mode_msg(m, link)
            return
        if t == "REQUEST_DATA_STREAM":
            ids = tm.DATA_STREAM_GROUPS.get(m.req_stream_id, ())
            for i in ids:
                self.scheduler.set_rate_hz(link, i, m.req_message_rate if m.start_stop else 0)
            return
        if t == "MANUAL_CONTROL":
            self._manual = (
                max(-1.0, min(1.0, m.x / 1000.0)),
                max(-1.0, min(1.0, m.r / 1000.0)),
                max(-1.0, min(1.0, (m.z - 500) / 500.0)),
            )
            return
        if t == "FILE_TRANSFER_PROTOCOL":
            self._ftp_nak(m, link)
            return
        if t == "TIMESYNC":
            if m.tc1 == 0:
                now_ns = int(self.link_clock.now() * 1e9)
                self.outbox.send(link, mav.MAVLink_timesync_message(now_ns, m.ts1))
            return
        if t == "PING":
            if m.target_system == 0:
                self.outbox.send(link, mav.MAVLink_ping_message(m.time_usec, m.seq, m.get_srcSystem(), m.get_srcComponent()))
            return

    def advance_to(self, t_s: float) -> None:
        """Step physics in dt_s steps up to sim time t_s (the last step ends at or before t_s),
        then run every protocol timer due."""
        dt = self.airship.dt_s
        if self._batchable():
            # The step times up to t_s, accumulated as the airship accumulates its own.
            t, ends = self.airship.state.t_s, []
            while t + 0.5 * dt <= t_s:
                t += dt
                ends.append(t)
            if len(ends) > 1:
                self._step_batch(ends)
        while self.airship.state.t_s + 0.5 * dt <= t_s:
            self._step()
        self.service()

    def service(self) -> None:
        """Protocol timers only (heartbeat, streams, retries, failsafes); no physics step."""
        now = self.link_clock.now()
        self.mission.tick()
        self._check_failsafes(now)
        if now >= self._next_hb:
            self._send_heartbeat()
        ls = self.landed_state()
        if ls != self._last_landed_state:
            self._last_landed_state = ls
            self.outbox.send(None, mav.MAVLink_extended_sys_state_message(mav.MAV_VTOL_STATE_UNDEFINED, ls))
        t_sim = self.clock.now()
        dues = [(link, due) for link in self.links if (due := self.scheduler.due(link, t_sim))]
        if not dues:
            return
        # the obstacle sensor's ray cast only when its message goes out (2 Hz of 5)
        frame = self._telemetry_frame(obstacle=any(_OBSTACLE_ID in due for _, due in dues))
        built: dict[int, Any] = {}  # one message per stream and instant, whichever links it goes to
        for link, due in dues:
            for msgid in due:
                if msgid not in built:
                    built[msgid] = tm.pack(msgid, frame)
                msg = built[msgid]
                if msg is not None:
                    self.outbox.send(link, msg)

    def drain(self) -> list[Outgoing]:
        """Messages to send, in order."""
        return self.outbox.drain()

    def set_other_airships(
        self, positions: Mapping[int, Sequence[float]] | Callable[[], Mapping[int, Sequence[float]]]
    ) -> None:
        """Positions (airship id -> p_ned m, local frame) of the others, for the obstacle sensor;
        or a callable returning them, called only if the sensor looks before the next call."""
        if callable(positions):
            src = positions
            self.sensor.set_other_airships(lambda: {k: v for k, v in src().items() if k != self.sysid})
        else:
            self.sensor.set_other_airships({k: v for k, v in positions.items() if k != self.sysid})

    @property
    def state(self) -> VehicleState:
        return self.airship.state

    def position_geodetic(self) -> GeoPoint:
        """The vehicle's true position now (WGS-84; altitude AMSL, m)."""
        return self._geo(self.airship.state)

    @property
    def reference(self) -> Reference:
        """The reference the last physics step held."""
        return self._reference

    @property
    def landed(self) -> bool:
        s = self.airship.state
        return (self.home_ned[2] - s.p_ned_m[2]) <= LANDED_H_M and abs(s.v_ned_mps[2]) <= LANDED_VZ_MPS

    # ------------------------------------------------------------------ stepping
    def _step(self) -> None:
        s = self.airship.state
        ref = self._compute_reference(s)
        self._reference = ref
        new = self.airship.step(ref)
        dt = new.t_s - s.t_s
        self._battery(new, dt)
        self._after_step(new)
        if not self.armed:
            self._moor(new)

    def _batchable(self) -> bool:
        """The steps up to the next tick can be taken in one compiled call, in calm air without
        body disturbance, where the reference is the setpoint's at every step (setpoints arrive
        and failsafes are judged between calls): OFFBOARD on a setpoint, or MISSION steered by
        the companion's setpoints (`_companion_steers`, judged at the call: in lockstep the
        clock stands still inside a tick) with no landing item, whose per-step judgement reads
        the live state; the sequencer then judges each step's position after the call."""
        if not (self.armed and self.airship.batchable):
            return False
        if self.mode is FlightMode.OFFBOARD:
            return self._sp_ref is not None
        return (self.mode is FlightMode.MISSION and self._companion_steers()
                and not self.sequencer.lands)

    def _step_batch(self, ends: list[float]) -> None:
        """One `_step` per end time in `ends` (s) (see `_batchable`): one compiled call for the
        physics, then step by step the battery from each step's thrust and, in MISSION, the
        sequencer on each step's starting position and time, as `_compute_reference` ran it
        before that step (its reference is not flown: the companion steers)."""
        ref = self._sp_ref
        self._reference = ref
        s = self.airship.state
        t_prev, p_prev = s.t_s, self._p(s)
        # One context for the call (nothing in it changes inside a tick); the sequencer's own
        # guidance is not asked for: its reference would not be flown (pure, so nothing is lost).
        ctx = (dataclasses.replace(self._seq_ctx(), goto=_not_flown)
               if self.mode is FlightMode.MISSION else None)
        new, thrusts, p_after = self.airship.step_n(ref, len(ends))
        for t_end, thrust, p in zip(ends, thrusts, p_after):
            if ctx is not None:
                self.sequencer.update(p_prev, t_prev, ctx)
                self._mission_events()
            self._battery_draw(thrust, t_end - t_prev)
            t_prev, p_prev = t_end, p
        self._after_step(new)

    def _moor(self, s: VehicleState) -> None:
        """Disarmed on the ground the airship is moored: held at rest at ground level. (The physics
        has no ground contact; without this a disarmed airship would sink through or drift off.)"""
        if not self.landed and s.p_ned_m[2] <= self.home_ned[2]:
            return
        if s.p_ned_m[2] < self.home_ned[2] - LANDED_H_M:
            return
        if float(np.dot(s.v_ned_mps, s.v_ned_mps)) < 1e-8 and s.p_ned_m[2] <= self.home_ned[2]:
            return
        p = np.array([s.p_ned_m[0], s.p_ned_m[1], min(float(s.p_ned_m[2]), self.home_ned[2])])
        self.airship.reset(p, float(s.rpy_rad[2]))

    def _cruise(self) -> float:
        return self._speed_override or self.params["MPC_XY_CRUISE"]

    def _p(self, s: VehicleState) -> tuple[float, float, float]:
        return (float(s.p_ned_m[0]), float(s.p_ned_m[1]), float(s.p_ned_m[2]))

    def _compute_reference(self, s: VehicleState) -> Reference:
        if not self.armed:
            return Idle()
        mode = self.mode
        if mode is FlightMode.HOLD:
            if self._hold_target is None:
                self._hold_target = self._p(s)
            return self._goto(self._hold_target, self._cruise(), self._hold_yaw)
        if mode is FlightMode.TAKEOFF:
            assert self._takeoff_target is not None
            return PositionTarget(self._takeoff_target, None, None)
        if mode is FlightMode.LAND:
            if self._land_ne is None:
                self._land_ne = (float(s.p_ned_m[0]), float(s.p_ned_m[1]))
                self._land_descending = False
                self._land_d = float(s.p_ned_m[2])
            ln, le = self._land_ne
            if not self._land_descending:
                # Stop over the landing point first, then descend (an airship coasts a long way).
                near = math.hypot(ln - s.p_ned_m[0], le - s.p_ned_m[1]) <= self.params["NAV_ACC_RAD"]
                if near and s.ground_speed_mps < 0.25 * self.airship.limits.u_max_mps:
                    self._land_descending = True
                else:
                    return self._goto((ln, le, self._land_d), self._cruise(), None)
            return PositionTarget((ln, le, self.home_ned[2]), None, self.params["MPC_LAND_SPEED"])
        if mode is FlightMode.RTL:
            hn = self.home_ned
            return self._goto((hn[0], hn[1], hn[2] - self.params["RTL_RETURN_ALT"]), self._cruise(), None)
        if mode is FlightMode.MISSION:
            ref = self.sequencer.update(self._p(s), s.t_s, self._seq_ctx())
            self._mission_events()
            if self._companion_steers():
                # Also once the mission is complete: the lead's dynamics stop it short of the
                # final target; the vehicle's own hold would let it coast past.
                return self._sp_ref  # type: ignore[return-value]
            if ref is not None:
                return ref
            if self._hold_target is None:
                self._hold_target = self._p(s)
            return PositionTarget(self._hold_target, None, self._cruise())
        if mode is FlightMode.OFFBOARD:
            if self._sp_ref is None:
                return PositionTarget(self._p(s), None, None)
            return self._sp_ref
        if mode is FlightMode.MANUAL:
            fwd, yaw_f, climb_f = self._manual
            lim = self.airship.limits
            dt = self.airship.dt_s
            if self._manual_psi is None:
                self._manual_psi = float(s.rpy_rad[2])
                self._manual_h = s.h_up_m
            r = yaw_f * lim.yaw_rate_max_radps
            hdot = climb_f * lim.climb_max_mps
            self._manual_psi = _wrap(self._manual_psi + r * dt)
            self._manual_h = (self._manual_h or 0.0) + hdot * dt
            u = fwd * (lim.u_max_mps if fwd >= 0 else -lim.u_min_mps)
            u = max(lim.u_min_mps, min(lim.u_max_mps, u))
            return HeadingSpeedAltitude(self._manual_psi, u, self._manual_h, r, 0.0, hdot)
        return Idle()

    def _after_step(self, s: VehicleState) -> None:
        if not self.armed:
            return
        if self.mode is FlightMode.TAKEOFF and self._takeoff_target is not None:
            if abs(s.p_ned_m[2] - self._takeoff_target[2]) <= self.params["NAV_ALT_RAD"]:
                self._hold_target = self._takeoff_target
                self._set_mode(FlightMode.HOLD, announce="takeoff complete")
        elif self.mode is FlightMode.LAND:
            if self._land_descending and self.landed:
                self._disarm("landed")
        elif self.mode is FlightMode.RTL:
            hn = self.home_ned
            d = math.hypot(s.p_ned_m[0] - hn[0], s.p_ned_m[1] - hn[1])
            dz = abs(s.p_ned_m[2] - (hn[2] - self.params["RTL_RETURN_ALT"]))
            if d <= self.params["NAV_ACC_RAD"] and dz <= self.params["NAV_ALT_RAD"]:
                if self.params["RTL_LAND"] >= 1:
                    self._land_ne = (hn[0], hn[1])
                    self._land_descending = False
                    self._land_d = float(s.p_ned_m[2])
                    self._set_mode(FlightMode.LAND, announce="RTL: home reached, landing")
                else:
                    self._hold_target = (hn[0], hn[1], hn[2] - self.params["RTL_RETURN_ALT"])
                    self._set_mode(FlightMode.HOLD, announce="RTL: home reached, holding")

    def _seq_ctx(self) -> SequencerContext:
        return SequencerContext(
            item_target_ned=self._item_target_ned,
            home_ned=self.home_ned,
            acc_rad_m=self.params["NAV_ACC_RAD"],
            alt_rad_m=self.params["NAV_ALT_RAD"],
            cruise_mps=self._cruise(),
            land_speed_mps=self.params["MPC_LAND_SPEED"],
            rtl_alt_m=self.params["RTL_RETURN_ALT"],
            landed=lambda: self.landed,
            goto=self._goto,
            min_acc_rad_m=2.0 * self.cfg.accept_radius_m,
            ground_speed_mps=lambda: self.airship.state.ground_speed_mps / max(0.25 * self.airship.limits.u_max_mps, 1e-6),
        )

    def _goto(self, target: tuple[float, float, float], speed: float, yaw: Optional[float],
              stop: bool = True, arrive_m: Optional[float] = None) -> Reference:
        """Guidance to `target` (p_ned m) at `speed` (m/s): the vehicle's own path following
        (fc/guidance.py), on the mission's leg in MISSION (from its previous waypoint, with a
        fly-by turn toward the next when it flies through), else on the leg from where the
        vehicle was when it set out for this target."""
        s = self.airship.state
        p = self._p(s)
        acc = self.params["NAV_ACC_RAD"] if arrive_m is None else arrive_m
        leg_from = next_ne = None
        if self.mode is FlightMode.MISSION:
            leg_from = self.sequencer.leg_from_ne
            if not stop:
                nxt = self.sequencer.next_position(self._seq_ctx(), p)
                next_ne = None if nxt is None else (nxt[0], nxt[1])
        return self._guidance.reference(p, s.ground_speed_mps, target, speed, yaw, stop, acc,
                                        leg_from, next_ne)

    def _item_target_ned(self, it: MissionItem, p_now: tuple[float, float, float]) -> tuple[float, float, float]:
        rel = GLOBAL_FRAMES.get(it.frame, True)
        alt_amsl = it.z + self.home.alt_m if rel else it.z
        if it.x == 0 and it.y == 0:
            n, e = p_now[0], p_now[1]
            _, _, d = self.frame.to_ned(self.frame.origin.lat_deg, self.frame.origin.lon_deg, alt_amsl)
            return (n, e, d)
        return self.frame.to_ned(it.x / 1e7, it.y / 1e7, alt_amsl)

    def _mission_events(self) -> None:
        evs, self.sequencer.events = self.sequencer.events, []
        for ev in evs:
            if ev.kind == "reached":
                self.outbox.send(None, mav.MAVLink_mission_item_reached_message(ev.seq))
            elif ev.kind == "formation":
                self.outbox.statustext(mav.MAV_SEVERITY_INFO, f"formation switch {int(ev.value)}")
            elif ev.kind == "complete":
                self.outbox.statustext(mav.MAV_SEVERITY_INFO, "mission complete")
                self._hold_target = None
                self._send_mission_current()
            elif ev.kind == "current":
                self._send_mission_current()
            elif ev.kind == "landed":
                self._disarm("landed")

    def _send_mission_current(self) -> None:
        """MISSION_CURRENT now, outside the streams (the mission's item or state changed)."""
        seq = self.sequencer
        self.outbox.send(None, tm.mission_current(seq.current, self._mission_total, seq.state, self._mission_mode))

    @property
    def _mission_total(self) -> int:
        """MISSION_CURRENT.total: the mission's items without ArduPilot's home slot (as ArduPilot
        sends it, GCS_MAVLINK::send_mission_current; PX4: all items)."""
        seq = self.sequencer
        return max(seq.total - seq.first_seq, 0)

    @property
    def _mission_mode(self) -> int:
        """MISSION_CURRENT.mission_mode: 1 while the vehicle flies its mission."""
        return 1 if self.mode is FlightMode.MISSION else 0

    def _battery(self, s: VehicleState, dt: float) -> None:
        a = s.actuators
        if self.armed:
            self._battery_draw(abs(a.T_port_n) + abs(a.T_stbd_n) + abs(a.T_stern_n), dt)
        else:
            self._bat_a = self.params["BAT_I_IDLE"]
            self._bat_mah += self._bat_a * max(dt, 0.0) / 3.6

    def _battery_draw(self, thrust_n: float, dt: float) -> None:
        """Armed: the current of total thrust `thrust_n` (N) drawn for `dt` (s)."""
        self._bat_a = self.params["BAT_I_IDLE"] + self.params["BAT_I_PER_N"] * thrust_n
        self._bat_mah += self._bat_a * max(dt, 0.0) / 3.6

    # ------------------------------------------------------------------ modes & operations
    def _set_mode(self, mode: FlightMode, announce: str = "") -> None:
        prev = self.mode
        self.mode = mode
        if mode is not FlightMode.MANUAL:
            self._manual_psi = None
        if prev is FlightMode.MISSION and mode is not FlightMode.MISSION:
            self.sequencer.pause()
            self._mission_events()
        if mode is FlightMode.MISSION and self.armed:
            self.sequencer.start()
            self._mission_events()
        if mode is not FlightMode.HOLD:
            self._hold_yaw = None
        if mode is not FlightMode.OFFBOARD:
            self._att_h = None
        if announce:
            self.outbox.statustext(mav.MAV_SEVERITY_INFO, announce)
        self._send_heartbeat()

    def _disarm(self, why: str) -> None:
        self.armed = False
        self._hold_target = None
        if self.mode is FlightMode.TAKEOFF:
            # A takeoff aborted by disarming is over: the next arm must not climb on its own.
            self._takeoff_target = None
            self._set_mode(FlightMode.HOLD)
        self.sequencer.pause()
        self._mission_events()
        self.outbox.statustext(mav.MAV_SEVERITY_INFO, f"disarmed: {why}")
        self._send_heartbeat()

    def _require_armed(self, what: str) -> None:
        if not self.armed:
            raise Denied(Reason.NOT_ARMED, f"{what}: arm first")

    def _companion_steers(self) -> bool:
        """MISSION mode with a formation module: the vehicle sequences the mission (acceptance
        radius, MISSION_CURRENT, MISSION_ITEM_REACHED) while fresh setpoints streamed on the
        companion link steer it (the lead's attractor dynamics: target and obstacle avoidance).
        ASH_MIS_COMP = 0, or no fresh companion stream: the vehicle's own waypoint guidance."""
        return (self.params["ASH_MIS_COMP"] >= 1 and self._sp_link == "companion" and self._fresh_setpoint())

    def _fresh_setpoint(self) -> bool:
        return self._sp_ref is not None and self.clock.now() - self._sp_t <= self.params["COM_OF_LOSS_T"]

    def _request_mode(self, mode: FlightMode) -> None:
        """A client asked for `mode`: check preconditions, then switch."""
        if mode is FlightMode.OFFBOARD and not self._fresh_setpoint():
            raise Denied(Reason.NO_SETPOINT, "offboard: no setpoint stream")
        if mode is FlightMode.MISSION and len(self.mission.mission) <= self.sequencer.first_seq:
            raise Denied(Reason.NO_MISSION, "mission: no mission uploaded")
        if mode in (FlightMode.LAND, FlightMode.RTL) or (mode is FlightMode.TAKEOFF and not self._takeoff_before_arming()):
            self._require_armed(mode.value.lower())
        if mode is FlightMode.TAKEOFF:
            self._start_takeoff(math.nan)
            return
        if mode is FlightMode.HOLD:
            self._hold_target = None
        if mode is FlightMode.LAND:
            self._land_ne = None
        self.failsafe = False
        if mode is not self.mode or mode is FlightMode.MISSION:
            self._set_mode(mode)

    def op_arm(self, arm: bool, force: bool) -> None:
        if arm:
            if self.armed:
                return
            if self.mode is FlightMode.TAKEOFF and self._takeoff_target is not None:
                # A takeoff taken disarmed starts from what holds now: where the airship has
                # drifted with the air, the home and MIS_TAKEOFF_ALT of now (a denial refuses the arm).
                self._start_takeoff(self._takeoff_param)
            self.armed = True
            self._hold_target = None
            if self.mode is FlightMode.MISSION:
                self.sequencer.start()
                self._mission_events()
            self.outbox.statustext(mav.MAV_SEVERITY_INFO, "armed")
            self._send_heartbeat()
            return
        if not self.armed:
            return
        if not (self.landed or force):
            raise Denied(Reason.WRONG_STATE, "disarm refused: airborne (land first, or force 21196)")
        self._disarm("by command")

    def op_set_mode_do_set_mode(self, p1: float, p2: float, p3: float) -> None:
        mode = self.codec.decode_do_set_mode(p1, p2, p3)
        if mode is None:
            raise Denied(Reason.UNKNOWN_MODE, f"unknown mode base={p1:g} custom={p2:g} sub={p3:g}")
        self._request_mode(mode)

    def _handle_set_mode_msg(self, m, link: str) -> None:
        mode = self.codec.decode_custom_mode(m.custom_mode) if m.base_mode & 1 else None
        try:
            if mode is None:
                raise Denied(Reason.UNKNOWN_MODE, f"unknown custom mode {m.custom_mode}")
            self._request_mode(mode)
        except Denied as d:
            self.outbox.statustext(mav.MAV_SEVERITY_WARNING, f"SET_MODE denied: {d.text}", link)

    def _alt_target_d(self, h_above_home: float) -> float:
        return self.home_ned[2] - h_above_home

    def _check_alt(self, h_above_home: float, what: str) -> None:
        if not math.isfinite(h_above_home):
            raise Denied(Reason.NOT_FINITE, f"{what}: altitude {h_above_home} not finite")
        if not -100.0 <= h_above_home <= self.params["ASH_MAX_ALT"]:
            raise Denied(Reason.OUT_OF_RANGE,
                         f"{what}: altitude {h_above_home:.1f} m above home outside [-100, {self.params['ASH_MAX_ALT']:g}]")

    def _start_takeoff(self, alt_param: float) -> None:
        if unset(alt_param):
            h = self.params["MIS_TAKEOFF_ALT"]
        elif self.cfg.personality is Personality.PX4:
            h = alt_param - self.home.alt_m   # PX4: NAV_TAKEOFF param7 is AMSL
        else:
            h = alt_param                      # ArduPilot: relative to home
        self._check_alt(h, "takeoff")
        if h <= 0:
            raise Denied(Reason.OUT_OF_RANGE, f"takeoff: altitude {h:.1f} m above home must be > 0")
        s = self.airship.state
        d = self._alt_target_d(h)
        if float(s.p_ned_m[2]) < d:
            # As PX4: a takeoff never descends (an airship may float above the takeoff altitude).
            d = float(s.p_ned_m[2])
            h = self.home_ned[2] - d
            self.outbox.statustext(mav.MAV_SEVERITY_INFO, "already higher than takeoff altitude")
        self._takeoff_target = (float(s.p_ned_m[0]), float(s.p_ned_m[1]), d)
        self._takeoff_param = alt_param
        self.failsafe = False
        self._set_mode(FlightMode.TAKEOFF, announce=f"takeoff to {h:.1f} m")

    def op_takeoff(self, alt_param: float) -> None:
        if not self._takeoff_before_arming():
            self._require_armed("takeoff")
        self._start_takeoff(alt_param)

    def _takeoff_before_arming(self) -> bool:
        """PX4 takes NAV_TAKEOFF (or the Takeoff mode) disarmed and climbs once armed: the order
        QGroundControl's Takeoff action uses (it arms only after the takeoff is accepted,
        PX4FirmwarePlugin::guidedModeTakeoff). ArduPilot refuses a takeoff before arming."""
        return self.cfg.personality is Personality.PX4

    def _latlon_ned(self, lat: float, lon: float, alt_amsl: float) -> tuple[float, float, float]:
        if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
            raise Denied(Reason.OUT_OF_RANGE, f"lat/lon {lat}/{lon} out of range")
        p = self.frame.to_ned(lat, lon, alt_amsl)
        try:
            check_position(p, self._bounds())
        except SetpointRejected as e:
            raise Denied(Reason.OUT_OF_RANGE, str(e)) from None
        return p

    def op_land(self, lat: float, lon: float) -> None:
        self._require_armed("land")
        if unset(lat) or unset(lon):
            self._land_ne = None
        else:
            s = self.airship.state
            n, e, _ = self._latlon_ned(lat, lon, self.home.alt_m + max(0.0, self.home_ned[2] - s.p_ned_m[2]))
            self._land_ne = (n, e)
            self._land_descending = False
            self._land_d = float(s.p_ned_m[2])
        self.failsafe = False
        self._set_mode(FlightMode.LAND, announce="landing")

    def op_rtl(self) -> None:
        self._require_armed("RTL")
        self.failsafe = False
        self._set_mode(FlightMode.RTL, announce="returning to launch")

    def op_hold_here(self) -> None:
        self._hold_target = None
        self.failsafe = False
        self._set_mode(FlightMode.HOLD)

    def op_reposition(self, speed: float, flags: float, yaw: float, lat: float, lon: float, alt: float,
                      frame: Optional[int]) -> None:
        self._require_armed("reposition")
        s = self.airship.state
        lim = self.airship.limits
        if not unset(speed) and speed != -1.0:
            if not 0.0 < speed <= lim.u_max_mps:
                raise Denied(Reason.OUT_OF_RANGE, f"reposition speed {speed:g} outside (0, {lim.u_max_mps:g}]")
        if not unset(flags) and not float(flags).is_integer():
            raise Denied(Reason.OUT_OF_RANGE, f"reposition flags {flags} not an integer")
        if frame is not None and frame not in GLOBAL_FRAMES:
            raise Denied(Reason.OUT_OF_RANGE, f"reposition frame {frame} unsupported")
        if unset(alt):
            alt_amsl = self.home.alt_m + (self.home_ned[2] - float(s.p_ned_m[2]))
        else:
            rel = GLOBAL_FRAMES.get(frame, False) if frame is not None else False
            alt_amsl = alt + self.home.alt_m if rel else alt
        self._check_alt(alt_amsl - self.home.alt_m, "reposition")
        if unset(lat) or unset(lon):
            _, _, d = self.frame.to_ned(self.frame.origin.lat_deg, self.frame.origin.lon_deg, alt_amsl)
            p = (float(s.p_ned_m[0]), float(s.p_ned_m[1]), d)
        else:
            p = self._latlon_ned(lat, lon, alt_amsl)
        if self.mode is not FlightMode.HOLD and not (int(flags) & 1 if not unset(flags) else False):
            raise Denied(Reason.WRONG_STATE, "reposition: not in HOLD and CHANGE_MODE flag not set")
        if not unset(speed) and speed > 0:
            self._speed_override = speed
        self._hold_target = p
        self.failsafe = False
        self._set_mode(FlightMode.HOLD)
        self._hold_yaw = None if unset(yaw) else _wrap(yaw)

    def _guided_item(self, m, link: str) -> None:
        """MISSION_ITEM(_INT) with current = 2: ArduPilot's "guided" goto (MAVProxy `guided` with
        guided_use_reposition off); flown as DO_REPOSITION with the change-mode flag."""
        it = MissionItem.from_msg(m)
        try:
            if it.frame not in GLOBAL_FRAMES:
                raise Denied(Reason.OUT_OF_RANGE, f"guided frame {it.frame} unsupported")
            lat, lon = (math.nan, math.nan) if it.x == 0 and it.y == 0 else (it.x / 1e7, it.y / 1e7)
            self.op_reposition(math.nan, 1.0, math.nan, lat, lon, it.z, it.frame)
            result = mav.MAV_MISSION_ACCEPTED
        except Denied as d:
            self.outbox.statustext(mav.MAV_SEVERITY_WARNING, f"guided denied: {d.text}", link)
            result = mav.MAV_MISSION_DENIED
        self.outbox.send(link, mav.MAVLink_mission_ack_message(
            m.get_srcSystem(), m.get_srcComponent(), result, getattr(m, "mission_type", 0)))

    def op_change_speed(self, speed: float) -> None:
        if unset(speed) or speed == -1.0:
            return
        if speed == -2.0:
            self._speed_override = None
            self.sequencer.speed_mps = None
            return
        lim = self.airship.limits
        if not 0.0 < speed <= lim.u_max_mps:
            raise Denied(Reason.OUT_OF_RANGE, f"speed {speed:g} m/s outside (0, {lim.u_max_mps:g}]")
        self._speed_override = speed
        self.sequencer.speed_mps = speed

    def op_mission_start(self, first: float) -> None:
        self._require_armed("mission start")
        if len(self.mission.mission) <= self.sequencer.first_seq:
            raise Denied(Reason.NO_MISSION, "mission start: no mission uploaded")
        if not unset(first) and first != 0:
            if not self.sequencer.set_current(int(first)) or not float(first).is_integer():
                raise Denied(Reason.OUT_OF_RANGE, f"mission start: no item {first:g}")
        self._request_mode(FlightMode.MISSION)

    def op_set_mission_current(self, seq: float) -> None:
        if not float(seq).is_integer() or not self._on_mission_set_current(int(seq)):
            raise Denied(Reason.OUT_OF_RANGE, f"no mission item {seq:g}")

    def op_set_home(self, use_current: bool, lat: float, lon: float, alt: float) -> None:
        if use_current:
            s = self.airship.state
            g = self._geo(s)
            self.home = GeoPoint(g.lat_deg, g.lon_deg, g.alt_m)
        else:
            for name, v in (("latitude", lat), ("longitude", lon), ("altitude", alt)):
                if not math.isfinite(v):
                    raise Denied(Reason.NOT_FINITE, f"set home: {name} {v} not finite")
            try:
                g = GeoPoint(lat, lon, alt)
            except ValueError as e:
                raise Denied(Reason.OUT_OF_RANGE, f"set home: {e}") from None
            p = self.frame.to_ned(lat, lon, alt)
            if math.hypot(p[0], p[1]) > self.params["ASH_MAX_DIST"]:
                raise Denied(Reason.OUT_OF_RANGE, "set home: farther than ASH_MAX_DIST from the origin")
            self.home = g
        self.home_ned = self.frame.to_ned(self.home.lat_deg, self.home.lon_deg, self.home.alt_m)
        self.outbox.send(None, tm.pack(tm.ID["HOME_POSITION"], self._telemetry_frame()))

    def _msgid(self, x: float) -> int:
        if not float(x).is_integer() or not 0 <= x < 2**24:
            raise Denied(Reason.OUT_OF_RANGE, f"message id {x:g} invalid")
        return int(x)

    def op_set_message_interval(self, link: str, msgid: float, interval_us: float) -> None:
        i = self._msgid(msgid)
        if i not in tm.STREAMED:
            raise Denied(Reason.UNKNOWN_MESSAGE, f"message {i} is not streamed by this vehicle")
        if interval_us < -1 or (0 < interval_us < 1000):
            raise Denied(Reason.OUT_OF_RANGE, f"interval {interval_us:g} us (allowed -1, 0, >= 1000)")
        self.scheduler.set_interval_us(link, i, interval_us)

    def op_get_message_interval(self, link: str, msgid: float) -> None:
        i = self._msgid(msgid)
        if i == mav.MAVLINK_MSG_ID_HEARTBEAT:
            us = 1_000_000
        elif i in tm.STREAMED:
            iv = self.scheduler.interval_s(link, i)
            us = -1 if not math.isfinite(iv) else int(iv * 1e6)
        else:
            us = 0
        self.outbox.send(link, mav.MAVLink_message_interval_message(i, us))

    def op_request_message(self, link: str, msgid: float, p2: float, target: tuple[int, int]) -> None:
        i = self._msgid(msgid)
        if i == mav.MAVLINK_MSG_ID_HEARTBEAT:
            self.outbox.send(link, self._heartbeat_msg())
            return
        if i == mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            self.outbox.send(link, self._autopilot_version())
            return
        if i == MAVLINK_MSG_ID_PROTOCOL_VERSION:
            self.outbox.send(link, MAVLink_protocol_version_message(200, 100, 200))
            return
        if i == mav.MAVLINK_MSG_ID_MESSAGE_INTERVAL:
            self.op_get_message_interval(link, p2 if math.isfinite(p2) else 0.0)
            return
        if i == mav.MAVLINK_MSG_ID_PARAM_VALUE:
            idx = int(p2) if math.isfinite(p2) and float(p2).is_integer() else -1
            d = self.params.by_index(idx)
            if d is None:
                raise Denied(Reason.OUT_OF_RANGE, f"no parameter index {p2:g}")
            self.outbox.send(link, self._param_value(d))
            return
        if i in tm.STREAMED or i in (tm.ID["HOME_POSITION"], tm.ID["MISSION_CURRENT"]):
            msg = tm.pack(i, self._telemetry_frame())
            if msg is None:
                raise Denied(Reason.WRONG_STATE, f"message {i} not available now")
            self.outbox.send(link, msg)
            return
        raise Denied(Reason.UNKNOWN_MESSAGE, f"message {i} is not sent by this vehicle")

    # ------------------------------------------------------------------ commands
    def _handle_command(self, cmd: Command) -> None:
        self.counters["commands"] += 1
        result, reason, text = self.dispatcher.dispatch(cmd)
        if result == mav.MAV_RESULT_UNSUPPORTED:
            self.counters["commands_unsupported"] += 1
        elif result != mav.MAV_RESULT_ACCEPTED:
            self.counters["commands_denied"] += 1
            self.last_denial = text
            self.outbox.statustext(mav.MAV_SEVERITY_WARNING, f"cmd {cmd.command} denied: {text}", cmd.link)
        self.outbox.send(cmd.link, mav.MAVLink_command_ack_message(
            cmd.command, result, 0, int(reason), cmd.src_sys, cmd.src_comp))

    # ------------------------------------------------------------------ params
    def _param_value(self, d: ParamDef):
        return mav.MAVLink_param_value_message(
            d.name.encode(), encode_value(self.params[d.name], d.ptype, self.bytewise), d.ptype,
            len(self.params), self.params.index_of(d.name))

    def _param_error(self, link: str, m, name: str, index: int, code: int, text: str) -> None:
        self.counters["params_rejected"] += 1
        self.outbox.send(link, mav.MAVLink_param_error_message(
            m.get_srcSystem(), m.get_srcComponent(), name.encode()[:16], index, code))
        self.outbox.statustext(mav.MAV_SEVERITY_WARNING, f"param: {text}", link)

    def _handle_param(self, m, link: str) -> None:
        t = m.get_type()
        if t == "PARAM_REQUEST_LIST":
            for d in self.params.defs:
                self.outbox.send(link, self._param_value(d))
            return
        name = _param_name(m.param_id)
        if t == "PARAM_REQUEST_READ":
            d = self.params.by_index(m.param_index) if m.param_index >= 0 else self.params.definition(name)
            if d is None:
                self._param_error(link, m, name, m.param_index, mav.MAV_PARAM_ERROR_DOES_NOT_EXIST,
                                  f"no parameter {name or m.param_index!r}")
                return
            self.outbox.send(link, self._param_value(d))
            return
        d = self.params.definition(name)
        try:
            if d is None:
                raise ParamError(mav.MAV_PARAM_ERROR_DOES_NOT_EXIST, f"unknown parameter {name!r}")
            value = decode_value(m.param_value, d.ptype, self.bytewise, m.param_type)
            self.params.set(name, value)
        except ParamError as e:
            self._param_error(link, m, name, -1, e.code, str(e))
            if d is not None:
                self.outbox.send(link, self._param_value(d))
            return
        self.outbox.send(None, self._param_value(d))

    # ------------------------------------------------------------------ setpoints
    def _bounds(self) -> Bounds:
        return Bounds(self.airship.limits, self.home_ned, self.params["ASH_MAX_DIST"], self.params["ASH_MAX_ALT"])

    def _handle_setpoint(self, m, link: str) -> None:
        self.counters["setpoints"] += 1
        s = self.airship.state
        now = VehicleNow(self._p(s), float(s.rpy_rad[2]))
        t = m.get_type()
        try:
            if t == "SET_POSITION_TARGET_LOCAL_NED":
                ref, tp, tv = parse_local_ned(m, now, self._bounds())
                self._att_h = None
            elif t == "SET_POSITION_TARGET_GLOBAL_INT":
                ref, tp, tv = parse_global_int(m, now, self._bounds(), self.frame.to_ned, self.home.alt_m)
                self._att_h = None
            else:
                if self._att_h is None:
                    self._att_h = s.h_up_m
                ref = parse_attitude(m, now, self._bounds(), self._att_h)
                tp, tv = None, None
        except SetpointRejected as e:
            self.counters["setpoints_rejected"] += 1
            self.last_setpoint_rejection = str(e)
            self.outbox.statustext(mav.MAV_SEVERITY_WARNING, f"setpoint rejected: {e}", link)
            return
        self._sp_ref = ref
        self._sp_link = link
        self._sp_t = self.clock.now()
        self._sp_target_p, self._sp_target_v = tp, tv

    # ------------------------------------------------------------------ failsafes
    def _check_failsafes(self, now: float) -> None:
        if self.mode is FlightMode.OFFBOARD and self.armed:
            if self.clock.now() - self._sp_t > self.params["COM_OF_LOSS_T"]:
                act = int(self.params["COM_OBL_RC_ACT"])
                self.counters["failsafe_offboard"] += 1
                self._failsafe_action({3: FlightMode.RTL, 4: FlightMode.LAND}.get(act, FlightMode.HOLD),
                                      "offboard setpoints lost")
        elif self.mode is FlightMode.OFFBOARD and self.clock.now() - self._sp_t > self.params["COM_OF_LOSS_T"]:
            self._set_mode(FlightMode.HOLD, announce="offboard setpoints lost (disarmed): HOLD")
        if self._last_gcs_hb is not None and not self._gcs_loss_fired and self.armed:
            if now - self._last_gcs_hb > self.params["COM_DL_LOSS_T"]:
                self._gcs_loss_fired = True
                act = int(self.params["NAV_DLL_ACT"])
                if act:
                    self.counters["failsafe_gcs"] += 1
                    self._failsafe_action({1: FlightMode.HOLD, 2: FlightMode.RTL, 3: FlightMode.LAND}[act],
                                          "GCS link lost")

    def _failsafe_action(self, mode: FlightMode, why: str) -> None:
        if mode is FlightMode.HOLD:
            self._hold_target = None
        if mode is FlightMode.LAND:
            self._land_ne = None
        self.failsafe = True
        self.outbox.statustext(mav.MAV_SEVERITY_CRITICAL, f"failsafe: {why}: {mode.value}")
        self._set_mode(mode)

    # ------------------------------------------------------------------ telemetry
    def _default_interval_s(self, msgid: int) -> float:
        if msgid == tm.ID["OBSTACLE_DISTANCE"] and not self.cfg.obstacle_sensor:
            return math.inf
        hz = self.params[tm.STREAM_RATE_PARAM[msgid]]
        return math.inf if hz <= 0 else 1.0 / hz

    def _geo(self, s: VehicleState) -> GeoPoint:
        c = self._geo_cache
        if c is not None and c[0] == s.t_s:
            return c[1]
        g = self.frame.to_geodetic(float(s.p_ned_m[0]), float(s.p_ned_m[1]), float(s.p_ned_m[2]))
        self._geo_cache = (s.t_s, g)
        return g

    def landed_state(self) -> int:
        if self.mode is FlightMode.TAKEOFF and self.armed:
            return mav.MAV_LANDED_STATE_TAKEOFF
        if self.mode is FlightMode.LAND and self.armed:
            return mav.MAV_LANDED_STATE_LANDING
        if self.landed and not self.armed:
            return mav.MAV_LANDED_STATE_ON_GROUND
        return mav.MAV_LANDED_STATE_IN_AIR

    def _target_for_telemetry(self):
        ref = self._reference
        if isinstance(ref, PositionTarget):
            return ref.p_ned_m, None, ref.yaw_rad
        if isinstance(ref, VelocityTarget):
            return None, ref.v_ned_mps, ref.yaw_rad
        if isinstance(ref, HeadingSpeedAltitude):
            v = (ref.u_mps * math.cos(ref.psi_rad), ref.u_mps * math.sin(ref.psi_rad), -ref.h_dot_ff_mps)
            return (math.nan, math.nan, -ref.h_up_m), v, ref.psi_rad
        if isinstance(ref, CourseSpeedAltitude):
            v = (ref.v_mps * math.cos(ref.chi_rad), ref.v_mps * math.sin(ref.chi_rad), 0.0)
            return (math.nan, math.nan, -ref.h_up_m), v, None
        return None, None, None

    def _telemetry_frame(self, obstacle: bool = True) -> tm.TelemetryFrame:
        """Everything the telemetry of this instant is built from; `obstacle=False` leaves
        OBSTACLE_DISTANCE out (None) for a round that does not send it."""
        s = self.airship.state
        cap = self.params["BAT_CAPACITY"]
        frac = max(0.0, 1.0 - self._bat_mah / cap)
        tp, tv, ty = self._target_for_telemetry()
        if tp is not None and any(math.isnan(v) for v in tp):
            tp = None if tv is None else (float(s.p_ned_m[0]), float(s.p_ned_m[1]), tp[2])
        lim = self.airship.limits
        a = s.actuators
        thrust = (a.T_port_n + a.T_stbd_n) / max(2 * lim.T_side_max_n, 1e-9)
        seq = self.sequencer
        obstacle_msg = None
        if obstacle and self.cfg.obstacle_sensor:
            obstacle_msg = self.sensor.message(s.p_ned_m, float(s.rpy_rad[2]), int(round(s.t_s * 1e6)))
        return tm.TelemetryFrame(
            state=s, geo=self._geo(s), home=self.home, home_ned=self.home_ned, origin=self.frame.origin,
            armed=self.armed,
            landed_state=self.landed_state(),
            battery_v=4 * (3.5 + 0.7 * frac), battery_a=self._bat_a, battery_mah=self._bat_mah,
            battery_pct=int(round(100 * frac)),
            mission_seq=seq.current, mission_total=self._mission_total, mission_state=seq.state,
            mission_mode=self._mission_mode,
            target_ned=tp, target_vel_ned=tv, target_yaw_rad=ty, thrust_fraction=thrust,
            unix_epoch_s=self.cfg.unix_epoch0_s + s.t_s, obstacle=obstacle_msg,
            comm_errors=dict(self.comm_errors),
            wind_estimate_ne=self.airship.wind_estimate_ne_mps,
        )

    def _heartbeat_msg(self):
        if self.failsafe:
            status = mav.MAV_STATE_CRITICAL
        elif self.armed:
            status = mav.MAV_STATE_ACTIVE
        else:
            status = mav.MAV_STATE_STANDBY
        return mav.MAVLink_heartbeat_message(
            mav.MAV_TYPE_AIRSHIP, self.codec.autopilot, self.codec.base_mode(self.mode, self.armed),
            self.codec.custom_mode(self.mode), status, 3)

    def _send_heartbeat(self) -> None:
        self.outbox.send(None, self._heartbeat_msg())
        self._next_hb = self.link_clock.now() + 1.0

    def _autopilot_version(self):
        caps = (
            mav.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
            | mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT
            | mav.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
            | mav.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
            | mav.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
            | mav.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
            | mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2
            | (mav.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE if self.bytewise
               else mav.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST)
        )
        uid = self.cfg.uid or (0x41_53_48_00_0000_0000 | self.sysid)
        uid2 = list(struct.pack(">QQH", uid, self.sysid, 0))
        return mav.MAVLink_autopilot_version_message(
            caps, FLIGHT_SW_VERSION, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, uid, uid2)

    def _ftp_nak(self, m, link: str) -> None:
        """NAK every MAVFTP request with FileNotFound so MAVProxy falls back to the param protocol."""
        p = bytes(m.payload)
        if len(p) < 12:
            return
        seq, session, opcode = struct.unpack("<HBB", p[:4])
        if opcode in (128, 129):  # an ACK/NAK from the other side: nothing to answer
            return
        nak = struct.pack("<HBBBBBBI", (seq + 1) & 0xFFFF, session, 129, 1, opcode, 0, 0, 0) + bytes([10])
        self.outbox.send(link, mav.MAVLink_file_transfer_protocol_message(
            0, m.get_srcSystem(), m.get_srcComponent(), list(nak.ljust(251, b"\0"))))

    # ------------------------------------------------------------------ mission callbacks
    def _validation_limits(self) -> ValidationLimits:
        frame = self.frame
        hn = self.home_ned

        def dist(lat: float, lon: float) -> float:
            n, e, _ = frame.to_ned(lat, lon, frame.origin.alt_m)
            return math.hypot(n - hn[0], e - hn[1])

        return ValidationLimits(self.airship.limits.u_max_mps, self.params["ASH_MAX_DIST"],
                                self.params["ASH_MAX_ALT"], self.home.alt_m, dist)

    def _on_mission_commit(self, mission_type: int) -> None:
        if mission_type != mav.MAV_MISSION_TYPE_MISSION:
            return
        was_running = self.mode is FlightMode.MISSION
        self.sequencer.load(self.mission.mission)
        if was_running:
            self._hold_target = None
            self._set_mode(FlightMode.HOLD, announce="mission replaced: HOLD")
        self._mission_events()

    def _on_mission_set_current(self, seq: int) -> bool:
        if seq == 0 and self.mission.home_slot is not None:
            # ArduPilot: 0 (home) restarts the mission at its first item (AP_Mission::set_current_cmd),
            # what DroneKit's `commands.next = 0` asks for.
            seq = self.sequencer.first_seq
        ok = self.sequencer.set_current(seq)
        self._mission_events()
        return ok


def _param_name(pid: Any) -> str:
    if isinstance(pid, (bytes, bytearray)):
        pid = pid.decode("ascii", errors="replace")
    return str(pid).rstrip("\x00")


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi
