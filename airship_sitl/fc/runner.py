"""The run loop: puts a `FlightController` on its UDP links and drives it in real time (scaled by
--speedup) or in lockstep.

Pacing is pluggable (`Pacer`): `RealTimePacer` serves sockets until the next physics step is due
and returns the clock's sim time; `TickPacer` wraps any tick source with `wait_tick(timeout_s)`
/ `ack()` (airship_common.lockstep.LockstepClock, FreeRunningClock) and follows the lockstep
order: wait for tick -> drain sockets (-> `drained()` on two-phase ticks) -> step to the tick's
sim time -> send -> ack. `CompanionLockstep` makes the companion (the formation module) step
with the vehicle: the run loop steps tick k+1 only once the companion answered tick k.
"""

from __future__ import annotations

import logging
import select
import time
from typing import Any, Callable, Iterable, Optional, Protocol

from pymavlink.dialects.v20 import ardupilotmega as mav

from airship_common.clock import Clock
from airship_sitl.fc.core import FlightController
from airship_sitl.links.udp import UdpLink

log = logging.getLogger(__name__)


class Pacer(Protocol):
    def wait(self, io_wait: Callable[..., None]) -> float:
        """Block until the next step is due, serving I/O meanwhile through
        io_wait(timeout_s[, wake_socket]) (a wake socket ends the wait when readable); return the
        sim time (s) to advance to."""
        ...

    def done(self) -> None:
        """Called after the step's output was sent."""
        ...

    @property
    def held(self) -> bool:
        """The last wait stepped nothing: the clock is held (lockstep) or never is (real time)."""
        ...


class RealTimePacer:
    """Sim time from a clock that runs by itself (WallClock with its speedup)."""

    def __init__(self, clock: Clock, dt_s: float, speedup: float = 1.0, max_io_wait_s: float = 0.02) -> None:
        self.clock = clock
        self.dt_s = dt_s
        self.speedup = speedup
        self.max_io_wait_s = max_io_wait_s
        self._next_t = clock.now()

    def wait(self, io_wait: Callable[[float], None]) -> float:
        now = self.clock.now()
        wait_s = max(0.0, (self._next_t - now) / self.speedup)
        io_wait(min(wait_s, self.max_io_wait_s))
        now = self.clock.now()
        if now >= self._next_t:
            self._next_t = now + self.dt_s
        return now

    def done(self) -> None:
        pass

    @property
    def held(self) -> bool:
        return False


class TickPacer:
    """Sim time from a lockstep tick source (`wait_tick(timeout_s) -> t`, `ack()`, `now()`).

    With `timeout_s`, a wait that times out (the source raises `timeout_exc`) serves the sockets
    and returns the current sim time without acking, so heartbeats and replies keep flowing while
    the swarm's master is paused. A source with a `held` flag (LockstepClock: the master said it
    holds the clock) is not waited on while held: the sockets and the source's `wake_socket` are
    selected on together, so a ground station's exchange with a held swarm (mission upload, arm,
    mode) takes its round trips, not a `timeout_s` per request, and the next tick is seen at once.
    `ack_payload()`: bytes sent with each ack (the SITL's truth)."""

    def __init__(self, ticks: Any, timeout_s: Optional[float] = None,
                 timeout_exc: type[BaseException] = TimeoutError,
                 ack_payload: Optional[Callable[[], bytes]] = None) -> None:
        self.ticks = ticks
        self.timeout_s = timeout_s
        self.timeout_exc = timeout_exc
        self.ack_payload = ack_payload
        self._knows_holds = hasattr(ticks, "held") and hasattr(ticks, "wake_socket")
        self._ticked = False

    def wait(self, io_wait: Callable[..., None]) -> float:
        try:
            if self._knows_holds:
                t = self.ticks.wait_tick(self.timeout_s, held_timeout_s=0.0)
            else:
                t = self.ticks.wait_tick(self.timeout_s)
        except self.timeout_exc:
            self._ticked = False
            if self._knows_holds and self.ticks.held:
                # A request is answered when it comes, the next tick ends the wait.
                self.ticks.arm_wake()
                io_wait(self.timeout_s, self.ticks.wake_socket())
            else:
                io_wait(0.0)
            return self.ticks.now()
        self._ticked = True
        io_wait(0.0)
        drained = getattr(self.ticks, "drained", None)
        if drained is not None:  # two-phase ticks: inputs read, wait until sending is safe
            drained(None)
        return t

    def done(self) -> None:
        if self._ticked:
            self.ticks.ack(self.ack_payload() if self.ack_payload is not None else b"")
            self._ticked = False

    @property
    def held(self) -> bool:
        """The last wait timed out: the clock is held (or paused) and no tick was stepped."""
        return not self._ticked


