"""The one sim clock of a swarm run: a lockstep master over Zenoh, or free-running wall time.

Lockstep (``--speedup K`` or ``--speedup max``): the launcher runs a ``LockstepMaster`` that
publishes tick k with sim time t_k = k * quantum_s and publishes tick k+1 only after every
registered participant acknowledged tick k. Each participant process runs::

    clock = LockstepClock(bus, "sitl-3")
    while True:
        t = clock.wait_tick()     # blocks until the next tick; t is its sim time (s)
        read_inputs()             # drain UDP sockets, take bus samples: all that peers sent in
                                  # tick k-1 is queued, nothing of tick k yet
        clock.drained()           # two-phase barrier: wait until every participant has read
        do_work_up_to(t)          # integrate, run control, send MAVLink (UDP/Zenoh) ...
        clock.ack()               # ... and only then acknowledge

Determinism (same scenario + seed = same flight) follows from the ordering argument in
docs/transport.md: whatever a participant sends before its ack is already queued at its receiver
when the next tick arrives there, and with the ``drained()`` barrier (two-phase ticks, the
default) nothing a peer sends for tick k can be read while inputs for tick k are collected.
``LockstepMaster(two_phase=False)`` halves the per-tick overhead for participants that do not
exchange messages with each other (or that tag them with the sim time and hold back early ones).
``phases=("sitl", "autopilot")`` steps each tick in groups, in that order: a participant joins
for one phase (``LockstepClock(..., phase="sitl")``) and gets that phase's ticks on
``clock/tick/<phase>``; the next phase's tick goes out when every participant of the previous one
acknowledged (docs/transport.md, "Phases").

Free-running (one process, no master): ``FreeRunningClock`` offers the same
``wait_tick``/``drained``/``ack``/``now`` API, pacing ticks against the wall clock
(airship_common.clock.WallClock).

Keys (under ``airswarm/<swarm>/clock/``): ``tick`` and ``tick/<phase>`` (master -> the
participants of a phase), ``ack/<name>`` (participant ->
master), ``member/<name>`` (participant liveliness token), ``master/<run id hex>`` (master
liveliness token).
"""

from __future__ import annotations

import logging
import math
import random
import re
import socket
import struct
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import zenoh

from airship_common.bus import QOS, SwarmBus, clock_key, undeclare_all
from airship_common.clock import WallClock

log = logging.getLogger(__name__)

# run_id (u64), tick index k (i64), t_k (s, f64), flags
_TICK = struct.Struct("<Qqdb")
# run_id (u64), tick index k (i64), flags
_ACK = struct.Struct("<Qqb")
# tick flags
_FLAG_STOP = 1
_FLAG_SEND = 2  # phase B of a two-phase tick: every participant drained, sending is safe
_FLAG_TWO_PHASE = 4  # on phase A: this tick has a phase B
_FLAG_ROLLCALL = 8  # not a tick: every participant answers JOIN for this run
_FLAG_HOLD = 16  # not a tick: the clock is held after tick k (all acked); tick k+1 comes later
# ack flags
_FLAG_LEAVE = 1
_FLAG_DRAINED = 2
_FLAG_JOIN = 4
RESEND_INITIAL_S = 0.05
RESEND_MAX_S = 1.0
"""While acks are outstanding (or participants are awaited at start: the roll call) the master
re-publishes the current message after 50 ms, then with doubling intervals up to 1 s. A
participant answers a copy of a message it already acknowledged by acking again, so a lost tick
or a lost ack costs one resend interval instead of the run."""
LEAVE_GRACE_S = 0.2
"""A vanished participant is declared lost this long after its liveliness DELETE unless its
LEAVE message arrives (or its token reappears, e.g. after a router hiccup) in the meantime."""
_NAME_RE = re.compile(r"^[A-Za-z0-9_\-.]+$")


class LockstepError(RuntimeError):
    """Base of lockstep failures."""


class LockstepTimeout(LockstepError):
    """Something the clock waited for did not come in time (the message says what)."""


class ParticipantLost(LockstepError):
    """A registered participant vanished (crash, kill, lease expiry) without leaving."""

    def __init__(self, name: str, tick: int):
        super().__init__(f"lockstep participant {name!r} lost while tick {tick} was outstanding")
        self.name = name
        self.tick = tick


class MasterLost(LockstepError):
    """The lockstep master vanished while a participant waited for a tick."""


class ClockStopped(LockstepError):
    """The master ended the run (``LockstepMaster.stop``); no more ticks will come."""


class TickSource(Protocol):
    """What a participant loop needs: the Clock protocol plus tick/ack."""

    def now(self) -> float:
        """Sim time (s) of the latest tick returned by wait_tick (t0 before the first)."""
        ...

    def wait_tick(self, timeout_s: float | None = None) -> float:
        """Block until the next tick; return its sim time (s)."""
        ...

    def drained(self, timeout_s: float | None = None) -> None:
        """Report that this tick's inputs are read; return when sending is safe."""
        ...

    def ack(self, payload: bytes = b"") -> None:
        """Report that the work up to the current tick's sim time is done."""
        ...

    def close(self) -> None: ...


def _check_phase(phase: str) -> str:
    if not isinstance(phase, str) or (phase and not _NAME_RE.match(phase)):
        raise ValueError(f"bad lockstep phase {phase!r}: letters, digits, '_', '-', '.' only")
    return phase


