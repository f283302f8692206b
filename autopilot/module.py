"""The onboard formation module of one airship: attractor dynamics between two MAVLink ends.

Each tick k (sim time t_k from the injected clock):
1. read the swarm transport (everything that arrived before the tick); a follower in lockstep
   then waits for its leader's sample of tick k (step 4) before it reads the vehicle link;
2. take a new formation set (validate, acknowledge) or formation switch;
3. publish the airship's own position sample of tick k to the swarm, always one per tick,
   stamped t_k, empty when the vehicle sent nothing new: in lockstep as soon as the vehicle's
   datagrams are read, before they are decoded (VehicleLink.receive);
4. follower, `leader_sync="tick"` (the default): wait for the leader's sample of tick k, which
   the leader published at the start of its own work phase of tick k (step 3), and act on it at
   once: the leader's state reaches the follower's setpoint in the same tick, not one tick later.
   The wait comes first in the tick (step 1), so a phase runs down the formation tree: a
   follower is runnable from its leader's sample on, and does its whole tick then, not queued
   behind the work of every other module. These waits follow the leader relation of the tick,
   a tree (formation switches are stamped, every module takes one at the same tick), and each
   module publishes before it waits again, so nothing can deadlock; in a tick in which a module
   takes a new formation set (modules may take it at different ticks, and old and new relation
   together could form a cycle) it waits only after publishing. The wait happens only while
   the leader is in step (its sample of tick k-1 came), ends early when the leader's presence
   goes, and is bounded by `leader_wait_s` of wall time
   (then the newest sample is used and `leader_wait_timeouts` counts it). `leader_sync="previous"`:
   no wait, the leader's sample of tick k-1 (the behaviour before; the only sensible one when the
   modules' clocks are not one lockstep clock);
5. lead: target = the vehicle's current mission waypoint, formation switches announced when
   the vehicle reports a formation-switch item reached; follower: the leader's state from its
   frames, or, if the leader is silent longer than `leader_timeout_s` or its presence is gone,
   stop and hold where it came to rest (never steer toward the stale position) and say so on
   STATUSTEXT ("leader N lost: holding position", then "leader N back: rejoining");
6. step the FormationController and send the references as a setpoint.

The heading noise is one generator per airship, seeded with (seed, airship id), drawn once per
controller step while the vehicle is armed (0 before): how many ticks the module stepped before
the flight (it gets the formation set at a tick that depends on wall time) does not shift it.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass, field
from typing import Optional

import numpy as np
from pymavlink.dialects.v20 import common as mav

from airship_common.bus import STAMPLESS, stamp_of
from airship_common.mavframes import decode_frames
from airship_common.mavlink_ids import MAV_CMD_FORMATION_SWITCH
from autopilot.controller import (ControllerParams, FormationController, LeaderState, Obstacle,
                                  OwnState, Target)
from autopilot.dynamics.heading import formation_place
from autopilot.proximity import ContactTracker
from airship_common.navigation import ground_speed_band
from autopilot.formation_set import FormationSet, FormationSetError, ack_payload, upload_id_of
from autopilot.lead_route import Hold, LeadNavigator, RoutePoint, route_points
from autopilot.turn_plan import TurnLimits, formation_offsets, formation_reach
from autopilot.transport import FormationTransport
from autopilot.vehicle import Kinematics, KinematicsDecoder, VehicleLink

log = logging.getLogger(__name__)

NAV_COMMANDS = {mav.MAV_CMD_NAV_WAYPOINT, mav.MAV_CMD_NAV_LOITER_UNLIM, mav.MAV_CMD_NAV_LOITER_TIME,
                mav.MAV_CMD_NAV_LOITER_TURNS, mav.MAV_CMD_NAV_LOITER_TO_ALT}
GLOBAL_FRAMES = {mav.MAV_FRAME_GLOBAL, mav.MAV_FRAME_GLOBAL_INT, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                 mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mav.MAV_FRAME_GLOBAL_TERRAIN_ALT,
                 mav.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT}


SETTING_OUT_RAD = math.radians(90.0)
"""After its mission starts the lead's followers hold their places until its heading is within
this of its track's course."""
REST_SPEED_MPS = 0.3   # below this ground speed a holding follower takes its position as the hold point
MATE_RADIUS_M = 15.0       # a sensed obstacle this near a place of the lead's formation is a mate
LEADER_STOPPED_MPS = 0.3   # a leader slower than this over ground has stopped: hold the place ...
LEADER_MOVING_MPS = 0.6    # ... until it moves faster than this again


