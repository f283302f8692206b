"""The ground station's status table: per airship its mode and arming from its own HEARTBEAT
(MAVLink), its formation role, formation, leader and errors from its formation module's status on
Zenoh (airswarm/<swarm>/status/<id>, autopilot.transport), the health of both links, and the
lead's mission progress from MISSION_CURRENT as a progress bar.
"""

from __future__ import annotations

import json
import threading
import time
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import common as mav
from rich.console import Group
from rich.progress_bar import ProgressBar
from rich.table import Table
from rich.text import Text

from airship_common.bus import SwarmBus
from autopilot.transport import status_key
from ground_station.mavlink_client import VehicleClient, mode_name_of

LINK_STALE_S = 5.0  # wall s without a HEARTBEAT / module status before a link shows "lost"

MISSION_STATES = {
    mav.MISSION_STATE_UNKNOWN: "UNKNOWN",
    mav.MISSION_STATE_NO_MISSION: "NO_MISSION",
    mav.MISSION_STATE_NOT_STARTED: "NOT_STARTED",
    mav.MISSION_STATE_ACTIVE: "ACTIVE",
    mav.MISSION_STATE_PAUSED: "PAUSED",
    mav.MISSION_STATE_COMPLETE: "COMPLETE",
}


@dataclass(frozen=True)
class MissionProgress:
    """The lead's MISSION_CURRENT: seq (0-based current item), total items, state name."""

    airship_id: int
    seq: int
    total: int
    state: str

    @property
    def done_items(self) -> int:
        """Items behind the lead (all of them once the mission is complete)."""
        return self.total if self.state == "COMPLETE" else min(self.seq, self.total)