def tick_key(swarm_id: str, phase: str = "") -> str:
    """Key of the ticks of one phase: ``clock/tick`` (phase "") or ``clock/tick/<phase>``."""
    return clock_key(swarm_id, "tick", phase) if phase else clock_key(swarm_id, "tick")


def _check_name(name: str) -> str:
    if not isinstance(name, str) or not _NAME_RE.match(name):
        raise ValueError(f"bad participant name {name!r}: letters, digits, '_', '-', '.' only")
    return name


def _run_id_of(sample: zenoh.Sample) -> int | None:
    """The run id of a master's liveliness token ``.../master/<run id hex>`` (None: not one)."""
    try:
        return int(str(sample.key_expr).rsplit("/", 1)[-1], 16)
    except ValueError:
        return None


@dataclass(frozen=True)
class LockstepStats:
    """Counters of a master since its first tick."""

    ticks: int
    """Ticks fully acknowledged."""
    sim_time_s: float
    """Sim time of the last fully acknowledged tick (s)."""
    wall_time_s: float
    """Wall time from publishing tick 0 to the last full acknowledgement (s)."""
    achieved_speedup: float
    """sim_time_s / wall_time_s (inf before any wall time passed)."""
    behind_ticks: int
    """Ticks published later than their pacing deadline (finite speedup only)."""
    max_lag_s: float
    """Largest wall-time lag behind the pacing schedule (s)."""
    mean_round_trip_s: float
    """Mean wall time from publishing a tick to its last ack (s): the per-tick overhead plus
    the participants' work."""
    resent_messages: int
    """Tick messages re-published because acks were slow or lost."""
    mean_phase_s: dict[str, float] = field(default_factory=dict)
    """Per phase: mean wall time from publishing its tick message to its last ack (s)."""


