"""The formation controller's typed inputs and outputs: the own airship's and its leader's
measured state, the lead's target, obstacles, and the references handed to the vehicle.

Frames and units: local NED anchored at the scenario origin, positions p_ned_m = (north, east,
down) in m, yaw clockwise from north in rad, h_up_m = -down, speeds in m/s.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from autopilot.dynamics import heading as hd


class ParameterError(ValueError):
    """A controller parameter is invalid; ``parameter`` names it."""

    def __init__(self, parameter: str, detail: str) -> None:
        self.parameter = parameter
        super().__init__(f"{parameter}: {detail}")


def _vec(name: str, value: Sequence[float], n: int = 3) -> tuple[float, ...]:
    try:
        out = tuple(map(float, value))
    except (TypeError, ValueError):
        raise ParameterError(name, f"{value!r} is not a sequence of {n} numbers") from None
    if len(out) != n or not math.isfinite(sum(out)):
        raise ParameterError(name, f"{value!r} is not {n} finite numbers")
    return out


def _finite(name: str, value: float) -> float:
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise ParameterError(name, f"{value!r} is not a number") from None
    if not math.isfinite(out):
        raise ParameterError(name, f"{value!r} is not finite")
    return out


@dataclass(frozen=True)
class OwnState:
    """The airship's own measured state: position p_ned_m (m, NED), heading psi_rad (rad, clockwise
    from north), forward speed u_mps (m/s, the quantity the speed reference u_d commands),
    altitude h_up_m (m, up), and optionally the ground velocity v_ned_mps (m/s, NED).

    With v_ned_mps the follower speed laws subtract the drift v_ned - u (cos psi, sin psi) (wind,
    sideslip) from what they ask of u, so a formation in wind keeps its distance; without it the
    drift is taken as zero. airspeed_mps (m/s, magnitude of the air velocity, e.g. MAVLink
    VFR_HUD.airspeed) with v_ned_mps gives a wind estimate: column and oblique followers then
    turn without the wind's bias (heading.place_heading_offset), and with steer "course" the
    references are made good over ground. vehicle_wind_ne_mps: the vehicle's own wind estimate (m/s, north/east, e.g. MAVLink WIND_COV); when
    given it is used instead of the controller's (autopilot.estimation)."""

    p_ned_m: tuple[float, float, float]
    psi_rad: float
    u_mps: float
    h_up_m: float
    v_ned_mps: tuple[float, float, float] | None = None
    airspeed_mps: float | None = None
    vehicle_wind_ne_mps: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "p_ned_m", _vec("OwnState.p_ned_m", self.p_ned_m))
        if self.vehicle_wind_ne_mps is not None:
            object.__setattr__(self, "vehicle_wind_ne_mps",
                               _vec("OwnState.vehicle_wind_ne_mps", self.vehicle_wind_ne_mps, 2))
        for name in ("psi_rad", "u_mps", "h_up_m"):
            object.__setattr__(self, name, _finite(f"OwnState.{name}", getattr(self, name)))
        if self.v_ned_mps is not None:
            object.__setattr__(self, "v_ned_mps", _vec("OwnState.v_ned_mps", self.v_ned_mps))
        if self.airspeed_mps is not None:
            object.__setattr__(
                self, "airspeed_mps", _finite("OwnState.airspeed_mps", self.airspeed_mps)
            )

    def wind_ne_mps(self) -> tuple[float, float] | None:
        """Horizontal wind estimate (m/s, north, east): v_ned - airspeed (cos psi, sin psi), the
        air velocity taken along the heading (no sideslip); None without v_ned_mps and
        airspeed_mps."""
        if self.v_ned_mps is None or self.airspeed_mps is None:
            return None
        return (
            self.v_ned_mps[0] - self.airspeed_mps * math.cos(self.psi_rad),
            self.v_ned_mps[1] - self.airspeed_mps * math.sin(self.psi_rad),
        )

    def drift_ne_mps(self) -> tuple[float, float]:
        """Horizontal ground velocity not produced by u along the heading (m/s, north, east)."""
        if self.v_ned_mps is None:
            return 0.0, 0.0
        return (
            self.v_ned_mps[0] - self.u_mps * math.cos(self.psi_rad),
            self.v_ned_mps[1] - self.u_mps * math.sin(self.psi_rad),
        )


