"""The vehicle's own path guidance: how the flight controller flies to a point when no companion
steers it (MISSION legs, RTL, HOLD far from its point, a guided goto).

A goto flies the straight leg from where it starts (the mission's previous waypoint, or where
the vehicle was when the goto began) to its target with a guiding vector field over ground
(airship_common.navigation), so a crosswind does not bend the track: the low-level control
crabs to make the commanded course good (CourseSpeedAltitude). A waypoint flown through is
turned at on a fly-by arc of `turn_radius` (half the yaw-rate limit at the leg speed), the arc
ending on the bisector where the sequencer counts the waypoint passed; the next leg starts with
the arc's second half. Near a target it stops at (within twice the arrival radius, or past its
end), the low-level control's approach and station keeping take over (PositionTarget) until the
target changes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional

from airship_common.navigation import Corner, Leg, PathGains, corner_radius_fit, leg_command
from airship_sitl.control.references import CourseSpeedAltitude, PositionTarget, Reference

RATE_SHARE = 0.5
"""Share of the yaw-rate limit a planned fly-by turn uses."""


def turn_radius(speed_mps: float, yaw_rate_max_radps: float) -> float:
    """Fly-by radius (m) at speed_mps: speed / (RATE_SHARE * yaw-rate limit)."""
    return max(speed_mps, 0.1) / (RATE_SHARE * yaw_rate_max_radps)


def _corner(a_ne: tuple[float, float], wp_ne: tuple[float, float], b_ne: tuple[float, float],
            radius_m: float) -> Optional[Corner]:
    leg_in, leg_out = Leg(a_ne, wp_ne), Leg(wp_ne, b_ne)
    if leg_in.length_m < 1.0 or leg_out.length_m < 1.0:
        return None
    c = Corner(wp_ne, leg_in.course_rad, leg_out.course_rad, radius_m)
    r = corner_radius_fit(c.theta_rad, radius_m, leg_in.length_m, leg_out.length_m)
    return Corner(wp_ne, leg_in.course_rad, leg_out.course_rad, r)


@dataclass
class Goto:
    """A flight controller's goto guidance (module docstring); one per vehicle."""

    yaw_rate_max_radps: float
    gains: PathGains = field(default_factory=PathGains)
    _target: Optional[tuple[float, float, float]] = field(default=None, init=False)
    _from: Optional[tuple[float, float]] = field(default=None, init=False)
    _corner_in: Optional[Corner] = field(default=None, init=False)
    _corner_out: Optional[Corner] = field(default=None, init=False)
    _arrived: bool = field(default=False, init=False)

    def reference(self, p_ned_m: tuple[float, float, float], v_g_mps: float,
                  target: tuple[float, float, float], speed_mps: float, yaw: Optional[float],
                  stop: bool, arrive_m: float, leg_from: Optional[tuple[float, float]] = None,
                  next_ne: Optional[tuple[float, float]] = None) -> Reference:
        """Reference toward target (m, NED) at speed_mps from p_ned_m. leg_from: where its leg
        starts (None: where the vehicle was when this target was first asked for); next_ne: the
        next point when the target is flown through (a fly-by turn there); stop: stop at the
        target (slowed by dist / (5 arrive_m), an airship brakes by drag only, and within
        2 arrive_m the low-level approach and station keeping)."""
        dist = math.hypot(target[0] - p_ned_m[0], target[1] - p_ned_m[1])
        if target != self._target:
            self._new_leg(p_ned_m, target, speed_mps, leg_from, next_ne, stop)
        a = self._from if self._from is not None else (p_ned_m[0], p_ned_m[1])
        leg = Leg(a, (target[0], target[1]))
        if leg.length_m < 1.0:
            leg = Leg((p_ned_m[0], p_ned_m[1]), (target[0], target[1]))
        s_m, _ = leg.along_cross(p_ned_m)
        # A target to stop at is handed to the station keeping once near it or past it (and stays
        # so: a vehicle that coasts on is brought back, not sent down the leg's line).
        self._arrived = self._arrived or (stop and (dist <= 2.0 * arrive_m or s_m >= leg.length_m))
        if self._arrived or (not stop and dist <= arrive_m):
            return PositionTarget(target, yaw, speed_mps)
        cmd = leg_command(leg, p_ned_m, v_g_mps, self.gains, self._corner_in, self._corner_out)
        v = speed_mps * (min(1.0, dist / (5.0 * arrive_m)) if stop else 1.0)
        return CourseSpeedAltitude(cmd.chi_rad, v, -target[2], cmd.chi_dot_radps)

    def _new_leg(self, p_ned_m, target, speed_mps, leg_from, next_ne, stop) -> None:
        prev_target, prev_from, prev_out = self._target, self._from, self._corner_out
        self._target = target
        self._arrived = False
        self._from = leg_from if leg_from is not None else (p_ned_m[0], p_ned_m[1])
        # Continuing from the waypoint just flown through: the second half of its arc.
        self._corner_in = None
        if prev_out is not None and prev_target is not None and prev_from is not None \
                and self._from == (prev_target[0], prev_target[1]):
            self._corner_in = prev_out
        r = turn_radius(speed_mps, self.yaw_rate_max_radps)
        self._corner_out = None
        if next_ne is not None and not stop:
            self._corner_out = _corner(self._from, (target[0], target[1]), next_ne, r)