class CompanionLockstep:
    """The companion steps in lockstep with the vehicle (SITL ``--companion-lockstep``,
    ``airship-autopilot --clock vehicle``).

    Every stepped tick k ends with a TIMESYNC request on the companion link (tc1 = 0, ts1 = the
    tick's sim time in ns), queued after the tick's telemetry, and the vehicle acknowledges
    tick k to the lockstep master only once the companion answered it (tc1 != 0, ts1 echoed):
    when the master has every ack of tick k, every companion's work of tick k is sent, as when
    the companions were participants of the master themselves, with two Zenoh messages fewer
    per companion and tick. What arrives meanwhile is read but handled at the next pass
    (``Runner``), when the modules' phase of the master handled it: the flight does not change.
    The companion is waited for once anything came from it on the link (airship-autopilot
    says hello with a HEARTBEAT before it declares itself present), not before; one that
    leaves a request unanswered for ``timeout_s`` of wall time (killed, hung) is not waited
    for again until it answers a request again (`heard`).
    """

    def __init__(self, link: str = "companion", timeout_s: float = 2.0) -> None:
        self.link = link
        self.timeout_s = timeout_s
        self.asked_ns: Optional[int] = None
        self.in_step = False
        """Something came from the companion since the last give-up: it is waited for."""
        self.answered_ns: Optional[int] = None
        """ts1 of the companion's newest answer (TIMESYNC, tc1 != 0)."""
        self.timeouts = 0

    def heard(self, m: Any) -> None:
        """A message from the companion: it is in step from now on; after a give-up only its
        answer to a request puts it back (a companion that talks but never answers, e.g. one
        on its own clock, costs one give-up, not one per message)."""
        answer = m.get_type() == "TIMESYNC" and m.tc1 != 0
        if answer:
            self.answered_ns = int(m.ts1)
        if self.timeouts == 0 or answer:
            self.in_step = True

    def ask(self, fc: FlightController, t_s: float) -> None:
        """Queue the request of the tick at sim time t_s (s), after its telemetry."""
        self.asked_ns = round(t_s * 1e9)
        fc.outbox.send(self.link, mav.MAVLink_timesync_message(0, self.asked_ns))

    def await_answer(self, collect: Callable[[float], None]) -> None:
        """Read the links (``collect(timeout_s)``, which hands every companion message to
        `heard`) until the companion answered the last request, if it is in step."""
        if self.asked_ns is None or not self.in_step:
            return
        deadline = time.monotonic() + self.timeout_s
        while self.answered_ns != self.asked_ns:
            left = deadline - time.monotonic()
            if left <= 0.0:
                self.in_step = False
                self.timeouts += 1
                log.warning("companion left the tick at t=%.2f s unanswered for %.1f s (wall): "
                            "not waited for until it answers again", self.asked_ns * 1e-9, self.timeout_s)
                return
            collect(left)