@dataclass(frozen=True)
class LeaderState:
    """The leader as the follower knows it: position p_ned_m (m, NED), heading psi_rad (rad),
    ground velocity v_ned_mps (m/s, NED; its horizontal norm is the leader speed v_j), altitude
    h_up_m (m, up), and optionally its yaw rate r_radps (rad/s, clockwise positive, e.g. MAVLink
    ATTITUDE.yawspeed). With r_radps the line formation feeds the leader's turn forward (the
    outer follower flies faster, the inner one slower); without it the paper's eq. 25 law lags
    in turns by about asin(r l_d / (K_v v_j)) on the outside. formation_course_rad and
    formation_rate_radps: the course of the formation's frame (rad) and its rate (rad/s), the
    lead's track passed down the leader chain (autopilot.module); with place_reference
    "formation" the follower's place is laid out on it."""

    p_ned_m: tuple[float, float, float]
    psi_rad: float
    v_ned_mps: tuple[float, float, float]
    h_up_m: float
    r_radps: float | None = None
    formation_course_rad: float | None = None
    formation_rate_radps: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "p_ned_m", _vec("LeaderState.p_ned_m", self.p_ned_m))
        object.__setattr__(self, "v_ned_mps", _vec("LeaderState.v_ned_mps", self.v_ned_mps))
        for name in ("formation_course_rad", "formation_rate_radps"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, _finite(f"LeaderState.{name}", getattr(self, name)))
        for name in ("psi_rad", "h_up_m"):
            object.__setattr__(self, name, _finite(f"LeaderState.{name}", getattr(self, name)))
        if self.r_radps is not None:
            object.__setattr__(self, "r_radps", _finite("LeaderState.r_radps", self.r_radps))

    @property
    def speed_mps(self) -> float:
        """Horizontal ground speed (m/s): v_j of eqs. 18 and 25."""
        return math.hypot(self.v_ned_mps[0], self.v_ned_mps[1])


@dataclass(frozen=True)
class Target:
    """The lead's target point p_ned_m (m, NED); only its horizontal position is used (the lead's
    altitude comes from its formation row).

    final: the last target of the mission; the lead slows down and stops the row's distance short
    of it. For an intermediate waypoint (final = False) it keeps cruising; switching to the next
    waypoint is the caller's job. speed_mps: optional cap (m/s) below v_cruise_mps, e.g. from a
    mission speed change.

    course_rad: the course (rad) a path follower commands toward the target
    (airship_common.navigation, e.g. along a mission leg); when given, the target attractor has
    its fixed point there instead of at the bearing to p_ned_m, with strength lambda_path and the
    path's course rate course_rate_radps (rad/s) fed forward."""

    p_ned_m: tuple[float, float, float]
    final: bool = True
    speed_mps: float | None = None
    course_rad: float | None = None
    course_rate_radps: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "p_ned_m", _vec("Target.p_ned_m", self.p_ned_m))
        if self.course_rad is not None:
            object.__setattr__(self, "course_rad", _finite("Target.course_rad", self.course_rad))
        object.__setattr__(
            self, "course_rate_radps", _finite("Target.course_rate_radps", self.course_rate_radps))
        if self.speed_mps is not None:
            v = _finite("Target.speed_mps", self.speed_mps)
            if v < 0.0:
                raise ParameterError("Target.speed_mps", f"{v} < 0")
            object.__setattr__(self, "speed_mps", v)