class LockstepMaster:
    """Publishes the ticks of one swarm and waits for every participant's ack of each.

    ``participants_expected``: an int N (start when N participants registered) or a set of names
    (start when all of them registered). Participants that register later are waited for from the
    first tick published after their registration. ``speedup``: sim seconds per wall second, or
    None for as fast as possible.

    Data exchanged at the ticks (a co-simulation master's communication points): a
    participant's ``ack(payload)`` hands ``on_ack_payload(name, k, payload)`` its bytes (called
    on the receive thread before the ack counts, so keep it short); ``tick_payload(phase, k)``
    gives the bytes every participant of ``phase`` gets with its tick k (``tick_payload``
    attribute of LockstepClock). Payloads are opaque here.

    A participant that disappears without leaving (killed process: seen in ~10 ms; hung process:
    at the bus lease) makes ``step`` raise ParticipantLost, unless ``on_participant_lost(name,
    tick)`` is given, in which case the run continues without it. A participant that is alive but
    never acks makes ``step`` raise LockstepTimeout after ``ack_timeout_s``. After either error a
    further ``step()`` resumes waiting for the same tick.
    """

    def __init__(
        self,
        bus: SwarmBus,
        participants_expected: int | set[str],
        quantum_s: float,
        speedup: float | None = None,
        *,
        ack_timeout_s: float = 10.0,
        start_timeout_s: float = 30.0,
        on_participant_lost: Callable[[str, int], None] | None = None,
        on_behind: Callable[[float], None] | None = None,
        two_phase: bool = True,
        phases: Sequence[str] = ("",),
        tick_payload: Callable[[str, int], bytes] | None = None,
        on_ack_payload: Callable[[str, int, bytes], None] | None = None,
    ):
        if not quantum_s > 0.0 or not math.isfinite(quantum_s):
            raise ValueError(f"quantum_s must be positive and finite, got {quantum_s}")
        if speedup is not None and not speedup > 0.0:
            raise ValueError(f"speedup must be positive or None (as fast as possible): {speedup}")
        if isinstance(participants_expected, int):
            if participants_expected < 0:
                raise ValueError("participants_expected must be >= 0")
            self._expected_n, self._expected_names = participants_expected, frozenset[str]()
        else:
            self._expected_names = frozenset(_check_name(n) for n in participants_expected)
            self._expected_n = len(self._expected_names)
        self.bus = bus
        self.quantum_s = float(quantum_s)
        self.speedup = None if speedup is None else float(speedup)
        self.ack_timeout_s = float(ack_timeout_s)
        self.start_timeout_s = float(start_timeout_s)
        self.on_participant_lost = on_participant_lost
        self.on_behind = on_behind
        self.tick_payload = tick_payload
        self.on_ack_payload = on_ack_payload
        self.two_phase = bool(two_phase)
        self.phases = tuple(_check_phase(p) for p in phases)
        if not self.phases or len(set(self.phases)) != len(self.phases):
            raise ValueError(f"phases must be distinct and at least one: {phases!r}")
        self.run_id = random.getrandbits(63)

        self._cond = threading.Condition()
        self._members: set[str] = set()
        self._phase_of: dict[str, str] = {}
        self._tick_phases: list[str] = []
        self._phase_i = 0
        self._alive: set[str] = set()
        self._joined: set[str] = set()
        self._leaving: set[str] = set()
        self._lost: deque[str] = deque()
        self._vanished: dict[str, float] = {}
        self._acked: set[str] = set()
        self._required: set[str] = set()
        self._pending_k: int | None = None
        self._draining = False
        self._next_k = 0
        self._started = False
        self._closed = False

        self._wall0: float | None = None
        self._pace0: float | None = None
        self._t_publish = 0.0
        self._ticks_done = 0
        self._wall_last = 0.0
        self._behind = 0
        self._max_lag_s = 0.0
        self._rt_sum_s = 0.0
        self._t_phase = 0.0
        self._phase_sum_s: dict[str, float] = {}
        self._phase_n: dict[str, int] = {}
        self._resent = 0
        self._phase_msg = b""
        self._last_behind_log = -math.inf

        s = bus.session
        self._tick_pubs = {p: s.declare_publisher(tick_key(bus.swarm_id, p), **QOS) for p in self.phases}
        self._tick_pub = self._tick_pubs[self.phases[0]]
        self._ack_sub = s.declare_subscriber(
            clock_key(bus.swarm_id, "ack", "*"),
            zenoh.handlers.Callback(self._on_ack, indirect=False),
        )
        self._member_sub = s.liveliness().declare_subscriber(
            clock_key(bus.swarm_id, "member", "*"),
            zenoh.handlers.Callback(self._on_member, indirect=False),
            history=True,
        )
        self._rollcall = _TICK.pack(self.run_id, -1, 0.0, _FLAG_ROLLCALL)
        self._token = s.liveliness().declare_token(
            clock_key(bus.swarm_id, "master", f"{self.run_id:x}")
        )

    # -- zenoh callbacks (receive thread) ---------------------------------------------------

    def _on_member(self, sample: zenoh.Sample) -> None:
        name = str(sample.key_expr).rsplit("/", 1)[-1]
        with self._cond:
            if sample.kind == zenoh.SampleKind.PUT:
                self._alive.add(name)
                if name in self._joined:
                    self._members.add(name)
                self._leaving.discard(name)
                self._vanished.pop(name, None)
            else:
                self._alive.discard(name)
                was_member = name in self._members
                self._members.discard(name)
                if name in self._leaving:
                    self._leaving.discard(name)
                elif was_member:
                    # The token's DELETE may overtake the participant's last LEAVE put
                    # (declarations travel at a higher priority): decide after a grace period.
                    self._vanished[name] = time.monotonic()
            self._cond.notify_all()

    def _on_ack(self, sample: zenoh.Sample) -> None:
        payload = sample.payload.to_bytes()
        try:
            run_id, k, flags = _ACK.unpack_from(payload)
        except struct.error:
            return
        if run_id != self.run_id and not flags & _FLAG_LEAVE:
            return
        name = str(sample.key_expr).rsplit("/", 1)[-1]
        if (self.on_ack_payload is not None and len(payload) > _ACK.size and not flags
                and k == self._pending_k):
            self.on_ack_payload(name, k, payload[_ACK.size:])
        with self._cond:
            if flags & _FLAG_LEAVE:
                if self._vanished.pop(name, None) is None:
                    self._leaving.add(name)
                self._members.discard(name)
                self._joined.discard(name)
                self._required.discard(name)
            elif flags & _FLAG_JOIN:
                if name in self._joined:
                    return
                phase = payload[_ACK.size:].decode("ascii", "replace")
                if phase not in self.phases:
                    log.error("lockstep: %s joined for phase %r, this master ticks %s: ignored",
                              name, phase, list(self.phases))
                    return
                self._phase_of[name] = phase
                self._joined.add(name)
                if name in self._alive:
                    self._members.add(name)
            elif k == self._pending_k and bool(flags & _FLAG_DRAINED) == self._draining:
                self._acked.add(name)
                if not self._required <= self._acked:
                    return  # wake the stepping thread once, at the last ack
            self._cond.notify_all()

    # -- public API -------------------------------------------------------------------------

    @property
    def participants(self) -> frozenset[str]:
        """Names registered right now."""
        with self._cond:
            return frozenset(self._members)

    @property
    def tick_index(self) -> int:
        """Index of the last fully acknowledged tick (-1 before the first)."""
        return self._next_k - 1 if self._pending_k is None else self._pending_k - 1

    @property
    def wall_start_monotonic(self) -> float | None:
        """The pacing origin: time.monotonic() at which tick 0 was (or, after a
        ``rebase_pacing``, would have been) published; None before tick 0. With a speed-up K,
        tick k is due at origin + t_k / K."""
        return self._pace0 if self._pace0 is not None else self._wall0

    def rebase_pacing(self) -> None:
        """Call after holding the clock (not stepping it) for a while: the next tick is due at
        once and the ones after it at the speed-up from there, instead of catching up the held
        time as fast as possible. Stats (wall time, achieved speed-up) still count the hold."""
        self._pace0 = None

    def sim_time(self) -> float:
        """Sim time of the last fully acknowledged tick (s); 0 before the first."""
        return max(self.tick_index, 0) * self.quantum_s

    def wait_for_participants(self, timeout_s: float | None = None) -> frozenset[str]:
        """Block until the expected participants registered; returns the registered names."""
        timeout = self.start_timeout_s if timeout_s is None else timeout_s
        deadline = time.monotonic() + timeout
        self._put_all(self._rollcall)
        with self._cond:
            self._wait_until(
                self._start_condition,
                deadline,
                lambda: (
                    f"lockstep start: {len(self._members)} of {self._expected_n} participants "
                    f"registered after {timeout:.1f} s"
                    + (f"; missing {sorted(self._expected_names - self._members)}"
                       if self._expected_names - self._members else "")
                    + f"; registered {sorted(self._members)}"
                ),
                resend=self._rollcall,
            )
            self._lost.clear()
            self._started = True
            return frozenset(self._members)

    def step(self) -> float:
        """Publish the next tick, wait for all acks of it; returns its sim time (s)."""
        if self._closed:
            raise LockstepError("master is closed")
        if not self._started:
            self.wait_for_participants()
        if self._pending_k is None:
            self._publish_next()
        k = self._pending_k
        assert k is not None
        deadline = time.monotonic() + self.ack_timeout_s
        with self._cond:
            while True:
                if self._draining:
                    self._wait_acks(k, deadline, "drained")
                    self._draining = False
                    self._acked = set()
                    self._phase_msg = _TICK.pack(self.run_id, k, k * self.quantum_s, _FLAG_SEND)
                    self._put_unlocked(self._phase_msg)
                self._wait_acks(k, deadline, "ack")
                t_acked = time.monotonic()
                phase = self._tick_phases[self._phase_i]
                self._phase_sum_s[phase] = self._phase_sum_s.get(phase, 0.0) + t_acked - self._t_phase
                self._phase_n[phase] = self._phase_n.get(phase, 0) + 1
                if self._phase_i + 1 >= len(self._tick_phases):
                    break
                self._start_phase(self._phase_i + 1)
                self._t_phase = t_acked
                self._put_unlocked(self._phase_msg)
            self._pending_k = None
        now = time.monotonic()
        assert self._wall0 is not None
        self._ticks_done += 1
        self._wall_last = now - self._wall0
        self._rt_sum_s += now - self._t_publish
        return k * self.quantum_s

    def run_until(self, t_end_s: float) -> LockstepStats:
        """Step until the last acknowledged tick's sim time reaches ``t_end_s``; returns stats."""
        k_end = math.ceil(t_end_s / self.quantum_s - 1e-9)
        while self.tick_index < k_end:
            self.step()
        return self.stats()

    def stats(self) -> LockstepStats:
        """Counters so far."""
        ticks = self._ticks_done
        sim = max(self.tick_index, 0) * self.quantum_s
        wall = self._wall_last
        return LockstepStats(
            ticks=ticks,
            sim_time_s=sim,
            wall_time_s=wall,
            achieved_speedup=(sim / wall) if wall > 0 else math.inf,
            behind_ticks=self._behind,
            max_lag_s=self._max_lag_s,
            mean_round_trip_s=(self._rt_sum_s / ticks) if ticks else 0.0,
            mean_phase_s={p: self._phase_sum_s[p] / n for p, n in self._phase_n.items()},
            resent_messages=self._resent,
        )

    def hold(self) -> None:
        """Tell participants the clock is held after the last acknowledged tick (the caller
        does not step it for a while: a ground-station step). A participant waiting with
        ``held_timeout_s`` then stops waiting at once and serves its links until the next tick,
        instead of after its usual timeout. Nothing is sent while a tick is outstanding or before
        the first (a participant knows the run from its first tick)."""
        if self._closed or self._pending_k is not None or self._next_k == 0:
            return
        k = self._next_k - 1
        self._put_all(_TICK.pack(self.run_id, k, k * self.quantum_s, _FLAG_HOLD))

    def stop(self) -> None:
        """Tell participants the run is over (their wait_tick raises ClockStopped)."""
        if self._closed:
            return
        self._put_all(_TICK.pack(self.run_id, self._next_k, self._next_k * self.quantum_s,
                                 _FLAG_STOP))

    def close(self) -> None:
        """Undeclare the master's entities (participants see MasterLost). Does not call stop()."""
        if self._closed:
            return
        self._closed = True
        undeclare_all((self._token, self._member_sub, self._ack_sub, *self._tick_pubs.values()))

    def __enter__(self) -> LockstepMaster:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()

    # -- internals --------------------------------------------------------------------------

    def _start_condition(self) -> bool:
        if self._expected_names:
            return self._expected_names <= self._members
        return len(self._members) >= self._expected_n

    def _put_all(self, msg: bytes) -> None:
        """Publish a message every phase's participants get (roll call, stop)."""
        for pub in self._tick_pubs.values():
            pub.put(msg)

    def _put_unlocked(self, msg: bytes) -> None:
        """Publish with the condition released, so receive callbacks never wait on a put."""
        self._cond.release()
        try:
            self._tick_pub.put(msg)
        finally:
            self._cond.acquire()

    def _wait_acks(self, k: int, deadline: float, what: str) -> None:
        """Wait (condition held) until every required participant acked phase ``what`` of k;
        re-publish the phase message with backoff meanwhile (see RESEND_INITIAL_S)."""
        self._wait_until(
            lambda: self._required <= self._acked,
            deadline,
            lambda: (
                f"tick {k} (t={k * self.quantum_s:.3f} s): no {what} from "
                f"{sorted(self._required - self._acked)} within {self.ack_timeout_s:.1f} s"
            ),
            tick=k,
            resend=self._phase_msg,
        )

    def _wait_until(
        self,
        ready: Callable[[], bool],
        deadline: float,
        timeout_message: Callable[[], str],
        tick: int | None = None,
        resend: bytes | None = None,
    ) -> None:
        """Wait on the condition (held) until ``ready()``; lost participants are handled first
        while a ``tick`` is outstanding; ``resend`` is re-published with backoff."""
        resend_every = RESEND_INITIAL_S
        next_resend = time.monotonic() + resend_every
        while True:
            now = time.monotonic()
            if resend is not None and now >= next_resend and not ready():
                self._resent += 1
                self._put_unlocked(resend)
                resend_every = min(2.0 * resend_every, RESEND_MAX_S)
                next_resend = now + resend_every
            for name, t_gone in list(self._vanished.items()):
                if now - t_gone >= LEAVE_GRACE_S:
                    del self._vanished[name]
                    self._required.discard(name)
                    self._lost.append(name)
            if tick is not None:
                self._handle_lost(tick)
            if ready():
                return
            left = deadline - now
            if left <= 0:
                raise LockstepTimeout(timeout_message())
            if self._vanished:
                left = min(left, LEAVE_GRACE_S - (now - min(self._vanished.values())) + 1e-3)
            if resend is not None:
                left = min(left, next_resend - now)
            self._cond.wait(max(left, 0.0))

    def _handle_lost(self, k: int) -> None:
        """Called with the condition held."""
        while self._lost:
            name = self._lost.popleft()
            if self.on_participant_lost is None:
                raise ParticipantLost(name, k)
            self._cond.release()
            try:
                self.on_participant_lost(name, k)
            finally:
                self._cond.acquire()

    def _publish_next(self) -> None:
        k = self._next_k
        t_k = k * self.quantum_s
        if self._wall0 is None:
            self._wall0 = self._pace0 = time.monotonic()
        elif self._pace0 is None:   # re-anchored (rebase_pacing): this tick is on time
            self._pace0 = time.monotonic() - t_k / (self.speedup or math.inf)
        elif self.speedup is not None:
            due = self._pace0 + t_k / self.speedup
            now = time.monotonic()
            if now < due:
                time.sleep(due - now)
            else:
                lag = now - due
                self._max_lag_s = max(self._max_lag_s, lag)
                # One quantum of slack: a tick is "behind" only if it misses its slot entirely.
                if lag > self.quantum_s / self.speedup:
                    self._behind += 1
                    if self.on_behind is not None:
                        self.on_behind(lag)
                    if now - self._last_behind_log > 5.0:
                        self._last_behind_log = now
                        log.warning(
                            "lockstep behind schedule by %.3f s at t=%.2f s (speedup %.1f asked)",
                            lag, t_k, self.speedup,
                        )
        with self._cond:
            present = {self._phase_of[m] for m in self._members}
            self._tick_phases = [p for p in self.phases if p in present] or [self.phases[0]]
            self._pending_k = k
            self._next_k = k + 1
            self._start_phase(0)
        self._t_publish = self._t_phase = time.monotonic()
        self._tick_pub.put(self._phase_msg)

    def _start_phase(self, i: int) -> None:
        """(condition held) Make phase i of the pending tick current: its participants are the
        required set, its publisher the one resends go to; the message is in ``_phase_msg``."""
        k = self._pending_k
        assert k is not None
        phase = self._tick_phases[i]
        self._phase_i = i
        self._required = {m for m in self._members if self._phase_of[m] == phase}
        self._acked = set()
        self._draining = self.two_phase
        self._tick_pub = self._tick_pubs[phase]
        self._phase_msg = _TICK.pack(self.run_id, k, k * self.quantum_s,
                                     _FLAG_TWO_PHASE if self.two_phase else 0)
        if self.tick_payload is not None:
            self._phase_msg += self.tick_payload(phase, k)


