"""Uploading a formation set to the swarm over Zenoh, and collecting every airship's verdict.

The airships' formation modules validate the set (autopilot.formation_set) and acknowledge it;
a set that any airship rejects is reported with that airship's reason. An airship that rejects
keeps the formation it had.
"""

from __future__ import annotations

import json
import threading
import time
import uuid
from dataclasses import dataclass
from typing import Iterable

import zenoh

from airship_common.bus import SwarmBus
from autopilot.formation_set import FormationSet, ack_key


@dataclass(frozen=True)
class UploadResult:
    upload_id: str
    accepted: tuple[int, ...]
    rejected: dict[int, str]
    missing: tuple[int, ...]

    @property
    def ok(self) -> bool:
        return not self.rejected and not self.missing


def new_upload_id() -> str:
    return uuid.uuid4().hex[:12]


def upload_formation_set(bus: SwarmBus, fset: FormationSet, airship_ids: Iterable[int],
                         timeout_s: float = 10.0) -> UploadResult:
    """Publish `fset` and wait (wall time) for the acknowledgement of every airship in
    `airship_ids`."""
    return upload_formation_payload(bus, fset.to_json(), fset.upload_id, airship_ids, timeout_s)


def upload_formation_payload(bus: SwarmBus, payload: bytes, upload_id: str, airship_ids: Iterable[int],
                             timeout_s: float = 10.0) -> UploadResult:
    """Publish a formation-set payload as it is (the airships do the validating) and collect the
    acknowledgements carrying `upload_id`."""
    want = set(airship_ids)
    got: dict[int, dict] = {}
    cond = threading.Condition()

    def on_ack(sample: zenoh.Sample) -> None:
        try:
            a = json.loads(sample.payload.to_bytes())
        except ValueError:
            return
        if a.get("upload_id") != upload_id:
            return
        with cond:
            got[int(a["id"])] = a
            cond.notify_all()

    sub = bus.session.declare_subscriber(ack_key(bus.swarm_id, "*"), on_ack)
    try:
        bus.put_formation_set(payload)
        deadline = time.monotonic() + timeout_s
        with cond:
            while not want <= set(got) and time.monotonic() < deadline:
                cond.wait(timeout=max(0.0, min(0.2, deadline - time.monotonic())))
    finally:
        sub.undeclare()
    accepted = tuple(sorted(i for i, a in got.items() if a.get("ok") and i in want))
    rejected = {i: str(a.get("error", "")) for i, a in got.items() if not a.get("ok") and i in want}
    missing = tuple(sorted(want - set(got)))
    return UploadResult(upload_id, accepted, rejected, missing)
