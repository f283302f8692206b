"""The formation module's Zenoh side: its airship's position frames out, its leader's in, the
formation set and the active formation, presence. Callbacks only queue; the module's tick reads
the queues, so everything it acts on at tick k arrived before tick k (lockstep determinism)."""

from __future__ import annotations

import json
import threading
from collections import deque
from typing import Optional

from airship_common.bus import SwarmBus, swarm_prefix
from autopilot.formation_set import ack_key


def status_key(swarm_id: str, airship_id: int | str) -> str:
    return f"{swarm_prefix(swarm_id)}/status/{airship_id}"


class FormationTransport:
    """Queues of what arrived from the swarm since the last tick, and the module's outputs."""

    def __init__(self, bus: SwarmBus, airship_id: int) -> None:
        self.bus = bus
        self.airship_id = airship_id
        self._lock = threading.Lock()
        self._frames: deque[tuple[int, bytes]] = deque(maxlen=256)
        self._sets: deque[bytes] = deque(maxlen=8)
        self._active: deque[tuple[int, int]] = deque(maxlen=64)
        self._presence: deque[tuple[int, bool]] = deque(maxlen=256)
        self._leader_sub = None
        self._leader_id: Optional[int] = None
        bus.declare_presence(airship_id)
        self._subs = [
            bus.subscribe_formation_set(self._on_set),
            bus.subscribe_active_formation(self._on_active),
            bus.watch_presence(self._on_presence),
        ]
        self._ack_pub = bus.session.declare_publisher(ack_key(bus.swarm_id, airship_id))
        self._status_pub = bus.session.declare_publisher(status_key(bus.swarm_id, airship_id))

    def _on_set(self, payload: bytes) -> None:
        with self._lock:
            self._sets.append(bytes(payload))

    def _on_active(self, index: int, seq: int) -> None:
        with self._lock:
            self._active.append((index, seq))

    def _on_presence(self, sysid: int, alive: bool) -> None:
        with self._lock:
            self._presence.append((sysid, alive))

    def follow(self, leader_id: Optional[int]) -> None:
        """Subscribe to leader_id's position frames (None: to nobody)."""
        if leader_id == self._leader_id:
            return
        if self._leader_sub is not None:
            self._leader_sub.close()
            self._leader_sub = None
        self._leader_id = leader_id
        if leader_id is not None:
            lid = leader_id
            self._leader_sub = self.bus.subscribe_mavlink(lid, lambda b: self._on_frames(lid, b))

    def _on_frames(self, sysid: int, frames: bytes) -> None:
        with self._lock:
            self._frames.append((sysid, bytes(frames)))

    def take(self) -> tuple[list[tuple[int, bytes]], list[bytes], list[tuple[int, int]], list[tuple[int, bool]]]:
        """Everything queued since the last call: (leader frames, sets, active, presence)."""
        with self._lock:
            out = (list(self._frames), list(self._sets), list(self._active), list(self._presence))
            self._frames.clear()
            self._sets.clear()
            self._active.clear()
            self._presence.clear()
        return out

    def publish_own(self, frames: bytes) -> None:
        if frames:
            self.bus.publish_mavlink(self.airship_id, frames)

    def announce_switch(self, index: int, seq: int) -> None:
        self.bus.put_active_formation(index, seq)

    def ack(self, payload: bytes) -> None:
        self._ack_pub.put(payload)

    def publish_status(self, status: dict) -> None:
        """The module's status (JSON) for status tables: airswarm/<swarm>/status/<id>."""
        self._status_pub.put(json.dumps(status).encode())

    def close(self) -> None:
        if self._leader_sub is not None:
            self._leader_sub.close()
        for s in self._subs:
            s.close()
        self._ack_pub.undeclare()
        self._status_pub.undeclare()
        self.bus.withdraw_presence(self.airship_id)
