"""Mission protocol server (MISSION_REQUEST_INT variant) and the mission sequencer.

Transfer (`MissionServer`): upload is atomic. Items arrive into a staging list; only when the last
item has arrived and every item passed validation is the staged list swapped in as the mission
(and MISSION_ACK ACCEPTED sent). An upload that times out (no item within `item_timeout_s`
after `max_retries` re-requests, wall time), that the client cancels with a MISSION_ACK, that
is superseded by MISSION_CLEAR_ALL, or that carries an invalid item is dropped and the previous
mission stays in force. Mission types 0 (mission), 1 (fence) and 2 (rally) are stored; only the
mission is flown (fence/rally are kept for download, not enforced).

Sequencer (`MissionSequencer`): flies the committed mission one item at a time and reports
progress as events the core turns into MISSION_CURRENT / MISSION_ITEM_REACHED / STATUSTEXT.
Supported items and what they do (nav items whose x = y = 0 mean "the current position"):

- NAV_WAYPOINT (16): fly to the point at the mission speed; reached within p2 m (0/NaN:
  NAV_ACC_RAD; never less than 2 x the model's station-keeping radius: the low-level controller
  stops re-approaching inside that) horizontally and NAV_ALT_RAD vertically, then hold p1 s.
- NAV_LOITER_UNLIM (17): fly there and hold forever (the mission stays ACTIVE on it).
- NAV_LOITER_TURNS (18): an airship does not circle tightly: it holds station for the time
  the p1 turns of radius p3 (0: NAV_ACC_RAD) would take at the mission speed.
- NAV_LOITER_TIME (19): fly there, hold p1 s.
- NAV_RETURN_TO_LAUNCH (20): fly to home at RTL_RETURN_ALT, then continue (hold if last).
- NAV_LAND (21): fly to the point, descend at MPC_LAND_SPEED to home altitude; landed ends
  the mission and the core disarms.
- NAV_TAKEOFF (22): climb to the item altitude at the current (or given) horizontal position;
  reached at once by an airship already above it.
- NAV_LOITER_TO_ALT (31): fly to the point, reached when the altitude is within NAV_ALT_RAD.
- DO_CHANGE_SPEED (178): p2 = speed m/s (-1/NaN: no change, -2: back to MPC_XY_CRUISE).
- MAV_CMD_FORMATION_SWITCH (31010, airship_common.mavlink_ids): p1 = formation index. When the
  sequencer reaches it, the FC sends MISSION_ITEM_REACHED(seq) and STATUSTEXT
  "formation switch <index>" on every link and continues with the next item at once.

In the ``ardupilot`` personality slot 0 of the mission is home (`home_slot.HomeSlot`: counted,
always readable, replaced by the vehicle's home on upload, uploads asked for with the legacy
MISSION_REQUEST), never flown: the sequencer starts at seq 1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Callable, Optional

from pymavlink.dialects.v20 import ardupilotmega as mav

from airship_common import navigation as nav
from airship_common.mavlink_ids import MAV_CMD_FORMATION_SWITCH
from airship_sitl.control.references import PositionTarget, Reference
from airship_sitl.fc.outbox import Outbox

if TYPE_CHECKING:
    from airship_sitl.fc.home_slot import HomeSlot

GLOBAL_FRAMES = {
    mav.MAV_FRAME_GLOBAL: False,                   # value: altitude relative to home?
    mav.MAV_FRAME_GLOBAL_INT: False,
    mav.MAV_FRAME_GLOBAL_RELATIVE_ALT: True,
    mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: True,
}
NAV_CMDS = {
    mav.MAV_CMD_NAV_WAYPOINT,
    mav.MAV_CMD_NAV_LOITER_UNLIM,
    mav.MAV_CMD_NAV_LOITER_TURNS,
    mav.MAV_CMD_NAV_LOITER_TIME,
    mav.MAV_CMD_NAV_RETURN_TO_LAUNCH,
    mav.MAV_CMD_NAV_LAND,
    mav.MAV_CMD_NAV_TAKEOFF,
    mav.MAV_CMD_NAV_LOITER_TO_ALT,
}
DO_CMDS = {mav.MAV_CMD_DO_CHANGE_SPEED, MAV_CMD_FORMATION_SWITCH}
FENCE_CMDS = {
    mav.MAV_CMD_NAV_FENCE_RETURN_POINT,
    mav.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
    mav.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
    mav.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION,
    mav.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
}
RALLY_CMDS = {mav.MAV_CMD_NAV_RALLY_POINT}
MAX_ITEMS = 1000


@dataclass(frozen=True)
class MissionItem:
    """One stored item, as MISSION_ITEM_INT carries it (x, y = degE7 for global frames)."""

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float
    mission_type: int = 0

    @staticmethod
    def from_msg(m) -> "MissionItem":
        """From MISSION_ITEM_INT, or legacy MISSION_ITEM (float lat/lon converted to degE7)."""
        if m.get_type() == "MISSION_ITEM":
            if m.frame in GLOBAL_FRAMES:
                x = deg_to_e7(m.x)
                y = deg_to_e7(m.y)
            else:
                x = _clip_i32(m.x)
                y = _clip_i32(m.y)
        else:
            x, y = int(m.x), int(m.y)
        return MissionItem(
            m.seq, m.frame, m.command, m.current, m.autocontinue,
            m.param1, m.param2, m.param3, m.param4, x, y, m.z, getattr(m, "mission_type", 0),
        )

    def to_int_msg(self, target_system: int, target_component: int):
        return mav.MAVLink_mission_item_int_message(
            target_system, target_component, self.seq, self.frame, self.command, self.current,
            self.autocontinue, self.param1, self.param2, self.param3, self.param4,
            self.x, self.y, self.z, self.mission_type,
        )

    def to_float_msg(self, target_system: int, target_component: int):
        if self.frame in GLOBAL_FRAMES:
            x, y = self.x / 1e7, self.y / 1e7
        else:
            x, y = float(self.x), float(self.y)
        return mav.MAVLink_mission_item_message(
            target_system, target_component, self.seq, self.frame, self.command, self.current,
            self.autocontinue, self.param1, self.param2, self.param3, self.param4,
            x, y, self.z, self.mission_type,
        )


def deg_to_e7(v: float) -> int:
    """Degrees as MISSION_ITEM_INT's x / y (degE7), clipped to int32."""
    if not math.isfinite(v):
        return 2**31 - 1  # invalid sentinel, rejected by validation (outside +-180 deg)
    return _clip_i32(round(v * 1e7))


