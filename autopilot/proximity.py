"""Objects seen by the proximity sensor (MAVLink OBSTACLE_DISTANCE sectors), tracked over time so
each carries how fast it comes closer. Pure: no I/O; the formation module feeds it.

A contact is a run of adjacent hit sectors (bearings one sector increment apart, ranges within
``split_m`` of each other). Its range is the nearest sector's distance; it is matched to the
contact of the previous update whose nearest point (in the local NED frame) lies within
``match_m`` plus what a relative speed of ``v_rel_max_mps`` covers in between, and its closing
speed (m/s, positive = range shrinking) is the low-passed range rate. A contact seen for the first
time has closing speed None (the controller then treats it as static: heading.approach_weight).

Frames and units: bearings relative to the own heading (rad, clockwise), positions local NED (m),
time sim s.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol


class Sector(Protocol):
    """One hit sector: bearing_rad (rad, from the heading, clockwise), distance_m (m) to the
    nearest surface, half_width_rad (rad)."""

    bearing_rad: float
    distance_m: float
    half_width_rad: float


@dataclass(frozen=True)
class Contact:
    """One tracked object: its sectors, its range range_m (m, nearest surface), the NED position
    p_ne_m (m, north, east) of its nearest point, and closing_mps (m/s, positive = approaching;
    None on first sight)."""

    sectors: tuple[Sector, ...]
    range_m: float
    p_ne_m: tuple[float, float]
    closing_mps: float | None


class ContactTracker:
    """Groups OBSTACLE_DISTANCE sectors into contacts and measures their closing speeds.

    tau_s: time constant (s) of the low-pass on the range rate (the sensor's 5 deg sectors make
    the nearest point jump along a surface). match_m, v_rel_max_mps: association gate (m, m/s).
    split_m: a range step (m) between adjacent sectors that starts a new contact."""

    def __init__(
        self,
        tau_s: float = 1.0,
        match_m: float = 3.0,
        v_rel_max_mps: float = 6.0,
        split_m: float = 5.0,
    ) -> None:
        self.tau_s = tau_s
        self.match_m = match_m
        self.v_rel_max_mps = v_rel_max_mps
        self.split_m = split_m
        self._t_s: float | None = None
        self._contacts: list[Contact] = []

    @property
    def contacts(self) -> list[Contact]:
        """The contacts of the last update."""
        return list(self._contacts)

    def update(
        self,
        t_s: float,
        p_ned_m: Sequence[float],
        psi_rad: float,
        sectors: Sequence[Sector],
    ) -> list[Contact]:
        """Contacts of one sensor reading taken at sim time t_s (s) from position p_ned_m (m, NED)
        with heading psi_rad (rad). Call once per new reading (not per control tick)."""
        groups = _group(sectors, self.split_m)
        dt = None if self._t_s is None else t_s - self._t_s
        out = []
        used: set[int] = set()
        for g in groups:
            near = min(g, key=lambda s: s.distance_m)
            ang = psi_rad + near.bearing_rad
            p = (
                p_ned_m[0] + near.distance_m * math.cos(ang),
                p_ned_m[1] + near.distance_m * math.sin(ang),
            )
            closing = None
            if dt is not None and dt > 0.0:
                gate = self.match_m + self.v_rel_max_mps * dt
                best, best_d = None, gate
                for i, c in enumerate(self._contacts):
                    d = math.hypot(c.p_ne_m[0] - p[0], c.p_ne_m[1] - p[1])
                    if i not in used and d <= best_d:
                        best, best_d = i, d
                if best is not None:
                    used.add(best)
                    prev = self._contacts[best]
                    rate = (prev.range_m - near.distance_m) / dt
                    if prev.closing_mps is None:
                        closing = rate
                    else:
                        a = dt / (self.tau_s + dt)
                        closing = prev.closing_mps + a * (rate - prev.closing_mps)
            out.append(Contact(tuple(g), near.distance_m, p, closing))
        self._t_s = t_s
        self._contacts = out
        return list(out)


def _group(sectors: Sequence[Sector], split_m: float) -> list[list[Sector]]:
    """Runs of adjacent sectors (bearing gap at most 1.5 sector widths, range step below split_m),
    joined across the +-180 deg seam."""
    if not sectors:
        return []
    ordered = sorted(sectors, key=lambda s: s.bearing_rad % (2.0 * math.pi))
    groups: list[list[Sector]] = [[ordered[0]]]
    for s in ordered[1:]:
        last = groups[-1][-1]
        if _adjacent(last, s, split_m):
            groups[-1].append(s)
        else:
            groups.append([s])
    if len(groups) > 1 and _adjacent(groups[-1][-1], groups[0][0], split_m):
        groups[0] = groups.pop() + groups[0]
    return groups


def _adjacent(a: Sector, b: Sector, split_m: float) -> bool:
    gap = (b.bearing_rad - a.bearing_rad) % (2.0 * math.pi)
    return gap <= 3.0 * max(a.half_width_rad, b.half_width_rad) and abs(
        b.distance_m - a.distance_m
    ) < split_m