@dataclass(frozen=True)
class Obstacle:
    """A round obstacle (radius_m, m) given either by its centre p_ned_m (m, NED) or as seen by a
    sensor: bearing_rad relative to the own heading (rad, clockwise = to the right) and horizontal
    distance_m (m) to its centre. Use the classmethods ``at`` and ``seen``. closing_mps: how fast
    its range shrinks (m/s, positive = approaching; autopilot.proximity measures it), None =
    unknown, taken as static (heading.approach_weight). mate: it is (near) a place of the lead's
    own formation: avoided, but not widened by the formation's reach (footprint_repeller)."""

    radius_m: float
    p_ned_m: tuple[float, float, float] | None = None
    bearing_rad: float | None = None
    distance_m: float | None = None
    closing_mps: float | None = None
    mate: bool = False

    def __post_init__(self) -> None:
        r = _finite("Obstacle.radius_m", self.radius_m)
        if r < 0.0:
            raise ParameterError("Obstacle.radius_m", f"{r} < 0")
        object.__setattr__(self, "radius_m", r)
        by_position = self.p_ned_m is not None
        by_sensor = self.bearing_rad is not None or self.distance_m is not None
        if by_position == by_sensor:
            raise ParameterError("Obstacle", "give either p_ned_m or bearing_rad + distance_m")
        if by_position:
            object.__setattr__(self, "p_ned_m", _vec("Obstacle.p_ned_m", self.p_ned_m))  # type: ignore[arg-type]
        else:
            if self.bearing_rad is None or self.distance_m is None:
                raise ParameterError(
                    "Obstacle", "a sensed obstacle needs both bearing_rad and distance_m"
                )
            object.__setattr__(
                self, "bearing_rad", _finite("Obstacle.bearing_rad", self.bearing_rad)
            )
            d = _finite("Obstacle.distance_m", self.distance_m)
            if d < 0.0:
                raise ParameterError("Obstacle.distance_m", f"{d} < 0")
            object.__setattr__(self, "distance_m", d)
        if self.closing_mps is not None:
            object.__setattr__(
                self, "closing_mps", _finite("Obstacle.closing_mps", self.closing_mps)
            )

    @classmethod
    def at(cls, p_ned_m: Sequence[float], radius_m: float) -> Obstacle:
        """Obstacle with its centre at p_ned_m (m, NED)."""
        return cls(radius_m=radius_m, p_ned_m=tuple(p_ned_m))  # type: ignore[arg-type]

    @classmethod
    def seen(
        cls,
        bearing_rad: float,
        distance_m: float,
        radius_m: float,
        closing_mps: float | None = None,
    ) -> Obstacle:
        """Obstacle seen at bearing_rad from the own heading (rad, clockwise) and distance_m (m),
        closing at closing_mps (m/s) if known."""
        return cls(
            radius_m=radius_m,
            bearing_rad=bearing_rad,
            distance_m=distance_m,
            closing_mps=closing_mps,
        )

    def direction_and_distance(self, own: OwnState) -> tuple[float, float]:
        """(psi_obs, d_centre): world direction (rad, NED) and horizontal distance (m) to the centre."""
        if self.p_ned_m is not None:
            return hd.bearing(own.p_ned_m, self.p_ned_m), hd.horizontal_distance(
                own.p_ned_m, self.p_ned_m
            )
        return hd.wrap(own.psi_rad + self.bearing_rad), self.distance_m  # type: ignore[operator,return-value]


@dataclass(frozen=True)
class FormationReferences:
    """What the controller asks of the vehicle: heading psi_d_rad (rad, NED), forward speed u_d_mps
    (m/s), altitude h_d_up_m (m, up), and feed-forward rates r_ff_radps = d psi_d/dt (rad/s,
    without the noise), u_dot_ff_mps2 = dv/dt (m/s^2), h_dot_ff_mps = d h_d/dt (m/s). Maps 1:1 onto
    airship_sitl.control.references.HeadingSpeedAltitude."""

    psi_d_rad: float
    u_d_mps: float
    h_d_up_m: float
    r_ff_radps: float
    h_dot_ff_mps: float
    u_dot_ff_mps2: float = 0.0