class Runner:
    """Owns the links of one FlightController and runs its loop until `stop()` returns True."""

    def __init__(self, fc: FlightController, links: Iterable[UdpLink], pacer: Pacer,
                 *, on_step: Optional[Callable[[FlightController], None]] = None,
                 companion: Optional[CompanionLockstep] = None) -> None:
        self.fc = fc
        self.links = {ln.name: ln for ln in links}
        missing = set(fc.links) - set(self.links)
        if missing:
            raise ValueError(f"flight controller links {sorted(missing)} have no socket")
        self.pacer = pacer
        self.on_step = on_step
        self.companion = companion
        self._socks = list(self.links.values())
        self._tlogs = [ln.codec.tlog for ln in self._socks if ln.codec.tlog is not None]
        self._deferred: list[tuple[Any, str]] = []   # read while the companion finished its tick

    def _handle(self, m: Any, link: str) -> None:
        if self.companion is not None and link == self.companion.link:
            self.companion.heard(m)
        try:
            self.fc.handle(m, link)
        except Exception:  # one bad message must never take the vehicle down
            log.exception("error handling %s on %s", m.get_type(), link)
            self.fc.counters["handler_errors"] = self.fc.counters.get("handler_errors", 0) + 1

    def _io(self, timeout_s: Optional[float], wake: Any = None, defer: bool = False) -> None:
        """Handle what was deferred, then serve the links that have data within timeout_s;
        `wake` (a socket): also return when it becomes readable. ``defer`` (the wait for the
        companion's answer): what is read is handled at the next call, in arrival order; only
        the companion hears its messages at once."""
        if self._deferred and not defer:
            deferred, self._deferred = self._deferred, []
            for m, name in deferred:
                self._handle(m, name)
        try:
            watched = self._socks if wake is None else [*self._socks, wake]
            ready, _, _ = select.select(watched, [], [], timeout_s)
        except (InterruptedError, OSError):
            ready = []
        for link in ready:
            if link is wake:
                continue
            for m in link.receive():
                if not defer:
                    self._handle(m, link.name)
                    continue
                if self.companion is not None and link.name == self.companion.link:
                    self.companion.heard(m)
                self._deferred.append((m, link.name))

    def flush(self) -> None:
        """Send what the flight controller queued: per link one batch (as few datagrams as fit),
        in queue order; a message for several links is packed once."""
        batches: dict[str, list[Any]] = {name: [] for name in self.links}
        for out in self.fc.drain():
            if out.link is None:
                for b in batches.values():
                    b.append(out.msg)
            else:
                b = batches.get(out.link)
                if b is not None:
                    b.append(out.msg)
        payloads: dict = {}
        for link in self._socks:
            link.send_batch(batches[link.name], payloads)

    def _count_errors(self) -> None:
        tot = {"rx_bad_crc": 0, "rx_malformed": 0, "rx_signature": 0, "rx_unknown_msgid": 0}
        for link in self._socks:
            c = link.codec.counters
            tot["rx_bad_crc"] += c.rx_bad_crc
            tot["rx_malformed"] += c.rx_malformed
            tot["rx_signature"] += c.rx_bad_signature + c.rx_unsigned_refused
            tot["rx_unknown_msgid"] += c.rx_unknown_msgid
        self.fc.comm_errors = tot

    def step_once(self) -> None:
        t = self.pacer.wait(self._io)
        stepped = self.companion is not None and not self.pacer.held
        self._count_errors()
        self.fc.advance_to(t)
        if self.on_step is not None:
            self.on_step(self.fc)
        if stepped:
            self.companion.ask(self.fc, t)
        self.flush()
        if stepped:
            self.companion.await_answer(lambda left: self._io(left, defer=True))
        # Before the ack: once the master has every ack of tick k, each .tlog holds all its
        # airship sent up to tick k (a test or the report reads it at once, no flush period to
        # wait out); while held, every reply is on disk in the pass that sent it.
        for tlog in self._tlogs:
            tlog.flush()
        self.pacer.done()

    def run(self, stop: Callable[[], bool]) -> None:
        while not stop():
            self.step_once()

    def close(self) -> None:
        self.flush()
        for link in self._socks:
            link.close()
