"""What the flight controller asks of the low-level control: one reference per control mode.

All values are SI, in the local NED frame anchored at the scenario origin. `h_up_m` is altitude
above the origin, positive up (h = -z_ned). A field set to None is left to the controller
(e.g. yaw free: it points the hull along the velocity it needs).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Union


@dataclass(frozen=True)
class Idle:
    """Motors off, vectoring neutral: the airship drifts with the air (disarmed)."""


@dataclass(frozen=True)
class HeadingSpeedAltitude:
    """The formation module's references: heading psi (rad, from north, clockwise), forward
    body-x speed u (m/s) and altitude h (m, up), with optional feed-forward rates."""

    psi_rad: float
    u_mps: float
    h_up_m: float
    r_ff_radps: float = 0.0
    u_dot_ff_mps2: float = 0.0
    h_dot_ff_mps: float = 0.0


@dataclass(frozen=True)
class CourseSpeedAltitude:
    """The vehicle's own path following: ground course chi (rad, from north, clockwise), ground
    speed v (m/s) and altitude h (m, up), with the course rate chi_dot (rad/s) as feed-forward.
    The low-level control heads and flies what makes them good in its wind estimate
    (airship_common.navigation.wind_triangle)."""

    chi_rad: float
    v_mps: float
    h_up_m: float
    chi_dot_ff_radps: float = 0.0


@dataclass(frozen=True)
class VelocityTarget:
    """Ground velocity in NED (m/s). The horizontal part sets heading and speed (an airship cannot
    sway on purpose: in wind it heads as the wind triangle says to make that velocity good); the
    down part sets the climb rate. yaw_rad overrides the heading only when the air velocity needed
    is near zero; yaw_rate_radps does so likewise."""

    v_ned_mps: tuple[float, float, float]
    yaw_rad: Optional[float] = None
    yaw_rate_radps: Optional[float] = None


@dataclass(frozen=True)
class PositionTarget:
    """Go to and hold p_ned (m). Approach speed is limited to max_speed_mps (None: model limit);
    yaw_rad is the heading to hold on station in calm air (None: keep the arrival heading); in a
    wind the station keeping heads into it (control/lowlevel.py) and yaw_rad is not held."""

    p_ned_m: tuple[float, float, float]
    yaw_rad: Optional[float] = None
    max_speed_mps: Optional[float] = None


Reference = Union[Idle, HeadingSpeedAltitude, CourseSpeedAltitude, VelocityTarget, PositionTarget]
