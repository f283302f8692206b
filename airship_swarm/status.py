"""The launcher's live status table: one row per airship from the formation modules' status
messages on Zenoh, plus the lockstep clock."""

from __future__ import annotations

import json
import sys
import threading
import time
from typing import Callable

from rich.console import Console
from rich.live import Live
from rich.table import Table

from airship_swarm.launcher import Swarm
from ground_station.mavlink_client import mode_name_of

def mode_name(custom_mode, autopilot) -> str:
    """Mode name as the ground station names it (ground_station.mavlink_client.mode_name_of)."""
    if custom_mode is None:
        return "?"
    return mode_name_of(int(custom_mode), int(autopilot or 0)) or str(custom_mode)


class StatusBoard:
    def __init__(self, swarm: Swarm) -> None:
        self.swarm = swarm
        self._lock = threading.Lock()
        self.rows: dict[int, dict] = {}
        self._seen: dict[int, float] = {}
        assert swarm.bus is not None
        prefix = f"airswarm/{swarm.bus.swarm_id}/status/*"
        self._sub = swarm.bus.session.declare_subscriber(prefix, self._on_status)

    def _on_status(self, sample) -> None:
        try:
            st = json.loads(sample.payload.to_bytes())
        except ValueError:
            return
        with self._lock:
            self.rows[int(st["id"])] = st
            self._seen[int(st["id"])] = time.monotonic()

    def table(self) -> Table:
        sw = self.swarm
        stats = sw.master.stats() if sw.master is not None else None
        title = f"{sw.scenario.name}  sim {sw.sim_time():.1f} s"
        if stats is not None and stats.wall_time_s > 0:
            title += f"  ({stats.achieved_speedup:.1f}x)"
        if sw.watcher is not None:
            w = sw.watcher
            state = ("running" if w.master_running else "vanished" if w.vanished
                     else "ended" if w.ended else "not started")
            title += f"  (clock on host {sw.clock_host}: {state})"
        t = Table(title=title)
        for col in ("airship", "mode", "armed", "role", "formation", "leader", "dist err m", "bearing err deg", "link"):
            t.add_column(col)
        now = time.monotonic()
        with self._lock:
            for a in sw.scenario.airships:
                st = self.rows.get(a.id, {})
                age = now - self._seen.get(a.id, -1e9)
                link = "ok" if st.get("vehicle_link") and age < 5.0 else "lost"
                t.add_row(str(a.id), mode_name(st.get("custom_mode"), st.get("autopilot")),
                          "yes" if st.get("armed") else "no", str(st.get("role", "-")),
                          str(st.get("formation") or "-"), str(st.get("leader") or "-"),
                          _fmt(st.get("distance_error_m")), _fmt(st.get("bearing_error_deg")), link)
        return t

    def run(self, stop: Callable[[], bool]) -> None:
        """Refresh until stop(); raises RuntimeError if a child process dies."""
        console = Console(file=sys.stderr)
        with Live(self.table(), console=console, refresh_per_second=2, transient=False) as live:
            while not stop():
                self.swarm.check_children()
                if self.swarm.clock_error is not None:
                    raise RuntimeError(f"lockstep clock failed: {self.swarm.clock_error}")
                live.update(self.table())
                time.sleep(0.5)

    def close(self) -> None:
        self._sub.undeclare()


def _fmt(x) -> str:
    return "-" if x is None else f"{x:.1f}"