@dataclass(frozen=True)
class ModuleConfig:
    airship_id: int
    leader_timeout_s: float = 3.0     # sim s without a leader sample before holding position
    seed: int = 0                     # heading-noise seed (combined with the airship id)
    params: ControllerParams = ControllerParams()
    leader_sync: str = "tick"         # "tick": the leader's sample of this tick; "previous": of the last
    leader_wait_s: float = 1.0        # wall s a follower waits at most for its leader's sample

    def __post_init__(self) -> None:
        if self.leader_sync not in ("tick", "previous"):
            raise ValueError(f"leader_sync must be 'tick' or 'previous', got {self.leader_sync!r}")
        if not self.leader_wait_s > 0.0:
            raise ValueError(f"leader_wait_s must be > 0, got {self.leader_wait_s}")


@dataclass
class ModuleStatus:
    """What the module reports about itself (launcher status table, tests)."""

    role: str = "idle"                # idle | lead | follower | holding
    formation: Optional[str] = None
    leader_id: Optional[int] = None
    distance_error_m: float = math.nan
    bearing_error_deg: float = math.nan
    setpoints_sent: int = 0
    sets_rejected: int = 0
    leader_wait_timeouts: int = 0     # ticks the leader's sample did not come within leader_wait_s


FORMATION_COURSE_NAME = b"FORM_CHI"   # NAMED_VALUE_FLOAT: the formation's course (rad)
FORMATION_RATE_NAME = b"FORM_RATE"    # and its rate (rad/s)
FORMATION_HOLD_NAME = b"FORM_HOLD"    # 1: the formation holds (its lead is not flying its mission)


@dataclass
class _Peer:
    """What the module knows of an airship it may follow."""

    decoder: KinematicsDecoder = field(default_factory=KinematicsDecoder)
    rx_t: Optional[float] = None      # sim s of the tick its position last moved on (its clock)
    stamp: int = STAMPLESS            # newest sample stamp taken
    formation_course_rad: Optional[float] = None   # the formation frame it flies in (its sample)
    formation_rate_radps: Optional[float] = None
    formation_t: Optional[float] = None            # sim s of the tick that frame came with
    formation_hold: bool = False                   # it holds its place: so does its follower