class SwarmMonitor:
    """Collects what the swarm says; `table()` renders it. Call `poll()` often (it reads the
    MAVLink links without blocking); Zenoh status arrives on its own thread."""

    def __init__(
        self,
        airship_ids: list[int],
        clients: dict[int, VehicleClient],
        bus: SwarmBus | None,
        lead_id: int | None,
        unreachable: dict[int, str] | None = None,
    ) -> None:
        self.ids = list(airship_ids)
        self.unreachable = dict(unreachable or {})
        self.clients = clients
        self.lead_id = lead_id
        self._lock = threading.Lock()
        self.status: dict[int, dict[str, Any]] = {}
        self._status_rx: dict[int, float] = {}
        self._sub = None
        if bus is not None:
            self._sub = bus.session.declare_subscriber(
                status_key(bus.swarm_id, "*"), self._on_status
            )

    def _on_status(self, sample) -> None:
        try:
            st = json.loads(sample.payload.to_bytes())
            i = int(st["id"])
        except (ValueError, KeyError, TypeError):
            return
        with self._lock:
            self.status[i] = st
            self._status_rx[i] = time.monotonic()

    def poll(self) -> None:
        for c in self.clients.values():
            c.pump()

    def complete(self) -> bool:
        """Every airship heard on MAVLink and, with a bus, from its formation module."""
        now = time.monotonic()
        with self._lock:
            modules = self._sub is None or all(i in self._status_rx for i in self.ids)
        return modules and all(
            c.last_rx_wall is not None and now - c.last_rx_wall < LINK_STALE_S
            for c in self.clients.values()
        )

    def silent(self) -> list[str]:
        """'airship N: no MAVLink' / 'airship N: no formation module status' for what is missing."""
        now = time.monotonic()
        out = []
        for i in self.ids:
            c = self.clients.get(i)
            if i in self.unreachable:
                out.append(self.unreachable[i])
            elif c is not None and (c.last_rx_wall is None or now - c.last_rx_wall >= LINK_STALE_S):
                out.append(f"airship {i}: MAVLink silent for {LINK_STALE_S:.0f} s")
            with self._lock:
                seen = self._status_rx.get(i)
            if self._sub is not None and (seen is None or now - seen >= LINK_STALE_S):
                out.append(f"airship {i}: no formation module status on the bus")
        return out

    def progress(self) -> MissionProgress | None:
        c = self.clients.get(self.lead_id) if self.lead_id is not None else None
        mc = None if c is None else c.latest.get("MISSION_CURRENT")
        if mc is None:
            return None
        total = int(getattr(mc, "total", 0) or 0)
        if total == 0xFFFF:
            total = 0
        state = MISSION_STATES.get(int(getattr(mc, "mission_state", 0) or 0), "UNKNOWN")
        return MissionProgress(self.lead_id, int(mc.seq), total, state)

    def table(self, title: str = "swarm") -> Group:
        now = time.monotonic()
        with self._lock:
            status = {i: dict(s) for i, s in self.status.items()}
            seen = dict(self._status_rx)
        t_sim = max((float(s.get("t_s") or 0.0) for s in status.values()), default=None)
        t = Table(title=title + ("" if t_sim is None else f"  sim {t_sim:.1f} s"))
        for col in (
            "airship",
            "mode",
            "armed",
            "role",
            "formation",
            "leader",
            "dist err m",
            "bearing err deg",
            "mavlink",
            "module",
        ):
            t.add_column(col, no_wrap=True)
        for i in self.ids:
            st = status.get(i, {})
            c = self.clients.get(i)
            hb = None if c is None else c.latest.get("HEARTBEAT")
            if hb is not None:
                mode = mode_name_of(hb.custom_mode, hb.autopilot) or str(hb.custom_mode)
                armed = bool(hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
            elif st.get("custom_mode") is not None:
                mode = mode_name_of(st["custom_mode"], st.get("autopilot") or 0) or str(
                    st["custom_mode"]
                )
                armed = bool(st.get("armed"))
            else:
                mode, armed = "?", None
            if c is None:
                mav_link = "lost" if i in self.unreachable else "-"
            elif c.last_rx_wall is None or now - c.last_rx_wall >= LINK_STALE_S:
                mav_link = "lost"
            else:
                mav_link = "ok"
            age = now - seen.get(i, -1e9)
            if self._sub is None:
                mod_link = "-"
            elif age >= LINK_STALE_S:
                mod_link = "lost"
            else:
                mod_link = "ok" if st.get("vehicle_link") else "no vehicle"
            role = str(st.get("role", "-"))
            if i == self.lead_id and role == "-":
                role = "lead"
            t.add_row(
                str(i),
                mode,
                "-" if armed is None else ("yes" if armed else "no"),
                role,
                str(st.get("formation") or "-"),
                str(st.get("leader") or "-"),
                _fmt(st.get("distance_error_m")),
                _fmt(st.get("bearing_error_deg")),
                mav_link,
                mod_link,
            )
        parts: list[Any] = [t]
        p = self.progress()
        if self.lead_id is not None:
            if p is None and self.lead_id not in self.clients:
                parts.append(Text(f"mission (lead {self.lead_id}): no MAVLink link to the lead"))
            elif p is None:
                parts.append(Text(f"mission (lead {self.lead_id}): no MISSION_CURRENT yet"))
            elif p.total == 0:
                parts.append(Text(f"mission (lead {p.airship_id}): no mission ({p.state})"))
            else:
                line = Table.grid(padding=(0, 1))
                line.add_row(
                    Text(
                        f"mission (lead {p.airship_id}): item {min(p.seq + 1, p.total)}/{p.total} "
                        f"{p.state}, {p.done_items} of {p.total} done"
                    ),
                    ProgressBar(total=p.total, completed=p.done_items, width=40),
                    Text(f"{100.0 * p.done_items / p.total:.0f} %"),
                )
                parts.append(line)
        return Group(*parts)

    def close(self) -> None:
        if self._sub is not None:
            self._sub.undeclare()
            self._sub = None


def _fmt(x) -> str:
    return "-" if x is None else f"{x:.1f}"