def _clip_i32(v: float) -> int:
    if not math.isfinite(v):
        return 2**31 - 1
    return int(max(-(2**31), min(2**31 - 1, v)))


@dataclass(frozen=True)
class ValidationLimits:
    """What validation checks an item against."""

    u_max_mps: float
    max_dist_m: float
    max_alt_m: float
    home_alt_amsl_m: float
    horizontal_distance_m: Callable[[float, float], float]  # (lat, lon) deg -> metres from home


def validate_item(it: MissionItem, lim: ValidationLimits) -> Optional[tuple[int, str]]:
    """None if `it` can be flown; else (MAV_MISSION_RESULT, reason)."""
    if it.mission_type == mav.MAV_MISSION_TYPE_FENCE:
        allowed = FENCE_CMDS
    elif it.mission_type == mav.MAV_MISSION_TYPE_RALLY:
        allowed = RALLY_CMDS
    elif it.mission_type == mav.MAV_MISSION_TYPE_MISSION:
        allowed = NAV_CMDS | DO_CMDS
    else:
        return mav.MAV_MISSION_UNSUPPORTED, f"mission type {it.mission_type} unsupported"
    if it.command not in allowed:
        return mav.MAV_MISSION_UNSUPPORTED, f"item {it.seq}: command {it.command} unsupported"
    for i, p in enumerate((it.param1, it.param2, it.param3, it.param4)):
        if math.isinf(p):
            return mav.MAV_MISSION_INVALID_PARAM1 + i, f"item {it.seq}: param{i + 1} is infinite"
    if it.command in DO_CMDS:
        if it.command == mav.MAV_CMD_DO_CHANGE_SPEED:
            v = it.param2
            if not (v != v or v in (-1.0, -2.0) or 0.0 < v <= lim.u_max_mps):
                return mav.MAV_MISSION_INVALID_PARAM2, (
                    f"item {it.seq}: speed {v:g} m/s outside (0, {lim.u_max_mps:g}]")
        else:
            p1 = it.param1
            if not (p1 == p1 and 0 <= p1 < 256 and float(p1).is_integer()):
                return mav.MAV_MISSION_INVALID_PARAM1, f"item {it.seq}: formation index {p1} invalid"
        return None
    # positional items
    if it.command in (mav.MAV_CMD_NAV_RETURN_TO_LAUNCH,):
        return None
    if it.frame not in GLOBAL_FRAMES:
        return mav.MAV_MISSION_UNSUPPORTED_FRAME, f"item {it.seq}: frame {it.frame} unsupported (use 0, 3, 5, 6)"
    if not -900_000_000 <= it.x <= 900_000_000:
        return mav.MAV_MISSION_INVALID_PARAM5_X, f"item {it.seq}: latitude {it.x / 1e7} out of range"
    if not -1_800_000_000 <= it.y <= 1_800_000_000:
        return mav.MAV_MISSION_INVALID_PARAM6_Y, f"item {it.seq}: longitude {it.y / 1e7} out of range"
    if it.x != 0 or it.y != 0:
        d = lim.horizontal_distance_m(it.x / 1e7, it.y / 1e7)
        if d > lim.max_dist_m:
            return mav.MAV_MISSION_INVALID_PARAM5_X, (
                f"item {it.seq}: {d:.0f} m from home > ASH_MAX_DIST {lim.max_dist_m:.0f}")
    if it.command != mav.MAV_CMD_NAV_LAND and it.mission_type == mav.MAV_MISSION_TYPE_MISSION:
        if not math.isfinite(it.z):
            return mav.MAV_MISSION_INVALID_PARAM7, f"item {it.seq}: altitude {it.z} not finite"
        h = it.z if GLOBAL_FRAMES[it.frame] else it.z - lim.home_alt_amsl_m
        if not -100.0 <= h <= lim.max_alt_m:
            return mav.MAV_MISSION_INVALID_PARAM7, (
                f"item {it.seq}: altitude {h:.1f} m above home outside [-100, {lim.max_alt_m:g}]")
    if it.command in (mav.MAV_CMD_NAV_WAYPOINT, mav.MAV_CMD_NAV_LOITER_TIME, mav.MAV_CMD_NAV_LOITER_TURNS):
        if it.param1 == it.param1 and it.param1 < 0:
            return mav.MAV_MISSION_INVALID_PARAM1, f"item {it.seq}: param1 {it.param1:g} negative"
    if it.command == mav.MAV_CMD_NAV_WAYPOINT and it.param2 == it.param2 and it.param2 < 0:
        return mav.MAV_MISSION_INVALID_PARAM2, f"item {it.seq}: acceptance radius {it.param2:g} negative"
    return None


