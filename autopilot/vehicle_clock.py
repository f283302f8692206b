"""The formation module's sim clock taken from its own vehicle (``airship-autopilot --clock vehicle``).

Against a SITL run with ``--clock lockstep --companion-lockstep`` (what the launcher starts), each
tick's telemetry on the companion link ends with a TIMESYNC request whose ts1 is the tick's sim
time in ns (airship_sitl.fc.runner.CompanionLockstep). ``wait_tick`` returns at that request,
with the tick's telemetry already read; ``ack`` answers it once the tick's setpoint is sent, and
the vehicle acknowledges the tick to the lockstep master only after the answer. The module is
then stepped by the swarm's one lockstep clock through its vehicle, a MAVLink request and answer
instead of its own Zenoh tick and ack (two Zenoh messages fewer per module and tick, and one
master round trip per tick instead of two: docs/transport.md, "Phases").
"""

from __future__ import annotations

import select
import time
from typing import Optional

from pymavlink import mavutil

from airship_common.bus import SwarmBus
from airship_common.lockstep import LEAVE_GRACE_S, ClockStopped, LockstepTimeout, LockstepWatcher
from autopilot.vehicle import VehicleLink


_END_POLL_S = 0.25
"""Wall s between looks at the master's presence while no tick comes (a held clock)."""


class VehicleTickTimeout(LockstepTimeout):
    """No tick from the vehicle within the wait's timeout (held clock, paused or gone vehicle)."""


class VehicleTickClock:
    """A lockstep tick source (airship_common.lockstep.TickSource) driven by the vehicle's
    TIMESYNC requests; needs a UDP vehicle link. With ``bus``, the run ends as a participant's
    does: ``wait_tick`` raises ClockStopped once the swarm's lockstep master, seen before, has
    been gone for LEAVE_GRACE_S (it stopped the run or vanished). ``tick_s``: the master's
    quantum; a tick's sim time is then k * tick_s, the float the master and the SITL have (the
    request's ns alone give t_k to the nearest ns, which a controller's dt would feel in the
    last bits), so the flight is the one the modules fly as the master's participants."""

    def __init__(self, vehicle: VehicleLink, bus: Optional[SwarmBus] = None,
                 tick_s: Optional[float] = None, hello_timeout_s: Optional[float] = None) -> None:
        if not isinstance(vehicle.conn, mavutil.mavudp):
            raise ValueError("--clock vehicle needs a UDP vehicle link (udpin:/udpout:)")
        self.vehicle = vehicle
        if hello_timeout_s is not None:
            self.hello(hello_timeout_s)
        self._t_s = 0.0
        self._asked_ns: Optional[int] = None
        self._watcher = None if bus is None else LockstepWatcher(bus, phase=None)
        self._ended_at: Optional[float] = None
        self.tick_s = tick_s

    def hello(self, timeout_s: float) -> None:
        """Wait (at most timeout_s of wall time) until the vehicle has been heard (its 1 Hz
        heartbeat reaches a fresh link), then send it a HEARTBEAT: a vehicle with
        --companion-lockstep waits for this companion's answer from its next tick on. Call
        before the module says it is present, so a swarm that starts ticking once every module
        is present steps each with its vehicle from the first tick. Raises TimeoutError."""
        v = self.vehicle
        deadline = time.monotonic() + timeout_s
        while not v.heard():
            left = deadline - time.monotonic()
            if left <= 0.0:
                raise TimeoutError(f"nothing from vehicle {v.sysid} within {timeout_s:.0f} s")
            select.select([v.conn.port], [], [], left)
            v.receive()
        v.tick_request_ns = None   # one queued before (a restart mid-run) is a tick gone by
        v.send_heartbeat()

    def now(self) -> float:
        """Sim time (s) of the latest tick (0 before the first)."""
        return self._t_s

    def wait_tick(self, timeout_s: Optional[float] = None) -> float:
        """Read the vehicle link until its next tick request; return the tick's sim time (s).
        Raises VehicleTickTimeout after ``timeout_s`` (None: wait forever)."""
        v = self.vehicle
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while True:
            v.receive()
            if v.tick_request_ns is not None:
                self._asked_ns, v.tick_request_ns = v.tick_request_ns, None
                if self.tick_s is None:
                    self._t_s = self._asked_ns * 1e-9
                else:
                    self._t_s = round(self._asked_ns * 1e-9 / self.tick_s) * self.tick_s
                v.hold_sends()   # the tick's sends and the answer go as one datagram (ack)
                return self._t_s
            now = time.monotonic()
            self._check_run(now)
            left = None if deadline is None else deadline - now
            if left is not None and left <= 0.0:
                raise VehicleTickTimeout(f"no tick from vehicle {v.sysid} within {timeout_s:.1f} s")
            if self._watcher is not None:
                left = _END_POLL_S if left is None else min(left, _END_POLL_S)
            select.select([v.conn.port], [], [], left)

    def _check_run(self, now: float) -> None:
        if self._watcher is None:
            return
        if not self._watcher.ended:
            self._ended_at = None
        elif self._ended_at is None:
            self._ended_at = now
        elif now - self._ended_at >= LEAVE_GRACE_S:
            raise ClockStopped(f"vehicle {self.vehicle.sysid}: the lockstep run is over")

    def drained(self, timeout_s: Optional[float] = None) -> None:
        """Nothing to wait for: the vehicle reads the module's output at its next tick."""

    def ack(self, payload: bytes = b"") -> None:
        """Answer the tick's request: everything of the tick is sent (call last)."""
        if self._asked_ns is not None:
            self.vehicle.answer_tick(self._asked_ns, self._t_s)
            self._asked_ns = None
        self.vehicle.send_held()

    def close(self) -> None:
        """Stop watching the master (the vehicle stops waiting for an unanswered tick after its
        timeout)."""
        if self._watcher is not None:
            self._watcher.close()
