"""What the formation module estimates from what its vehicle and its leader report: the wind, and
the leader's ground course.

Inputs are only what a vehicle sends over MAVLink (GLOBAL_POSITION_INT ground velocity,
ATTITUDE yaw and yaw rate, VFR_HUD airspeed); the simulator's true wind never reaches the module.
docs/navigation.md section 5 gives the estimator's errors as measured.

Wind (eq. 11, airship_common.navigation.wind_update): along the hull the wind is what the ground
speed along the heading exceeds the airspeed by; across it, the ground velocity across the hull
(no sideslip), taken only out of turns, since an airship sideslips in a turn. Gusts faster than
the estimate's time constants are left to the feedback.

Leader course (eq. 12): a complementary filter on chi_j = atan2(v_j): its rate chi_dot_j,
predicted from the leader's yaw rate r_j through the wind triangle,

    chi_dot_j = r_j V_a (V_a + w . e(psi_j)) / |v_j|^2,      V_a = |v_j - w|,

is integrated, and the measured course pulls the estimate with time constant tau_chi: turbulence
(the leader's ground velocity jitters by a few degrees) is filtered, a steady turn is tracked
without lag. Below `slow_mps` of ground speed the course means nothing and the estimate moves to
the leader's heading.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional

from airship_common.navigation import (WIND_TAU_ACROSS_S, WIND_TAU_ALONG_S, wind_from_along_across,
                                       wind_update, wrap_pi)


@dataclass
class WindEstimator:
    """Wind estimate (m/s, north/east): eq. 11, airship_common.navigation.wind_update with the
    airspeed along the hull taken as the reported airspeed."""

    tau_s: float = 10.0
    w_ne_mps: Optional[tuple[float, float]] = field(default=None, init=False)
    _r_gate: float = field(default=0.0, init=False)

    def update(self, dt_s: float, v_ned_mps: tuple[float, ...], psi_rad: float,
               airspeed_mps: Optional[float], r_radps: Optional[float] = None
               ) -> Optional[tuple[float, float]]:
        """Take one measurement (ground velocity m/s NED, heading rad, airspeed m/s, yaw rate
        rad/s, None = not turning) over dt_s (s); returns the estimate (None until an airspeed
        has been measured)."""
        if airspeed_mps is None:
            return self.w_ne_mps
        c, s = math.cos(psi_rad), math.sin(psi_rad)
        z_along = v_ned_mps[0] * c + v_ned_mps[1] * s - airspeed_mps
        v_across = -v_ned_mps[0] * s + v_ned_mps[1] * c
        r = 0.0 if r_radps is None else r_radps
        if self.w_ne_mps is None:
            self.w_ne_mps = wind_from_along_across(z_along, v_across, psi_rad)
            self._r_gate = abs(r)
        else:
            w_n, w_e, self._r_gate = wind_update(*self.w_ne_mps, self._r_gate, z_along, v_across,
                                                 psi_rad, r, dt_s, tau_along_s=self.tau_s,
                                                 tau_across_s=self.tau_s * WIND_TAU_ACROSS_S / WIND_TAU_ALONG_S)
            self.w_ne_mps = (w_n, w_e)
        return self.w_ne_mps

    def reset(self) -> None:
        self.w_ne_mps = None
        self._r_gate = 0.0


def course_rate_from_yaw_rate(r_radps: float, psi_rad: float, v_g_ne_mps: tuple[float, float],
                              w_ne_mps: Optional[tuple[float, float]]) -> float:
    """Ground-course rate (rad/s) of an airship turning at yaw rate r_radps with heading psi_rad,
    ground velocity v_g_ne_mps and the wind w_ne_mps in a steady wind (eq. 12); r_radps when
    there is no wind estimate or the ground speed is near zero."""
    if w_ne_mps is None:
        return r_radps
    g2 = v_g_ne_mps[0] ** 2 + v_g_ne_mps[1] ** 2
    if g2 < 0.25:
        return r_radps
    a_n, a_e = v_g_ne_mps[0] - w_ne_mps[0], v_g_ne_mps[1] - w_ne_mps[1]
    v_a = math.hypot(a_n, a_e)
    w_along = w_ne_mps[0] * math.cos(psi_rad) + w_ne_mps[1] * math.sin(psi_rad)
    return r_radps * v_a * (v_a + w_along) / g2


@dataclass
class CourseTracker:
    """The leader's ground course (rad) and its rate (rad/s), eq. 12."""

    tau_s: float = 3.0
    slow_mps: float = 0.5
    chi_rad: Optional[float] = field(default=None, init=False)
    rate_radps: float = field(default=0.0, init=False)

    def update(self, dt_s: float, v_ne_mps: tuple[float, float], psi_rad: float,
               rate_radps: float) -> float:
        """One step of dt_s (s) with the leader's ground velocity (m/s), heading (rad) and its
        predicted course rate (rad/s); returns the course estimate (rad)."""
        speed = math.hypot(v_ne_mps[0], v_ne_mps[1])
        w_course = min(1.0, speed / self.slow_mps)
        meas = math.atan2(v_ne_mps[1], v_ne_mps[0]) if speed > 0.0 else psi_rad
        # slow: toward the heading (the course of a drifting airship means nothing)
        meas = wrap_pi(psi_rad + w_course * wrap_pi(meas - psi_rad))
        if self.chi_rad is None:
            self.chi_rad = meas
        else:
            a = -math.expm1(-dt_s / self.tau_s)
            pred = self.chi_rad + w_course * rate_radps * dt_s
            self.chi_rad = wrap_pi(pred + a * wrap_pi(meas - pred))
        self.rate_radps = w_course * rate_radps
        return self.chi_rad

    def reset(self) -> None:
        self.chi_rad = None
        self.rate_radps = 0.0