@dataclass
class _Upload:
    link: str
    sysid: int
    compid: int
    mission_type: int
    count: int
    items: list
    last_request_t: float
    retries: int = 0


class MissionServer:
    """The transfer side of the mission protocol. Wall-time timers read `link_now()`.
    `home_slot`: ArduPilot's numbering (slot 0 = home, airship_sitl.fc.home_slot); None: PX4's."""

    def __init__(
        self,
        outbox: Outbox,
        link_now: Callable[[], float],
        limits: Callable[[], ValidationLimits],
        on_commit: Callable[[int], None],
        on_set_current: Callable[[int], bool],
        *,
        item_timeout_s: float = 1.5,
        max_retries: int = 5,
        home_slot: Optional["HomeSlot"] = None,
    ) -> None:
        self.outbox = outbox
        self.link_now = link_now
        self.limits = limits
        self.on_commit = on_commit
        self.on_set_current = on_set_current
        self.item_timeout_s = item_timeout_s
        self.max_retries = max_retries
        self.home_slot = home_slot
        self.stored: dict[int, list[MissionItem]] = {0: [], 1: [], 2: []}
        self._upload: Optional[_Upload] = None
        self.uploads_aborted = 0
        self.last_abort_reason = ""

    @property
    def mission(self) -> list[MissionItem]:
        return self.stored[mav.MAV_MISSION_TYPE_MISSION]

    @property
    def upload_in_progress(self) -> bool:
        return self._upload is not None

    def _ack(self, link: str, sysid: int, compid: int, result: int, mission_type: int) -> None:
        self.outbox.send(link, mav.MAVLink_mission_ack_message(sysid, compid, result, mission_type))

    def _abort(self, result: Optional[int], reason: str) -> None:
        up = self._upload
        if up is None:
            return
        self._upload = None
        self.uploads_aborted += 1
        self.last_abort_reason = reason
        if result is not None:
            self._ack(up.link, up.sysid, up.compid, result, up.mission_type)
        self.outbox.statustext(mav.MAV_SEVERITY_WARNING, f"mission upload failed: {reason}", up.link)

    def _request(self, up: _Upload) -> None:
        # ArduPilot asks with the legacy MISSION_REQUEST (home_slot); PX4 with MISSION_REQUEST_INT.
        request = (mav.MAVLink_mission_request_message if self.home_slot is not None
                   else mav.MAVLink_mission_request_int_message)
        self.outbox.send(up.link, request(up.sysid, up.compid, len(up.items), up.mission_type))
        up.last_request_t = self.link_now()

    def _slot(self, mission_type: int) -> Optional["HomeSlot"]:
        """The home slot if this list has one."""
        hs = self.home_slot
        return hs if hs is not None and hs.applies(mission_type) else None

    def _stored_item(self, mission_type: int, seq: int) -> Optional[MissionItem]:
        """What a download of item `seq` answers; None: no such item. A home slot answers seq 0
        with the vehicle's home of the moment, also when the list is empty."""
        items = self.stored.get(mission_type)
        if items is None:
            return None
        hs = self._slot(mission_type)
        if hs is not None and seq == 0:
            return hs.item()
        return items[seq] if 0 <= seq < len(items) else None

    def handle(self, m, link: str) -> bool:
        """Process a mission-protocol message; True if it was one."""
        t = m.get_type()
        src, comp = m.get_srcSystem(), m.get_srcComponent()
        mtype = getattr(m, "mission_type", 0)
        if t == "MISSION_COUNT":
            up = self._upload
            if up is not None and (up.sysid, up.compid, up.link) != (src, comp, link):
                self._ack(link, src, comp, mav.MAV_MISSION_DENIED, mtype)
                return True
            self._upload = None
            if mtype not in self.stored:
                self._ack(link, src, comp, mav.MAV_MISSION_UNSUPPORTED, mtype)
            elif m.count > MAX_ITEMS:
                self._ack(link, src, comp, mav.MAV_MISSION_NO_SPACE, mtype)
            elif m.count == 0:
                self.stored[mtype] = []
                self._ack(link, src, comp, mav.MAV_MISSION_ACCEPTED, mtype)
                self.on_commit(mtype)
            else:
                self._upload = _Upload(link, src, comp, mtype, m.count, [], 0.0)
                self._request(self._upload)
            return True
        if t in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            up = self._upload
            if up is None or (up.sysid, up.compid, up.link) != (src, comp, link):
                # Item outside an upload (e.g. MAVProxy guided "current=2"): not supported here.
                self._ack(link, src, comp, mav.MAV_MISSION_DENIED, mtype)
                return True
            if m.seq != len(up.items):
                self._request(up)  # duplicate or out of order: ask again for the one we need
                return True
            item = replace(MissionItem.from_msg(m), mission_type=up.mission_type)
            home_slot = self._slot(up.mission_type) is not None and m.seq == 0
            err = None if home_slot else validate_item(item, self.limits())  # slot 0: home replaces it
            if err is not None:
                self._abort(err[0], err[1])
                return True
            up.items.append(item)
            up.retries = 0
            if len(up.items) < up.count:
                self._request(up)
            else:
                self._upload = None
                hs = self._slot(up.mission_type)
                self.stored[up.mission_type] = up.items if hs is None else hs.committed(up.items)
                self._ack(link, src, comp, mav.MAV_MISSION_ACCEPTED, up.mission_type)
                self.on_commit(up.mission_type)
            return True
        if t == "MISSION_REQUEST_LIST":
            items = self.stored.get(mtype)
            if items is None:
                self._ack(link, src, comp, mav.MAV_MISSION_UNSUPPORTED, mtype)
            else:
                self.outbox.send(link, mav.MAVLink_mission_count_message(src, comp, len(items), mtype))
            return True
        if t in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            item = self._stored_item(mtype, m.seq)
            if item is None:
                self._ack(link, src, comp, mav.MAV_MISSION_INVALID_SEQUENCE, mtype)
            elif t == "MISSION_REQUEST_INT":
                self.outbox.send(link, item.to_int_msg(src, comp))
            else:   # the legacy request is answered with the legacy item (float lat/lon)
                self.outbox.send(link, item.to_float_msg(src, comp))
            return True
        if t == "MISSION_CLEAR_ALL":
            if self._upload is not None:
                self._abort(None, "cleared")
            types = list(self.stored) if mtype == mav.MAV_MISSION_TYPE_ALL else [mtype]
            if any(ty not in self.stored for ty in types):
                self._ack(link, src, comp, mav.MAV_MISSION_UNSUPPORTED, mtype)
                return True
            for ty in types:
                self.stored[ty] = []
                self.on_commit(ty)
            self._ack(link, src, comp, mav.MAV_MISSION_ACCEPTED, mtype)
            return True
        if t == "MISSION_ACK":
            up = self._upload
            if up is not None and (up.sysid, up.compid, up.link) == (src, comp, link):
                self._abort(None, f"cancelled by the client (MISSION_ACK {m.type})")
            return True
        if t == "MISSION_SET_CURRENT":
            if not self.on_set_current(m.seq):
                self.outbox.statustext(mav.MAV_SEVERITY_WARNING, f"set current {m.seq}: no such item", link)
            return True
        return False

    def tick(self) -> None:
        """Run the upload retry / timeout timer (wall time)."""
        up = self._upload
        if up is None:
            return
        if self.link_now() - up.last_request_t >= self.item_timeout_s:
            if up.retries >= self.max_retries:
                self._abort(mav.MAV_MISSION_OPERATION_CANCELLED, f"timed out waiting for item {len(up.items)}")
            else:
                up.retries += 1
                self._request(up)