class LockstepClock:
    """A participant's sim clock, driven by a LockstepMaster (an airship_common.clock.Clock).

    Loop: ``t = wait_tick()``; read inputs (drain sockets, take bus samples); ``drained()``;
    compute and send outputs up to t; ``ack()``. With a two-phase master (the default),
    ``drained()`` blocks until every participant has read its inputs, so nothing sent for tick k
    can be read by a peer still collecting its inputs for tick k; with a one-phase master it
    returns at once. ``ack()`` calls ``drained()`` itself if it was not called.

    ``name`` must be unique in the swarm (e.g. ``sitl-3``, ``autopilot-3``). Registration happens
    in the constructor; ``close()`` leaves cleanly (the master stops waiting for this
    participant without treating it as lost).
    """

    def __init__(self, bus: SwarmBus, name: str, *, t0_s: float = 0.0, phase: str = ""):
        self.bus = bus
        self.name = _check_name(name)
        self.phase = _check_phase(phase)
        self._cond = threading.Condition()
        self._pending: deque[tuple[int, int, float, int, bytes]] = deque()
        self._t_s = float(t0_s)
        self._k: int | None = None
        self._run_id: int | None = None
        self._acked = True
        self._drained = True
        self._masters: set[int] = set()
        self._master_lost_at: float | None = None
        self._stopped = False
        self._closed = False
        self._held_after: tuple[int, int] | None = None
        # Readable once a message is queued after arm_wake(): a process that serves sockets
        # while held selects on it with them (TickPacer) instead of polling for the tick.
        self._wake_r, self._wake_w = socket.socketpair()
        self._wake_r.setblocking(False)
        self._wake_w.setblocking(False)
        self._wake_armed = False
        self.ticks_seen = 0
        """Ticks returned by wait_tick."""
        self.tick_payload = b""
        """What the master sent with the current tick (LockstepMaster ``tick_payload``)."""
        self._ack_payload = b""
        self.gaps = 0
        """Times a tick index was skipped (only expected when joining a run already going)."""

        s = bus.session
        self._ack_pub = s.declare_publisher(clock_key(bus.swarm_id, "ack", self.name), **QOS)
        self._tick_sub = s.declare_subscriber(
            tick_key(bus.swarm_id, self.phase),
            zenoh.handlers.Callback(self._on_tick, indirect=False),
        )
        self._master_sub = s.liveliness().declare_subscriber(
            clock_key(bus.swarm_id, "master", "*"),
            zenoh.handlers.Callback(self._on_master, indirect=False),
            history=True,
        )
        # Declared last: once the master sees the token, our tick subscription is in place
        # at the router (same link, declared before).
        self._token = s.liveliness().declare_token(clock_key(bus.swarm_id, "member", self.name))

    def _on_tick(self, sample: zenoh.Sample) -> None:
        payload = sample.payload.to_bytes()
        try:
            tick = _TICK.unpack_from(payload)
        except struct.error:
            return
        if tick[3] & _FLAG_ROLLCALL:
            self._join(tick[0])
            return
        if tick[3] & _FLAG_HOLD:
            with self._cond:
                self._held_after = (tick[0], tick[1])
                self._cond.notify_all()
            return
        with self._cond:
            self._pending.append((*tick, payload[_TICK.size:]))
            self._cond.notify_all()
            if self._wake_armed:
                self._wake_armed = False
                try:
                    self._wake_w.send(b"\0")
                except OSError:   # full or closed: the waiter wakes at its timeout instead
                    pass

    def _on_master(self, sample: zenoh.Sample) -> None:
        run_id = _run_id_of(sample)
        if run_id is None:
            return
        with self._cond:
            if sample.kind == zenoh.SampleKind.PUT:
                self._masters.add(run_id)
                if run_id == self._run_id:
                    self._master_lost_at = None
            else:
                self._masters.discard(run_id)
                if run_id == self._run_id:
                    self._master_lost_at = time.monotonic()
            self._cond.notify_all()
        if sample.kind == zenoh.SampleKind.PUT:
            self._join(run_id)

    def _join(self, run_id: int) -> None:
        """Register with the master of ``run_id`` (idempotent; a token alone is not enough, since
        a new master's history can still list tokens of participants already gone)."""
        if self._closed:
            return
        try:
            self._ack_pub.put(_ACK.pack(run_id, -1, _FLAG_JOIN) + self.phase.encode("ascii"))
        except zenoh.ZError:
            pass

    def now(self) -> float:
        """Sim time (s) of the latest tick returned by wait_tick (t0_s before the first)."""
        return self._t_s

    @property
    def tick_index(self) -> int | None:
        """Index of the current tick (None before the first)."""
        return self._k

    @property
    def held(self) -> bool:
        """The master said it holds the clock after this participant's current (acked) tick
        and no newer tick has come yet (LockstepMaster.hold)."""
        with self._cond:
            return self._is_held()

    def wake_socket(self) -> socket.socket:
        """Becomes readable when a message arrives after ``arm_wake()`` (select on it)."""
        return self._wake_r

    def arm_wake(self) -> None:
        """Make the next queued message (a tick, the stop) wake ``wake_socket``; one already
        queued wakes it at once. Drains an earlier wake-up."""
        try:
            while self._wake_r.recv(64):
                pass
        except (BlockingIOError, OSError):
            pass
        with self._cond:
            if self._pending:
                self._wake_w.send(b"\0")
            else:
                self._wake_armed = True

    def _is_held(self) -> bool:
        return self._acked and not self._pending and self._held_after == (self._run_id, self._k)

    def wait_tick(self, timeout_s: float | None = None, held_timeout_s: float | None = None) -> float:
        """Block until the next tick; return its sim time (s).

        Raises LockstepError if the previous tick was not acked, LockstepTimeout after
        ``timeout_s`` (None: wait forever) or, while the master holds the clock (``held``),
        after ``held_timeout_s`` (None: as without a hold), MasterLost if the master vanished,
        ClockStopped when the master ended the run.
        """
        if not self._acked:
            raise LockstepError(f"{self.name}: ack() tick {self._k} before waiting for the next")
        now = time.monotonic()
        deadline = None if timeout_s is None else now + timeout_s
        held_deadline = None if held_timeout_s is None else now + held_timeout_s
        while True:
            run_id, k, t_k, flags, data = self._next_message(deadline, timeout_s, "tick", held_deadline)
            is_current = run_id == self._run_id and k == self._k
            if is_current:
                self._send_ack(0)  # a copy of the tick we acked: our ack may have been lost
                continue
            if flags & _FLAG_SEND:
                continue  # phase B of a tick whose phase A came before we joined: not ours
            if run_id == self._run_id and self._k is not None and k < self._k:
                continue  # a late copy of an older tick
            break
        if run_id != self._run_id:
            with self._cond:
                self._run_id = run_id
                self._master_lost_at = None
        elif self._k is not None and k != self._k + 1:
            self.gaps += 1
        self._k = k
        self._t_s = t_k
        self.tick_payload = data
        self._ack_payload = b""
        self._acked = False
        self._drained = not flags & _FLAG_TWO_PHASE
        self.ticks_seen += 1
        return t_k

    def drained(self, timeout_s: float | None = None) -> None:
        """Report that this tick's inputs are read; block until sending is safe (two-phase)."""
        if self._acked or self._k is None or self._run_id is None:
            raise LockstepError(f"{self.name}: drained() outside a tick")
        if self._drained:
            return
        self._send_ack(_FLAG_DRAINED)
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while True:
            run_id, k, _t, flags, _data = self._next_message(deadline, timeout_s, "send phase")
            if run_id == self._run_id and k == self._k:
                if flags & _FLAG_SEND:
                    break
                self._send_ack(_FLAG_DRAINED)  # a copy of phase A: our drained may be lost
        self._drained = True

    def ack(self, payload: bytes = b"") -> None:
        """Acknowledge the current tick; send everything meant for this tick before calling.
        ``payload``: bytes for the master's ``on_ack_payload`` (sent again with a repeated ack)."""
        if self._acked or self._k is None or self._run_id is None:
            raise LockstepError(f"{self.name}: no tick to ack")
        if not self._drained:
            self.drained()
        self._acked = True
        self._ack_payload = bytes(payload)
        self._send_ack(0)

    def _send_ack(self, flags: int) -> None:
        assert self._run_id is not None and self._k is not None
        msg = _ACK.pack(self._run_id, self._k, flags)
        self._ack_pub.put(msg + self._ack_payload if flags == 0 else msg)

    def _next_message(
        self, deadline: float | None, timeout_s: float | None, what: str,
        held_deadline: float | None = None,
    ) -> tuple[int, int, float, int, bytes]:
        with self._cond:
            while not self._pending:
                if self._stopped:
                    raise ClockStopped(f"{self.name}: the lockstep run is over")
                now = time.monotonic()
                # The master's token DELETE can overtake its last tick (e.g. the stop):
                # give queued data the same grace the master gives a participant's LEAVE.
                if self._master_lost_at is not None and now - self._master_lost_at >= LEAVE_GRACE_S:
                    raise MasterLost(f"{self.name}: lockstep master vanished at tick {self._k}")
                if self._closed:
                    raise LockstepError(f"{self.name}: clock is closed")
                left = 0.5 if deadline is None else deadline - now
                if deadline is not None and left <= 0:
                    raise LockstepTimeout(
                        f"{self.name}: no {what} within {timeout_s:.1f} s (tick {self._k})"
                    )
                if self._master_lost_at is not None:
                    left = min(left, LEAVE_GRACE_S - (now - self._master_lost_at) + 1e-3)
                if held_deadline is not None and self._is_held():
                    if now >= held_deadline:
                        raise LockstepTimeout(f"{self.name}: the clock is held after tick {self._k}")
                    left = min(left, held_deadline - now)
                self._cond.wait(max(left, 0.0))
            msg = self._pending.popleft()
        if msg[3] & _FLAG_STOP:
            self._stopped = True
            raise ClockStopped(f"{self.name}: the lockstep run is over")
        return msg

    def close(self) -> None:
        """Leave the run cleanly and undeclare everything."""
        if self._closed:
            return
        with self._cond:
            self._closed = True
            self._cond.notify_all()
        try:
            # The master accepts a leave whatever its run id (we may not have seen a tick yet).
            self._ack_pub.put(_ACK.pack(self._run_id or 0, -1, _FLAG_LEAVE))
        except zenoh.ZError:
            pass
        undeclare_all((self._token, self._master_sub, self._tick_sub, self._ack_pub))
        self._wake_r.close()
        self._wake_w.close()

    def __enter__(self) -> LockstepClock:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()


