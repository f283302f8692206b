"""What the formation module estimates from what its vehicle and its leader report: the wind, and
the leader's ground course.

Inputs are only what a vehicle sends over MAVLink (GLOBAL_POSITION_INT ground velocity,
ATTITUDE yaw and yaw rate, VFR_HUD airspeed); the simulator's true wind never reaches the module.
docs/navigation.md section 5 gives the estimator's errors as measured.

Wind (nav. 11): w = v_g - V_a e(psi), low-passed with time constant tau_w. It takes the air
velocity along the heading, so a sideslip beta puts an error of about V_a beta across the hull,
and gusts faster than tau_w are left to the feedback. A vehicle that reports its own estimate
(WIND_COV, from its model-based observer) is believed instead (FormationController).

Leader course (nav. 12): a second-order tracker of chi_j = atan2(v_j), critically damped with
time constant tau_chi: turbulence (the leader's ground velocity jitters by a few degrees) is
filtered, a steady turn is tracked without lag. Below `slow_mps` of ground speed the course
means nothing and the estimate moves to the leader's heading.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional

from airship_common.navigation import wrap_pi


@dataclass
class WindEstimator:
    """Low-passed wind estimate (m/s, north/east): nav. 11."""

    tau_s: float = 10.0
    w_ne_mps: Optional[tuple[float, float]] = field(default=None, init=False)

    def update(self, dt_s: float, v_ned_mps: tuple[float, ...], psi_rad: float,
               airspeed_mps: Optional[float]) -> Optional[tuple[float, float]]:
        """Take one measurement (ground velocity m/s NED, heading rad, airspeed m/s) over dt_s
        (s); returns the estimate (None until an airspeed has been measured)."""
        if airspeed_mps is None:
            return self.w_ne_mps
        w_n = v_ned_mps[0] - airspeed_mps * math.cos(psi_rad)
        w_e = v_ned_mps[1] - airspeed_mps * math.sin(psi_rad)
        if self.w_ne_mps is None:
            self.w_ne_mps = (w_n, w_e)
        else:
            a = -math.expm1(-dt_s / self.tau_s)
            n, e = self.w_ne_mps
            self.w_ne_mps = (n + a * (w_n - n), e + a * (w_e - e))
        return self.w_ne_mps

    def reset(self) -> None:
        self.w_ne_mps = None


@dataclass
class CourseTracker:
    """The leader's ground course (rad) and its rate (rad/s), nav. 12: a second-order
    (alpha-beta) tracker of the measured course, critically damped at 1/tau_s, so a steady turn
    is followed without lag and the jitter of gusts and of the leader's corrections is smoothed
    (a prediction from the yaw rate amplified the leader's weave where its ground speed was low
    against its airspeed)."""

    tau_s: float = 3.0
    slow_mps: float = 0.5
    chi_rad: Optional[float] = field(default=None, init=False)
    rate_radps: float = field(default=0.0, init=False)

    def update(self, dt_s: float, v_ne_mps: tuple[float, float], psi_rad: float) -> float:
        """One step of dt_s (s) with the leader's ground velocity (m/s) and heading (rad);
        returns the course estimate (rad)."""
        speed = math.hypot(v_ne_mps[0], v_ne_mps[1])
        w_course = min(1.0, speed / self.slow_mps)
        meas = math.atan2(v_ne_mps[1], v_ne_mps[0]) if speed > 0.0 else psi_rad
        # slow: toward the heading (the course of a drifting airship means nothing)
        meas = wrap_pi(psi_rad + w_course * wrap_pi(meas - psi_rad))
        if self.chi_rad is None:
            self.chi_rad, self.rate_radps = meas, 0.0
            return self.chi_rad
        omega = 1.0 / self.tau_s
        alpha = min(1.0, 2.0 * omega * dt_s)
        beta = (omega * dt_s) ** 2
        pred = self.chi_rad + self.rate_radps * dt_s
        res = wrap_pi(meas - pred)
        self.chi_rad = wrap_pi(pred + alpha * res)
        self.rate_radps += beta * res / dt_s
        return self.chi_rad

    def reset(self) -> None:
        self.chi_rad = None
        self.rate_radps = 0.0