class FormationModule:
    """One airship's formation behaviour; call `tick(t_s)` once per clock tick."""

    def __init__(self, cfg: ModuleConfig, vehicle: VehicleLink, transport: FormationTransport) -> None:
        self.cfg = cfg
        self.id = cfg.airship_id
        self.vehicle = vehicle
        self.transport = transport
        self.status = ModuleStatus()
        self.fset: Optional[FormationSet] = None
        self.active_index: Optional[int] = None
        self.active_seq = -1
        self.controller: Optional[FormationController] = None
        self._rng = np.random.default_rng([cfg.seed, cfg.airship_id])
        self._peers: dict[int, _Peer] = {}
        self._samples: dict[int, list[tuple[int, bytes]]] = {}
        self._gone: set[int] = set()
        self._parser = mav.MAVLink(None)   # decodes the leaders' frames (mavframes)
        self._contacts = ContactTracker()
        self._sectors_seen: Optional[list] = None
        self._seen: list[tuple] = []   # (sector, radius m, Obstacle) of the newest reading
        self._holding_at: Optional[Kinematics] = None
        self._rest_at: Optional[Kinematics] = None
        self._t_prev: Optional[float] = None
        self._awaited_t: Optional[float] = None   # the tick whose leader sample read_inputs waited for
        self._published_t: Optional[float] = None  # the tick whose own sample went out
        self._pending_reached: list[int] = []
        self._nav: Optional[LeadNavigator] = None
        self._leader_halted = False
        self._lead_holding_course: Optional[float] = None
        self._lead_setting_out = False   # turning onto its course after the start: mates hold
        self._place_hold: Optional[tuple[float, float, float]] = None
        self._nav_mission = None
        self._texts: list[tuple[int, str]] = []
        self._last_status_t = -math.inf

    # -- formation set and switches -------------------------------------------------------------

    def _offer_set(self, payload: bytes) -> None:
        upload_id = upload_id_of(payload)
        try:
            fs = FormationSet.from_json(payload)
            fs.check_airship(self.id)
        except FormationSetError as exc:
            self.status.sets_rejected += 1
            self.transport.ack(ack_payload(upload_id, self.id, str(exc)))
            self._say(mav.MAV_SEVERITY_WARNING, f"formation set rejected: {exc}"[:50])
            log.warning("airship %d: formation set rejected, keeping the previous one: %s", self.id, exc)
            return
        self.fset = fs
        self.transport.watch({m.row(self.id).leader_id for m in fs.matrices} - {0})
        self.transport.ack(ack_payload(fs.upload_id, self.id, None))
        self._activate(fs.initial if self.active_index is None or self.active_index >= len(fs.names) else self.active_index)

    def _activate(self, index: int) -> None:
        if self.fset is None or not 0 <= index < len(self.fset.matrices):
            return
        self.active_index = index
        row = self.fset.matrices[index].row(self.id)
        if self.controller is None:
            self.controller = FormationController(row, self.cfg.params, self.id)
        else:
            self.controller.set_row(row)
        self.status.formation = self.fset.names[index]
        self.status.leader_id = None if row.is_lead else row.leader_id
        self.status.role = "lead" if row.is_lead else "follower"
        self.transport.follow(None if row.is_lead else row.leader_id)

    def _on_switch(self, index: int, seq: int) -> None:
        if seq > self.active_seq:
            self.active_seq = seq
            if index != self.active_index:
                self._say(mav.MAV_SEVERITY_INFO, f"formation switch to {index}")
            self._activate(index)

    # -- tick ---------------------------------------------------------------------------------

    @property
    def _leader_rx_t(self) -> Optional[float]:
        p = self._peers.get(self.status.leader_id) if self.status.leader_id is not None else None
        return None if p is None else p.rx_t

    @property
    def _leader_gone(self) -> bool:
        return self.status.leader_id in self._gone

    def _peer(self, sysid: int) -> _Peer:
        p = self._peers.get(sysid)
        if p is None:
            p = self._peers[sysid] = _Peer()
        return p

    def _feed(self, sysid: int, samples: list[tuple[int, bytes]], t_s: float) -> None:
        peer = self._peer(sysid)
        for stamp, buf in samples:
            peer.stamp = max(peer.stamp, stamp)
            for msg in decode_frames(self._parser, buf)[0]:
                if msg.get_srcSystem() != sysid:
                    continue
                if msg.get_type() == "GLOBAL_POSITION_INT":
                    # Fresh means the leader's own clock moved on, not merely that bytes arrived.
                    last = peer.decoder.gpi
                    if last is None or msg.time_boot_ms > last.time_boot_ms:
                        peer.rx_t = t_s
                elif msg.get_type() == "NAMED_VALUE_FLOAT":
                    self._formation_value(peer, msg, t_s)
                    continue
                peer.decoder.feed(msg)

    @staticmethod
    def _formation_value(peer: _Peer, msg, t_s: float) -> None:
        """A peer's formation frame (NAMED_VALUE_FLOAT FORM_CHI / FORM_RATE in its sample)."""
        name = msg.name.encode() if isinstance(msg.name, str) else bytes(msg.name)
        name = name.rstrip(b"\0")
        value = float(msg.value)
        if not math.isfinite(value):
            return
        if name == FORMATION_COURSE_NAME and abs(value) <= 4.0 * math.pi:
            peer.formation_course_rad = value
            peer.formation_t = t_s
            peer.formation_hold = False   # (a FORM_HOLD in the same sample sets it again)
        elif name == FORMATION_RATE_NAME and abs(value) <= 1.0:
            peer.formation_rate_radps = value
        elif name == FORMATION_HOLD_NAME:
            peer.formation_hold = value > 0.5

    def _formation_frame(self, t_s: float) -> bytes:
        """The formation's course this airship flies in, as NAMED_VALUE_FLOAT frames for its
        sample: the lead's track (its route), a follower's as its leader passed it on; empty
        when there is none (docs/attractor_dynamics.md section 4.3)."""
        course = rate = None
        hold = False
        if self.controller is not None and self.controller.row.is_lead:
            if self._lead_holding_course is not None:
                course, rate, hold = self._lead_holding_course, 0.0, True
            elif self._nav is not None and self._nav.track_course_rad is not None:
                course, rate = self._nav.track_course_rad, self._nav.track_rate_radps
                hold = self._nav.holding or self._lead_setting_out
        else:
            peer = self._peers.get(self.status.leader_id) if self.status.leader_id is not None else None
            if peer is not None and peer.formation_t is not None and self._formation_fresh(peer, t_s):
                course, rate = peer.formation_course_rad, peer.formation_rate_radps or 0.0
                hold = peer.formation_hold
        if course is None:
            return b""
        mav_ = self.vehicle.conn.mav
        ms = int(t_s * 1000) & 0xFFFFFFFF
        out = (mav.MAVLink_named_value_float_message(ms, FORMATION_COURSE_NAME, course).pack(mav_)
               + mav.MAVLink_named_value_float_message(ms, FORMATION_RATE_NAME, rate).pack(mav_))
        if hold:
            out += mav.MAVLink_named_value_float_message(ms, FORMATION_HOLD_NAME, 1.0).pack(mav_)
        return out

    def _formation_fresh(self, peer: _Peer, t_s: float) -> bool:
        return peer.formation_t is not None and t_s - peer.formation_t <= self.cfg.leader_timeout_s

    def read_inputs(self, t_s: Optional[float] = None) -> None:
        """Phase 1 of a tick: drain the swarm queues and the vehicle link. ``t_s`` (lockstep:
        the tick's sim time): what peers stamped at or after it waits for the next tick, and a
        follower starts its tick's work (the vehicle link on) only once its leader's sample of
        the tick came (module docstring, step 4)."""
        samples, sets, actives, presence = self.transport.take(None if t_s is None else stamp_of(t_s))
        for payload in sets:
            self._offer_set(payload)
        for index, seq in actives:
            self._on_switch(index, seq)
        for sysid, alive in presence:
            if alive:
                self._gone.discard(sysid)
            else:
                self._gone.add(sysid)
        for sysid, got in samples.items():
            self._samples.setdefault(sysid, []).extend(got)
        if t_s is not None and not sets:
            # Waiting here, before any work of the tick, orders a phase by the formation tree:
            # a follower becomes runnable when its leader's sample is out, so on a few cores the
            # modules run one after the other down a chain instead of all at once, and the
            # leader's sample reaches the follower's setpoint without queueing behind the
            # other modules' work. What is read (stamps, the vehicle's tick) does not change.
            self._await_leader(t_s)
        if t_s is not None:
            # Followers of this airship may be waiting: its position goes on before anything
            # of the vehicle's is decoded (step 3).
            self.vehicle.receive()
            self._publish_own(t_s)
        self.vehicle.poll()

    def _await_leader(self, t_s: float) -> None:
        """Follower in lockstep: wait (at most ``leader_wait_s`` of wall time) for the leader's
        sample of this tick (module docstring, step 4)."""
        lid = self.status.leader_id
        if lid is None or self.cfg.leader_sync != "tick" or self._t_prev is None or lid in self._gone:
            return
        # In step: its sample of the previous tick came (by the lockstep ordering it is always
        # here by now if it was sent), so this tick's is on its way. A leader that just (re)joined
        # or was just switched to is not waited for until then.
        queued = self._samples.get(lid)
        newest = max(self._peer(lid).stamp, queued[-1][0] if queued else STAMPLESS)
        if newest < stamp_of(self._t_prev):
            return
        self._awaited_t = t_s
        got = self.transport.wait_sample(lid, stamp_of(t_s), self.cfg.leader_wait_s)
        if got == "timeout":
            self.status.leader_wait_timeouts += 1
            log.warning("airship %d: no sample of leader %d for t=%.1f s within %.2f s (wall); "
                        "using the newest (%d timeouts)", self.id, lid, t_s, self.cfg.leader_wait_s,
                        self.status.leader_wait_timeouts)

    def _take_leader_sample(self, t_s: float) -> None:
        """Work phase, follower: feed the leader's sample of this tick (waited for in
        read_inputs) and what came before it."""
        if self._awaited_t != t_s:
            self._await_leader(t_s)   # read_inputs did not wait (a new formation set came)
        lid = self.status.leader_id
        if lid is None or self._awaited_t != t_s:
            return
        self._feed(lid, self.transport.take_samples(lid, stamp_of(t_s)), t_s)

    def _publish_own(self, t_s: float) -> None:
        """This airship's position sample of the tick at t_s (step 3), once per tick."""
        self._published_t = t_s
        frames = self.vehicle.take_position_frames()
        if frames:   # (empty: the vehicle said nothing new, and nothing goes out as if it had)
            frames += self._formation_frame(t_s)
        self.transport.publish_own(frames, stamp_of(t_s))

    def _say(self, severity: int, text: str) -> None:
        """STATUSTEXT to the vehicle, sent in the work phase of the tick (nothing goes to the
        vehicle while inputs are read, docs/transport.md)."""
        self._texts.append((severity, text))

    def _noise(self) -> float:
        """Standard-normal heading-noise sample of this controller step (module docstring)."""
        if not self.vehicle.armed:
            return 0.0
        return float(self._rng.standard_normal())

    def tick(self, t_s: float) -> None:
        """Phase 2 of a tick: publish (unless read_inputs did), decide, send (call after
        read_inputs)."""
        v = self.vehicle
        if self._published_t != t_s:
            self._publish_own(t_s)
        is_lead = self.controller is not None and self.controller.row.is_lead
        v.service(want_mission=is_lead)
        for severity, text in self._texts:
            v.statustext(severity, text)
        self._texts = []
        for sysid, got in self._samples.items():
            self._feed(sysid, got, t_s)
        self._samples = {}
        if not is_lead:
            self._take_leader_sample(t_s)
        dt = None if self._t_prev is None else t_s - self._t_prev
        self._t_prev = t_s
        own_k = v.kinematics()
        if t_s - self._last_status_t >= 1.0:
            self._last_status_t = t_s
            self.publish_status(t_s)
        if own_k is None or self.controller is None or dt is None or dt <= 0.0:
            return
        if not v.armed:
            # The dynamics start when the vehicle is armed, from its measured state: what the
            # module integrated before (it may have joined at any tick) must not shape the flight.
            self.controller.reset()
        own = OwnState(own_k.p_ned_m, own_k.psi_rad, own_k.u_mps, own_k.h_up_m, own_k.v_ned_mps,
                       v.airspeed_mps, v.wind_ne_mps)
        leader_k = None
        if not is_lead and self._leader_rx_t is not None:
            leader_k = self._peers[self.status.leader_id].decoder.kinematics(v.frame_origin)
        obstacles = self._sensed_obstacles(t_s, own_k, leader_k)
        if is_lead:
            self._lead_tick(t_s, dt, own, obstacles)
        else:
            self._follower_tick(t_s, dt, own, own_k, leader_k, obstacles)

    def _sensed_obstacles(self, t_s: float, own_k: Kinematics,
                          leader_k: Optional[Kinematics]) -> list[Obstacle]:
        """OBSTACLE_DISTANCE sectors as small round obstacles, each with the closing speed of the
        contact it belongs to (autopilot.proximity; formation mates alongside then do not repel);
        the sectors that see this airship's own leader are dropped, since the formation dynamics
        already keep the distance to it (as a repeller as well it would push the follower 14-29 %
        off its column distance)."""
        sectors = self.vehicle.obstacles
        if sectors is not self._sectors_seen:   # a new reading: track it and convert it once
            self._sectors_seen = sectors
            closing = {id(o): c.closing_mps
                       for c in self._contacts.update(t_s, own_k.p_ned_m, own_k.psi_rad, sectors)
                       for o in c.sectors}
            self._seen = []
            for o in sectors:
                r = o.distance_m * math.tan(o.half_width_rad)
                self._seen.append((o, r, Obstacle.seen(o.bearing_rad, o.distance_m + r, r, closing.get(id(o)))))
        leader_p = None if leader_k is None else leader_k.p_ned_m
        if leader_p is None:
            return [ob for _o, _r, ob in self._seen]
        out = []
        for o, r, ob in self._seen:
            ang = own_k.psi_rad + o.bearing_rad
            n = own_k.p_ned_m[0] + o.distance_m * math.cos(ang)
            e = own_k.p_ned_m[1] + o.distance_m * math.sin(ang)
            # On the leader's hull (the sensor's circle of r_airship_m about its centre, give or
            # take the sector's width and a metre): the leader. A wider test dropped an obstacle
            # the leader was passing, and the follower flew into it.
            if not math.hypot(n - leader_p[0], e - leader_p[1]) < self.cfg.params.r_airship_m + r + 1.0:
                out.append(ob)
        return out

    def _lead_tick(self, t_s: float, dt: float, own: OwnState, obstacles: list[Obstacle]) -> None:
        v = self.vehicle
        self._pending_reached.extend(v.take_reached())
        still = []
        for seq in self._pending_reached:
            item = v.mission.items.get(seq)
            if item is None:
                still.append(seq)
            elif item.command == MAV_CMD_FORMATION_SWITCH:
                index = int(round(item.param1))
                seq_out = max(self.active_seq, 0) + 1
                self.transport.announce_switch(index, seq_out, stamp_of(t_s))
                self._on_switch(index, seq_out)
        self._pending_reached = still if v.mission.count else []
        mc = v.mission_current
        state = getattr(mc, "mission_state", None) if mc is not None else None
        if state in (mav.MISSION_STATE_NOT_STARTED, mav.MISSION_STATE_PAUSED):
            # The vehicle does not fly the mission (HOLD before the start, or paused): nothing
            # to steer, and the dynamics start afresh from the measured state when it does. The
            # formation holds too, laid out toward the first waypoint.
            self.controller.reset()
            self._lead_holding_course = self._course_to_next_waypoint(own)
            self._lead_setting_out = True
            return
        if self._lead_setting_out and self._nav is not None and self._nav.track_course_rad is not None:
            # Its followers keep their places until the lead has turned onto its course: out of
            # a hold into the wind, a tailwind mission starts with a 180 deg turn that drifts
            # the lead 10-25 m, and followers released at once turned about next to it (one
            # looped 50 m out, paper_fig7 with 1.5 m/s from 180).
            off = abs(math.remainder(own.psi_rad - self._nav.track_course_rad, 2.0 * math.pi))
            self._lead_setting_out = off > SETTING_OUT_RAD
        self._lead_holding_course = None
        if self.cfg.params.steer == "heading":
            target = self._current_target()   # the paper's lead: the bearing to the waypoint
            if target is None:
                return
            p_ned, final, speed = target
            refs = self.controller.step(dt, own, Target(p_ned, final=final, speed_mps=speed),
                                        obstacles, self._noise())
            self._send(t_s, refs)
            return
        cmd = self._lead_command(own)
        if cmd is None:
            return
        obstacles = self._mark_mates(own, obstacles)
        if isinstance(cmd, Hold):
            self.vehicle.send_hold(t_s, cmd.p_ned_m, None)
            self.status.setpoints_sent += 1
            return
        refs = self.controller.step(dt, own, cmd, obstacles, self._noise())
        self._send(t_s, refs)

    def _course_to_next_waypoint(self, own: OwnState) -> Optional[float]:
        """The bearing (rad) from the lead to the first waypoint it has still to fly, the
        formation's frame while it holds; its heading when it knows no mission yet."""
        pts = self._route_points() if self.vehicle.mission.complete and self.vehicle.frame_origin else ()
        mc = self.vehicle.mission_current
        ahead = [p for p in pts if mc is None or p.seq >= mc.seq]
        if not ahead:
            return own.psi_rad
        p = ahead[0].p_ned_m
        return math.atan2(p[1] - own.p_ned_m[1], p[0] - own.p_ned_m[0])

    def _lead_command(self, own: OwnState) -> Optional[Target | Hold]:
        """The lead's route (autopilot.lead_route) toward the vehicle's current item."""
        v = self.vehicle
        mc, m, origin = v.mission_current, v.mission, v.frame_origin
        if mc is None or not m.complete or origin is None or self.fset is None:
            return None
        if self._nav is None or self._nav_mission is not m:
            self._nav_mission = m
            self._nav = LeadNavigator(self._route_points(), self.controller.row.d_stop_m,
                                      limits=TurnLimits(v_a_max_mps=self.cfg.params.v_max_mps,
                                                        v_reserve_mps=self.cfg.params.v_reserve_mps,
                                                        r_max_radps=self.cfg.params.r_max_radps))
        if not self._nav.points:
            return None
        p = self.cfg.params
        w = self.controller.wind_ne_mps or (0.0, 0.0)

        def leg_speed(chi: float) -> float:
            _lo, hi = ground_speed_band(chi, w[0], w[1], p.v_a_min_mps, p.v_max_mps - p.v_reserve_mps)
            return min(p.v_cruise_mps, hi)

        active = self.fset.matrices[self.active_index]
        self.controller.footprint_m = formation_reach(formation_offsets([active]), p.r_airship_m)
        v_ned = own.v_ned_mps or (0.0, 0.0, 0.0)
        return self._nav.command(int(mc.seq), own.p_ned_m, math.hypot(v_ned[0], v_ned[1]), leg_speed,
                                 active, self.fset.matrices, self.controller.wind_ne_mps)

    def _mark_mates(self, own: OwnState, obstacles: list[Obstacle]) -> list[Obstacle]:
        """The lead's sensed obstacles, those within MATE_RADIUS_M of one of its formation's
        places (laid out on the formation's course) marked as mates (Obstacle.mate)."""
        if self.fset is None or self.active_index is None:
            return obstacles
        frame = self._lead_holding_course
        if frame is None and self._nav is not None:
            frame = self._nav.track_course_rad
        if frame is None:
            frame = own.psi_rad
        c, s_ = math.cos(frame), math.sin(frame)
        places = [(own.p_ned_m[0] + x * c - y * s_, own.p_ned_m[1] + x * s_ + y * c)
                  for x, y in formation_offsets([self.fset.matrices[self.active_index]])]
        out = []
        for ob in obstacles:
            psi_obs, d = ob.direction_and_distance(own)
            n, e = own.p_ned_m[0] + d * math.cos(psi_obs), own.p_ned_m[1] + d * math.sin(psi_obs)
            near = any(math.hypot(n - pn, e - pe) < MATE_RADIUS_M for pn, pe in places)
            out.append(dataclasses.replace(ob, mate=True) if near else ob)
        return out

    def _route_points(self) -> tuple[RoutePoint, ...]:
        """The downloaded mission's nav waypoints (ArduPilot's home slot is not downloaded:
        vehicle.MissionCache)."""
        v = self.vehicle
        origin = v.frame_origin

        def to_ned(it):
            if it.frame not in GLOBAL_FRAMES:
                return None
            alt = it.z if it.frame in (mav.MAV_FRAME_GLOBAL, mav.MAV_FRAME_GLOBAL_INT) else origin.alt_m + it.z
            return origin.to_ned(it.x * 1e-7, it.y * 1e-7, alt)

        return route_points(v.mission.items, NAV_COMMANDS, to_ned, mav.MAV_CMD_DO_CHANGE_SPEED,
                            MAV_CMD_FORMATION_SWITCH)

    def _current_target(self) -> Optional[tuple[tuple[float, float, float], bool, Optional[float]]]:
        v = self.vehicle
        mc, m, origin = v.mission_current, v.mission, v.frame_origin
        if mc is None or not m.complete or origin is None:
            return None
        nav = [s for s in sorted(m.items) if m.items[s].command in NAV_COMMANDS and m.items[s].frame in GLOBAL_FRAMES]
        if not nav:
            return None
        ahead = [s for s in nav if s >= mc.seq]
        seq = ahead[0] if ahead else nav[-1]
        it = m.items[seq]
        alt = it.z if it.frame in (mav.MAV_FRAME_GLOBAL, mav.MAV_FRAME_GLOBAL_INT) else origin.alt_m + it.z
        p = origin.to_ned(it.x * 1e-7, it.y * 1e-7, alt)
        speed = None
        for s_ in sorted(m.items):
            if s_ > seq:
                break
            if m.items[s_].command == mav.MAV_CMD_DO_CHANGE_SPEED and m.items[s_].param2 > 0:
                speed = float(m.items[s_].param2)
        return p, seq == nav[-1], speed

    def _follower_tick(self, t_s: float, dt: float, own: OwnState, own_k: Kinematics,
                       leader_k: Optional[Kinematics], obstacles: list[Obstacle]) -> None:
        stale = (self._leader_rx_t is None or t_s - self._leader_rx_t > self.cfg.leader_timeout_s
                 or self._leader_gone)
        if stale or leader_k is None:
            if self._holding_at is None:
                self._holding_at = own_k
                if self._leader_rx_t is None:
                    self.status.role = "waiting"      # never heard from it yet: nothing was lost
                else:
                    self.status.role = "holding"
                    self.vehicle.statustext(mav.MAV_SEVERITY_WARNING,
                                            f"leader {self.status.leader_id} lost: holding position")
            # An airship coasts a long way: first stop (zero speed on the heading it had, altitude
            # held), then hold the point where it came to rest. Nothing here steers toward the
            # leader's last known position.
            h = self._holding_at
            if self._rest_at is None and math.hypot(own_k.v_ned_mps[0], own_k.v_ned_mps[1]) < REST_SPEED_MPS:
                self._rest_at = own_k
            if self._rest_at is None:
                self.vehicle.send_references(t_s, h.psi_rad, 0.0, h.h_up_m, 0.0, 0.0)
            else:
                self.vehicle.send_hold(t_s, self._rest_at.p_ned_m[:2] + (-h.h_up_m,), self._rest_at.psi_rad)
            self.status.setpoints_sent += 1
            return
        if self._holding_at is not None:
            self._holding_at = None
            self._rest_at = None
            if self.status.role == "holding":
                self.vehicle.statustext(mav.MAV_SEVERITY_INFO, f"leader {self.status.leader_id} back: rejoining")
            self.status.role = "follower"
            self.controller.reset()
        peer = self._peers[self.status.leader_id]
        fresh = self._formation_fresh(peer, t_s)
        leader = LeaderState(leader_k.p_ned_m, leader_k.psi_rad, leader_k.v_ned_mps, leader_k.h_up_m,
                             leader_k.r_radps, peer.formation_course_rad if fresh else None,
                             peer.formation_rate_radps if fresh else None)
        row = self.controller.row
        dn, de = leader.p_ned_m[0] - own.p_ned_m[0], leader.p_ned_m[1] - own.p_ned_m[1]
        self.status.distance_error_m = math.hypot(dn, de) - row.l_d_m
        gamma = math.atan2(de, dn)
        frame = leader.formation_course_rad if leader.formation_course_rad is not None else leader.psi_rad
        err = (frame - gamma) - row.dgamma_d_rad
        self.status.bearing_error_deg = math.degrees((err + math.pi) % (2 * math.pi) - math.pi)
        if (peer.formation_hold and fresh or self._leader_stopped(leader)) and self.cfg.params.steer == "course":
            # A stopped leader: hold the place it stopped at (against the wind), where the
            # dynamics, made for a moving formation, would circle it. The place is taken once:
            # the leader's own station keeping wanders a few metres, the follower's need not.
            if self._place_hold is None:
                n, e = formation_place(leader.p_ned_m, frame, row.l_d_m, row.dgamma_d_rad)
                self._place_hold = (n, e, -(leader.h_up_m + row.dh_m))
            self.vehicle.send_hold(t_s, self._place_hold, None)
            self.status.setpoints_sent += 1
            self.controller.reset()
            return
        self._place_hold = None
        refs = self.controller.step(dt, own, leader, obstacles, self._noise())
        self._send(t_s, refs)

    def _leader_stopped(self, leader: LeaderState) -> bool:
        """The leader has stopped (its ground speed below LEADER_STOPPED_MPS; it moves again above
        LEADER_MOVING_MPS)."""
        speed = leader.speed_mps
        if self._leader_halted:
            self._leader_halted = speed < LEADER_MOVING_MPS
        else:
            self._leader_halted = speed < LEADER_STOPPED_MPS
        return self._leader_halted

    def publish_status(self, t_s: float) -> None:
        """Publish the status now (sim time t_s), e.g. while the clock is held."""
        self.transport.publish_status(self.status_dict(t_s))

    def status_dict(self, t_s: float) -> dict:
        """Status for the launcher's table (JSON-ready)."""
        st, v = self.status, self.vehicle
        hb = v.heartbeat

        def num(x: float):
            return None if x != x else round(x, 2)

        return {"id": self.id, "t_s": round(t_s, 2), "role": st.role, "formation": st.formation,
                "leader": st.leader_id, "distance_error_m": num(st.distance_error_m),
                "bearing_error_deg": num(st.bearing_error_deg), "armed": v.armed,
                "custom_mode": None if hb is None else int(hb.custom_mode),
                "autopilot": None if hb is None else int(hb.autopilot),
                "vehicle_link": v.heartbeat is not None, "setpoints": st.setpoints_sent,
                "sets_rejected": st.sets_rejected, "leader_wait_timeouts": st.leader_wait_timeouts}

    def _send(self, t_s: float, refs) -> None:
        self.vehicle.send_references(t_s, refs.psi_d_rad, refs.u_d_mps, refs.h_d_up_m, refs.r_ff_radps,
                                     refs.h_dot_ff_mps)
        self.status.setpoints_sent += 1
