"""The one injected clock that every timer in physics, flight controller and formation module reads.

Sim time is a float in seconds since the start of the scenario. Real-time and speed-up runs pace
it against the wall clock; lockstep runs advance it only when a master says so.
"""

from __future__ import annotations

import time
from typing import Protocol


class Clock(Protocol):
    """Source of sim time in seconds."""

    def now(self) -> float:
        """Current sim time (s)."""
        ...


class ManualClock:
    """A clock that moves only when told to: unit tests and lockstep participants."""

    def __init__(self, t0_s: float = 0.0) -> None:
        self._t_s = float(t0_s)

    def now(self) -> float:
        return self._t_s

    def advance(self, dt_s: float) -> None:
        """Move sim time forward by dt_s (s); refuses to go backwards."""
        if dt_s < 0.0:
            raise ValueError(f"clock cannot go backwards (dt_s={dt_s})")
        self._t_s += dt_s

    def set(self, t_s: float) -> None:
        """Jump to t_s (s), not earlier than now."""
        if t_s < self._t_s:
            raise ValueError(f"clock cannot go backwards ({t_s} < {self._t_s})")
        self._t_s = float(t_s)


class WallClock:
    """Sim time = speedup x wall time elapsed since construction (speedup 1 = real time)."""

    def __init__(self, speedup: float = 1.0, t0_s: float = 0.0) -> None:
        if not speedup > 0.0:
            raise ValueError(f"speedup must be positive, got {speedup}")
        self.speedup = float(speedup)
        self._t0_s = float(t0_s)
        self._wall0 = time.monotonic()

    def now(self) -> float:
        return self._t0_s + (time.monotonic() - self._wall0) * self.speedup