class LockstepWatcher:
    """Follows a swarm's lockstep clock without taking part in it: the sim time of the latest
    tick, whether a master is running, whether given participants are on the bus. For the launcher of a
    host that runs airships but not the clock (bus.hosts): its status table and its end.

    ``phase``: whose ticks to read for the sim time (the first phase of the master's); None:
    no ticks (one message less per tick), only the master's and the members' presence.
    """

    def __init__(self, bus: SwarmBus, phase: str | None = ""):
        self.bus = bus
        self._cond = threading.Condition()
        self._t_s = 0.0
        self._ticks = 0
        self._masters: set[int] = set()
        self._members: set[str] = set()
        self._master_seen = False
        self._stopped = False
        s = bus.session
        self._tick_sub = None if phase is None else s.declare_subscriber(
            tick_key(bus.swarm_id, _check_phase(phase)),
            zenoh.handlers.Callback(self._on_tick, indirect=False),
        )
        self._master_sub = s.liveliness().declare_subscriber(
            clock_key(bus.swarm_id, "master", "*"),
            zenoh.handlers.Callback(self._on_master, indirect=False),
            history=True,
        )
        self._member_sub = s.liveliness().declare_subscriber(
            clock_key(bus.swarm_id, "member", "*"),
            zenoh.handlers.Callback(self._on_member, indirect=False),
            history=True,
        )

    def _on_tick(self, sample: zenoh.Sample) -> None:
        try:
            _run, k, t_k, flags = _TICK.unpack_from(sample.payload.to_bytes())
        except struct.error:
            return
        with self._cond:
            if flags & _FLAG_STOP:
                self._stopped = True
            elif not flags & (_FLAG_ROLLCALL | _FLAG_HOLD | _FLAG_SEND) and t_k >= self._t_s:
                self._t_s = t_k
                self._ticks += 1
            self._cond.notify_all()

    def _on_master(self, sample: zenoh.Sample) -> None:
        run_id = _run_id_of(sample)
        if run_id is None:
            return
        with self._cond:
            if sample.kind == zenoh.SampleKind.PUT:
                self._masters.add(run_id)
                self._master_seen = True
            else:
                self._masters.discard(run_id)
            self._cond.notify_all()

    def _on_member(self, sample: zenoh.Sample) -> None:
        name = str(sample.key_expr).rsplit("/", 1)[-1]
        with self._cond:
            if sample.kind == zenoh.SampleKind.PUT:
                self._members.add(name)
            else:
                self._members.discard(name)
            self._cond.notify_all()

    def sim_time(self) -> float:
        """Sim time (s) of the latest tick seen (0 before the first)."""
        with self._cond:
            return self._t_s

    @property
    def ticks_seen(self) -> int:
        with self._cond:
            return self._ticks

    @property
    def master_running(self) -> bool:
        """Whether a master's liveliness token is present."""
        with self._cond:
            return bool(self._masters)

    @property
    def ended(self) -> bool:
        """Whether the run this watcher saw is over: its master stopped it or vanished."""
        with self._cond:
            return self._stopped or (self._master_seen and not self._masters)

    @property
    def vanished(self) -> bool:
        """Whether the master's token went without a stop (LockstepMaster.stop) before it."""
        with self._cond:
            return self._master_seen and not self._masters and not self._stopped

    def wait_for_members(self, names: set[str], timeout_s: float) -> frozenset[str]:
        """Block until every name in ``names`` has its token; returns the missing ones on timeout
        (empty when all came)."""
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while True:
                missing = frozenset(names - self._members)
                left = deadline - time.monotonic()
                if not missing or left <= 0:
                    return missing
                self._cond.wait(min(left, 0.5))

    def close(self) -> None:
        undeclare_all(e for e in (self._tick_sub, self._master_sub, self._member_sub) if e is not None)