@dataclass(frozen=True)
class Event:
    """Something the sequencer reports: kind in {"reached", "formation", "landed", "complete",
    "current"}; seq of the item; value (formation index)."""

    kind: str
    seq: int
    value: float = 0.0


@dataclass
class SequencerContext:
    """What the sequencer needs from the vehicle to fly items (all SI, local NED)."""

    item_target_ned: Callable[[MissionItem, tuple[float, float, float]], tuple[float, float, float]]
    home_ned: tuple[float, float, float]
    acc_rad_m: float
    alt_rad_m: float
    cruise_mps: float
    land_speed_mps: float
    rtl_alt_m: float
    landed: Callable[[], bool]
    ground_speed_mps: Callable[[], float] = lambda: 0.0
    """ground speed as a fraction of the speed slow enough to start a landing descent (< 1: slow)"""
    min_acc_rad_m: float = 0.0
    """acceptance radii below this (what the vehicle can station-keep to) are raised to it"""
    goto: Callable[[tuple[float, float, float], float, Optional[float], bool, float], Reference] = (
        lambda tgt, speed, yaw, stop, acc: PositionTarget(tgt, yaw, speed))
    """goto(target p_ned, speed, yaw, stop there?, arrival radius) -> reference that flies there (core: heading/speed legs,
    station keeping near the target)."""


