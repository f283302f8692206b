"""The formation module's Zenoh side: its airship's position samples out, its leaders' in, the
formation set and the active formation, presence.

Position samples are stamped with the publishing module's tick (sim ms, SwarmBus.publish_mavlink)
and a module publishes one every tick, empty when its vehicle sent nothing new. Callbacks only
queue. The module takes the queues at the start of a tick (``take``: in lockstep exactly what was
sent in earlier ticks) and, in the work phase, may wait for its leader's sample of the current
tick (``wait_sample`` then ``take_samples``): that sample is published by the leader at the start
of the leader's own work phase of the same tick, so the follower acts on it at once instead of
one tick later (docs/transport.md, "Formation loop").
"""

from __future__ import annotations

import json
import threading
import time
from collections import deque
from collections.abc import Iterable
from typing import Optional

from airship_common.bus import STAMPLESS, SwarmBus, Subscription, stamp_of, swarm_prefix
from autopilot.formation_set import ack_key

def status_key(swarm_id: str, airship_id: int | str) -> str:
    return f"{swarm_prefix(swarm_id)}/status/{airship_id}"


class FormationTransport:
    """Queues of what arrived from the swarm, and the module's outputs.

    Position samples of every airship this module may follow (``watch``; the leaders of all
    formations of the set, subscribed to when the set arrives so a formation switch does not wait
    for a new subscription to reach the router) are queued per airship as (stamp, frames).
    """

    def __init__(self, bus: SwarmBus, airship_id: int) -> None:
        self.bus = bus
        self.airship_id = airship_id
        self._cond = threading.Condition()
        self._samples: dict[int, deque[tuple[int, bytes]]] = {}
        self._newest: dict[int, int] = {}
        self._present: set[int] = set()
        self._sets: deque[bytes] = deque(maxlen=8)
        self._active: deque[tuple[int, int, int]] = deque(maxlen=64)
        self._presence: deque[tuple[int, bool]] = deque(maxlen=256)
        self._peer_subs: dict[int, Subscription] = {}
        self._leader_id: Optional[int] = None
        bus.declare_presence(airship_id)
        self._subs = [
            bus.subscribe_formation_set(self._on_set),
            bus.subscribe_active_formation(self._on_active, stamped=True),
            bus.watch_presence(self._on_presence),
        ]
        self._ack_pub = bus.session.declare_publisher(ack_key(bus.swarm_id, airship_id))
        self._status_pub = bus.session.declare_publisher(status_key(bus.swarm_id, airship_id))

    # -- callbacks (zenoh threads) ----------------------------------------------------------

    def _on_set(self, payload: bytes) -> None:
        with self._cond:
            self._sets.append(bytes(payload))

    def _on_active(self, index: int, seq: int, stamp: int) -> None:
        with self._cond:
            self._active.append((index, seq, stamp))

    def _on_presence(self, sysid: int, alive: bool) -> None:
        with self._cond:
            self._presence.append((sysid, alive))
            if alive:
                self._present.add(sysid)
            else:
                self._present.discard(sysid)
            self._cond.notify_all()

    def _on_sample(self, sysid: int, frames: bytes, stamp: Optional[int]) -> None:
        st = STAMPLESS if stamp is None else int(stamp)
        with self._cond:
            q = self._samples.get(sysid)
            if q is None:
                return  # unwatched between the callback's dispatch and here
            q.append((st, bytes(frames)))
            if st > self._newest.get(sysid, STAMPLESS):
                self._newest[sysid] = st
            self._cond.notify_all()

    # -- subscriptions ----------------------------------------------------------------------

    def watch(self, ids: Iterable[int]) -> None:
        """Receive the position samples of exactly these airships (plus the current leader)."""
        want = {int(i) for i in ids if int(i) != self.airship_id}
        if self._leader_id is not None:
            want.add(self._leader_id)
        for sysid in sorted(set(self._peer_subs) - want):
            self._peer_subs.pop(sysid).close()
            with self._cond:
                self._samples.pop(sysid, None)
                self._newest.pop(sysid, None)
        for sysid in sorted(want - set(self._peer_subs)):
            with self._cond:
                self._samples[sysid] = deque(maxlen=256)
            self._peer_subs[sysid] = self.bus.subscribe_mavlink_stamped(
                sysid, lambda b, st, i=sysid: self._on_sample(i, b, st))

    def follow(self, leader_id: Optional[int]) -> None:
        """Make leader_id the current leader (None: nobody); it is watched from now on."""
        self._leader_id = leader_id
        if leader_id is not None and leader_id not in self._peer_subs:
            self.watch([*self._peer_subs, leader_id])

    # -- reading ----------------------------------------------------------------------------

    def take(self, before: Optional[int] = None
             ) -> tuple[dict[int, list[tuple[int, bytes]]], list[bytes], list[tuple[int, int]],
                        list[tuple[int, bool]]]:
        """Everything queued since the last call: ({sysid: [(stamp, frames), ...]} of the
        watched airships, formation sets, active formations (index, seq), presence changes).

        ``before`` (lockstep: stamp_of of the current tick): samples and formation switches
        stamped at or after it stay queued for a later call. Modules of one lockstep phase run
        concurrently, so a fast peer's output of this tick may already be here; holding it back
        makes every module read exactly what was sent in earlier ticks."""
        with self._cond:
            samples: dict[int, list[tuple[int, bytes]]] = {}
            for i, q in self._samples.items():
                got = []
                while q and (before is None or q[0][0] < before):
                    got.append(q.popleft())
                if got:
                    samples[i] = got
            actives = [(i, s) for i, s, st in self._active if before is None or st < before]
            later = [a for a in self._active if before is not None and a[2] >= before]
            out = (samples, list(self._sets), actives, list(self._presence))
            self._sets.clear()
            self._active.clear()
            self._active.extend(later)
            self._presence.clear()
        return out

    def wait_sample(self, sysid: int, stamp: int, timeout_s: float) -> str:
        """Block until a sample of airship sysid stamped >= stamp has arrived: "got"; "gone" if
        sysid's presence is (or goes) away first; "timeout" after timeout_s of wall time."""
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while True:
                if self._newest.get(sysid, STAMPLESS) >= stamp:
                    return "got"
                if sysid not in self._present:
                    return "gone"
                left = deadline - time.monotonic()
                if left <= 0.0:
                    return "timeout"
                self._cond.wait(left)

    def take_samples(self, sysid: int, up_to: int) -> list[tuple[int, bytes]]:
        """Queued samples of sysid stamped <= up_to, oldest first (later ones stay queued)."""
        with self._cond:
            q = self._samples.get(sysid)
            out: list[tuple[int, bytes]] = []
            while q and q[0][0] <= up_to:
                out.append(q.popleft())
        return out

    def present(self, sysid: int) -> bool:
        """Whether sysid's presence token is alive right now (as last reported)."""
        with self._cond:
            return sysid in self._present

    # -- writing ----------------------------------------------------------------------------

    def publish_own(self, frames: bytes, stamp: int) -> None:
        """This airship's position sample of the tick stamped `stamp` (empty frames: nothing new)."""
        self.bus.publish_mavlink(self.airship_id, frames, stamp)

    def announce_switch(self, index: int, seq: int, stamp: Optional[int] = None) -> None:
        """Formation ``index`` is active from the tick stamped ``stamp`` on (seq: switch count)."""
        self.bus.put_active_formation(index, seq, stamp)

    def ack(self, payload: bytes) -> None:
        self._ack_pub.put(payload)

    def publish_status(self, status: dict) -> None:
        """The module's status (JSON) for status tables: airswarm/<swarm>/status/<id>."""
        self._status_pub.put(json.dumps(status).encode())

    def close(self) -> None:
        for sub in self._peer_subs.values():
            sub.close()
        self._peer_subs.clear()
        for s in self._subs:
            s.close()
        self._ack_pub.undeclare()
        self._status_pub.undeclare()
        self.bus.withdraw_presence(self.airship_id)