class FreeRunningClock:
    """Ticks every ``quantum_s`` of sim time paced against wall time x ``speedup``; no master.

    For a single process flying alone in real time (or a fixed speed-up). Same loop as with a
    LockstepClock; ``ack`` does nothing. If the work overruns, ``wait_tick`` returns the latest
    tick that is already due (skipping the missed ones, counted in ``overruns``) so sim time keeps
    following wall time.
    """

    def __init__(self, quantum_s: float, speedup: float = 1.0, t0_s: float = 0.0):
        if not quantum_s > 0.0:
            raise ValueError(f"quantum_s must be positive, got {quantum_s}")
        self.quantum_s = float(quantum_s)
        self._wall = WallClock(speedup=speedup, t0_s=t0_s)
        self._t0_s = float(t0_s)
        self._k = -1
        self._t_s = float(t0_s)
        self.overruns = 0
        """Ticks skipped because the work took longer than a quantum."""

    def now(self) -> float:
        """Sim time (s) of the latest tick returned by wait_tick (t0_s before the first)."""
        return self._t_s

    def wait_tick(self, timeout_s: float | None = None) -> float:
        """Sleep until the next tick is due; return its sim time (s). ``timeout_s`` is unused
        (the next tick is always at most one quantum / speedup away)."""
        due_k = math.floor((self._wall.now() - self._t0_s) / self.quantum_s + 1e-9)
        if due_k > self._k + 1:
            self.overruns += due_k - (self._k + 1)
            k = due_k
        else:
            k = self._k + 1
            wait_s = (self._t0_s + k * self.quantum_s - self._wall.now()) / self._wall.speedup
            if wait_s > 0:
                time.sleep(wait_s)
        self._k = k
        self._t_s = self._t0_s + k * self.quantum_s
        return self._t_s

    def drained(self, timeout_s: float | None = None) -> None:
        """Nothing to wait for without a master."""

    tick_payload = b""
    """No master, nothing sent with the ticks."""

    def ack(self, payload: bytes = b"") -> None:
        """Nothing to acknowledge without a master."""

    def close(self) -> None:
        """Nothing to release."""


def drain_datagrams(sock: socket.socket, max_bytes: int = 65535) -> list[tuple[bytes, object]]:
    """Read every datagram queued on ``sock`` right now without blocking: [(data, addr), ...].

    Call at tick start, after wait_tick: with the ordering argument this yields exactly what
    peers sent before acknowledging the previous tick.
    """
    out: list[tuple[bytes, object]] = []
    while True:
        try:
            out.append(sock.recvfrom(max_bytes, socket.MSG_DONTWAIT))
        except (BlockingIOError, InterruptedError):
            return out