class MissionSequencer:
    """Flies a committed mission. `update(p_ned, t_s, ctx)` returns the reference for this step."""

    def __init__(self, first_seq: int = 0) -> None:
        self.items: list[MissionItem] = []
        self.lands = False
        """The mission has a NAV_LAND item (its judgement reads the live vehicle state)."""
        self.first_seq = first_seq
        self.current = first_seq
        self.state = mav.MISSION_STATE_NO_MISSION
        self.speed_mps: Optional[float] = None
        self._target: Optional[tuple[float, float, float]] = None
        self._arrived_t: Optional[float] = None
        self._phase = 0
        self._leg_from: Optional[tuple[float, float]] = None
        self._last_target: Optional[tuple[float, float]] = None
        self.events: list[Event] = []

    def load(self, items: list[MissionItem]) -> None:
        """A new mission: start over, not started."""
        self.items = list(items)
        self.lands = any(it.command == mav.MAV_CMD_NAV_LAND for it in self.items)
        self.current = min(self.first_seq, max(len(items) - 1, 0))
        self.state = mav.MISSION_STATE_NOT_STARTED if self._flyable() else mav.MISSION_STATE_NO_MISSION
        self.speed_mps = None
        self._last_target = None
        self._reset_item()
        self.events.append(Event("current", self.current))

    def _flyable(self) -> bool:
        return len(self.items) > self.first_seq

    def _reset_item(self) -> None:
        self._target = None
        self._arrived_t = None
        self._phase = 0
        self._leg_from = None

    @property
    def leg_from_ne(self) -> Optional[tuple[float, float]]:
        """Where the current item's leg starts (m, north/east): the previous positional item's
        target, or the vehicle's position when the mission set out toward it."""
        return self._leg_from

    def set_current(self, seq: int) -> bool:
        if not (self.first_seq <= seq < len(self.items)):
            return False
        self.current = seq
        if self.state == mav.MISSION_STATE_COMPLETE:
            self.state = mav.MISSION_STATE_PAUSED
        self._last_target = None   # a jump: the leg starts where the vehicle is
        self._reset_item()
        self.events.append(Event("current", seq))
        return True

    def start(self) -> bool:
        """Enter mission mode. A completed mission restarts from its first item."""
        if not self._flyable():
            return False
        if self.state == mav.MISSION_STATE_COMPLETE:
            self.current = self.first_seq
            self._last_target = None
            self._reset_item()
            self.speed_mps = None
            self.events.append(Event("current", self.current))
        self.state = mav.MISSION_STATE_ACTIVE
        return True

    def pause(self) -> None:
        if self.state == mav.MISSION_STATE_ACTIVE:
            self.state = mav.MISSION_STATE_PAUSED
            self._last_target = None   # resumed, the leg starts where the vehicle is then
            self._reset_item()

    @property
    def total(self) -> int:
        return len(self.items)

    def _advance(self, t_s: float) -> None:
        self.events.append(Event("reached", self.current))
        if self._target is not None:
            self._last_target = (self._target[0], self._target[1])
        self._reset_item()
        if self.current + 1 >= len(self.items):
            self.state = mav.MISSION_STATE_COMPLETE
            self.events.append(Event("complete", self.current))
        else:
            self.current += 1
            self.events.append(Event("current", self.current))

    def update(self, p_ned: tuple[float, float, float], t_s: float, ctx: SequencerContext) -> Optional[Reference]:
        """Reference for this step (None when not ACTIVE). Do-items are consumed in the same call."""
        if self.state != mav.MISSION_STATE_ACTIVE:
            return None
        last: Optional[Reference] = None
        for _ in range(len(self.items) + 1):  # do-items complete instantly; bound the loop
            if self.state != mav.MISSION_STATE_ACTIVE:
                return last
            it = self.items[self.current]
            if it.command == mav.MAV_CMD_DO_CHANGE_SPEED:
                v = it.param2
                if v == -2.0:
                    self.speed_mps = None
                elif v == v and v > 0:
                    self.speed_mps = v
                self._advance(t_s)
                continue
            if it.command == MAV_CMD_FORMATION_SWITCH:
                self.events.append(Event("formation", self.current, it.param1))
                self._advance(t_s)
                continue
            seq = self.current
            ref = self._fly(it, p_ned, t_s, ctx)
            if self.current == seq or self.state != mav.MISSION_STATE_ACTIVE:
                return ref
            last = ref  # advanced to a new item: fly (or consume) it in this same step
        return last

    def _fly(self, it: MissionItem, p, t_s: float, ctx: SequencerContext) -> Reference:
        speed = self.speed_mps or ctx.cruise_mps
        cmd = it.command
        if self._target is None:
            if cmd == mav.MAV_CMD_NAV_RETURN_TO_LAUNCH:
                h = ctx.home_ned
                self._target = (h[0], h[1], h[2] - ctx.rtl_alt_m)
            else:
                self._target = ctx.item_target_ned(it, p)
            if cmd == mav.MAV_CMD_NAV_LAND:
                self._target = (self._target[0], self._target[1], p[2])  # first go there level
            self._leg_from = self._last_target if self._last_target is not None else (p[0], p[1])
        tgt = self._target
        yaw = math.radians(it.param4) if cmd == mav.MAV_CMD_NAV_WAYPOINT and it.param4 == it.param4 else None
        dh = math.hypot(tgt[0] - p[0], tgt[1] - p[1])
        dv = abs(tgt[2] - p[2])
        acc = it.param2 if (cmd == mav.MAV_CMD_NAV_WAYPOINT and it.param2 == it.param2 and it.param2 > 0) else ctx.acc_rad_m
        acc = max(acc, ctx.min_acc_rad_m)
        if cmd == mav.MAV_CMD_NAV_LAND:
            if self._phase == 0:
                if dh <= ctx.acc_rad_m and ctx.ground_speed_mps() < 1.0:  # (speed / slow-enough speed)
                    self._phase = 1
                    self._target = (tgt[0], tgt[1], ctx.home_ned[2])
                return ctx.goto(self._target, speed, None, True, ctx.acc_rad_m)
            if ctx.landed():
                self.events.append(Event("landed", self.current))
                self._advance(t_s)
            return PositionTarget(self._target, None, ctx.land_speed_mps)
        if cmd == mav.MAV_CMD_NAV_TAKEOFF:
            # Reached at its altitude or above it: a takeoff never descends (as PX4), e.g. the
            # Takeoff item QGroundControl plans first, uploaded to an airship already aloft.
            arrived = dv <= ctx.alt_rad_m or p[2] <= tgt[2]
        elif cmd == mav.MAV_CMD_NAV_LOITER_TO_ALT:
            arrived = dh <= acc and dv <= ctx.alt_rad_m
        else:
            arrived = dh <= acc and dv <= ctx.alt_rad_m
            if not arrived and cmd == mav.MAV_CMD_NAV_WAYPOINT and dv <= ctx.alt_rad_m:
                arrived = self._passed(it, tgt, p, ctx)
        if arrived and self._arrived_t is None:
            self._arrived_t = t_s
            if cmd == mav.MAV_CMD_NAV_LOITER_UNLIM:
                self.events.append(Event("reached", self.current))
        if self._arrived_t is not None:
            hold = 0.0
            if cmd in (mav.MAV_CMD_NAV_WAYPOINT, mav.MAV_CMD_NAV_LOITER_TIME):
                hold = it.param1 if it.param1 == it.param1 else 0.0
            elif cmd == mav.MAV_CMD_NAV_LOITER_TURNS:
                r = abs(it.param3) if it.param3 == it.param3 and it.param3 != 0 else ctx.acc_rad_m
                turns = it.param1 if it.param1 == it.param1 else 1.0
                hold = turns * 2 * math.pi * r / max(speed, 0.1)
            elif cmd == mav.MAV_CMD_NAV_LOITER_UNLIM:
                hold = math.inf
            if t_s - self._arrived_t >= hold:
                self._advance(t_s)
            return PositionTarget(tgt, yaw, speed)
        return ctx.goto(tgt, speed, yaw, self._must_stop(it), acc)

    def _passed(self, it: MissionItem, tgt: tuple[float, float, float], p, ctx: SequencerContext) -> bool:
        """A waypoint flown through is passed, never orbited (airship_common.navigation.passed):
        beyond the corner's bisector toward the next positional item. One the vehicle stops at
        (the last, or with a hold time) is reached by its acceptance radius only: the station
        keeping brings the vehicle there, wind or not. No leg (its start on the target): never."""
        a = self._leg_from
        nxt = self.next_position(ctx, p)
        if a is None or nxt is None or self._must_stop(it) or math.hypot(tgt[0] - a[0], tgt[1] - a[1]) < 1.0 \
                or math.hypot(nxt[0] - tgt[0], nxt[1] - tgt[1]) < 1.0:
            return False
        chi_in = math.atan2(tgt[1] - a[1], tgt[0] - a[0])
        chi_out = math.atan2(nxt[1] - tgt[1], nxt[0] - tgt[0])
        return nav.passed((tgt[0], tgt[1]), chi_in, chi_out, p)

    def next_position(self, ctx: SequencerContext, p) -> Optional[tuple[float, float, float]]:
        """The target (m, NED) of the first positional item after the current one that has a
        position of its own (not "here", x = y = 0), None if none follows."""
        for it in self.items[self.current + 1:]:
            if it.command in (mav.MAV_CMD_NAV_WAYPOINT, mav.MAV_CMD_NAV_LOITER_UNLIM,
                              mav.MAV_CMD_NAV_LOITER_TIME, mav.MAV_CMD_NAV_LOITER_TURNS,
                              mav.MAV_CMD_NAV_LOITER_TO_ALT, mav.MAV_CMD_NAV_LAND):
                if it.x == 0 and it.y == 0:
                    return None
                return ctx.item_target_ned(it, p)
            if it.command in NAV_CMDS:
                return None
        return None

    def _must_stop(self, it: MissionItem) -> bool:
        """True unless `it` is a fly-through waypoint followed by another positional item."""
        if it.command != mav.MAV_CMD_NAV_WAYPOINT or (it.param1 == it.param1 and it.param1 > 0):
            return True
        return not any(n.command in NAV_CMDS for n in self.items[self.current + 1:])
