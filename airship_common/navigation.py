"""Navigation over ground in wind: the wind triangle, straight legs and fly-by turns.

Pure functions and small frozen dataclasses; local NED (north, east) in m, angles clockwise
from north in rad, speeds in m/s. Used by the vehicle's own guidance (airship_sitl) and by the
lead's formation module (autopilot); docs/navigation.md derives each form.

Wind triangle (docs/navigation.md section 1): ground velocity = air velocity + wind,
v_g e(chi) = V_a e(psi) + w, e(a) = (cos a, sin a). To make good the course chi at ground speed
v_g the airship heads along the air velocity a = v_g e(chi) - w.

Legs (section 2): a leg runs from point A to point B; its course chi_q = bearing(A -> B), the
along-track distance s = (p - A) . e(chi_q), the cross-track error e_y = (p - A) x e(chi_q),
positive to the right of the track.

Path following (section 3): the course commanded on a straight leg is the guiding vector field
of Nelson et al. (2007) chi_c = chi_q - chi_inf (2/pi) atan(k e_y); on a circular arc, centre c,
radius R, direction lam (+1 clockwise = a right turn), chi_c = phi + lam (pi/2 + atan(k (rho - R))),
phi and rho the bearing and distance of p from c. Both converge to the path from either side.

Fly-by turns (section 4): a corner at waypoint W between an incoming leg of course chi_in and an
outgoing one of course chi_out turns by theta = wrap(chi_out - chi_in); flown on an arc of radius
R tangent to both legs, the turn starts a = R tan(|theta|/2) before W. The arc's midpoint lies on
the corner's bisector, and a waypoint counts as passed once the vehicle is beyond that bisector
(for the last waypoint, beyond the line through it square to the leg): a passed waypoint is
never orbited.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

HALF_PI = 0.5 * math.pi


def wrap_pi(a: float) -> float:
    """Angle a (rad) wrapped to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


# ------------------------------------------------------------------------------------------
# 1. Wind triangle
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class AirVector:
    """What the airship must fly to make good a ground velocity: heading psi_rad (rad), airspeed
    v_a_mps (m/s), and u_mps (m/s), the ground velocity's component along the heading (the
    forward speed the low-level control tracks, body-x over ground); v_g_mps (m/s) is the ground
    speed along the course it then makes good (>= the one asked for where the airspeed floor
    binds, <= it where the ceiling does)."""

    psi_rad: float
    v_a_mps: float
    u_mps: float
    v_g_mps: float


def wind_triangle(chi_rad: float, v_g_mps: float, w_n_mps: float, w_e_mps: float,
                  v_a_min_mps: float = 0.0, v_a_max_mps: float = math.inf) -> AirVector:
    """Heading and airspeed that make good the course chi_rad at ground speed v_g_mps in the
    wind (w_n_mps, w_e_mps) (m/s, the velocity of the air over ground): air velocity
    a = v_g e(chi) - w (docs/navigation.md nav. 1).

    The airship always moves forward through the air along its course: where a's component along
    chi falls below v_a_min_mps (a tailwind as fast as the ground speed asked for), the ground
    speed is raised until it does not (nav. 2). Where |a| exceeds v_a_max_mps the ground speed is
    lowered to what v_a_max_mps makes good along chi (nav. 3); where the crosswind alone exceeds
    v_a_max_mps, chi cannot be made good and the airship heads square into the cross component
    at v_a_max_mps."""
    return AirVector(*wind_triangle_values(chi_rad, v_g_mps, w_n_mps, w_e_mps, v_a_min_mps,
                                           v_a_max_mps))


def wind_triangle_values(chi_rad: float, v_g_mps: float, w_n_mps: float, w_e_mps: float,
                         v_a_min_mps: float, v_a_max_mps: float) -> tuple[float, float, float, float]:
    """wind_triangle as a plain tuple (psi_rad, v_a_mps, u_mps, v_g_mps): math only, so the
    vehicle's compiled low-level control compiles this very function (numba)."""
    c, s = math.cos(chi_rad), math.sin(chi_rad)
    w_par = w_n_mps * c + w_e_mps * s
    w_perp = -w_n_mps * s + w_e_mps * c   # wind component to the right of the course
    a_par = v_g_mps - w_par
    if a_par < v_a_min_mps:
        a_par = v_a_min_mps
    a_perp = -w_perp
    if a_par * a_par + a_perp * a_perp > v_a_max_mps * v_a_max_mps:
        if abs(a_perp) >= v_a_max_mps:
            a_perp = math.copysign(v_a_max_mps, a_perp)
            a_par = 0.0
        else:
            a_par = math.sqrt(v_a_max_mps * v_a_max_mps - a_perp * a_perp)
    a_n = a_par * c - a_perp * s
    a_e = a_par * s + a_perp * c
    v_a = math.sqrt(a_n * a_n + a_e * a_e)
    psi = math.atan2(a_e, a_n) if v_a > 0.0 else chi_rad
    cp, sp = math.cos(psi), math.sin(psi)
    g_n, g_e = a_n + w_n_mps, a_e + w_e_mps
    return psi, v_a, g_n * cp + g_e * sp, g_n * c + g_e * s


def ground_speed_band(chi_rad: float, w_n_mps: float, w_e_mps: float, v_a_min_mps: float,
                      v_a_max_mps: float) -> tuple[float, float]:
    """(v_min, v_max) (m/s): the ground speeds along chi_rad that an airship flying forward
    through the air at an airspeed in [v_a_min_mps, v_a_max_mps] can make good in the wind
    (w_n_mps, w_e_mps) (docs/navigation.md nav. 4): v_min = w_par + v_a_min,
    v_max = w_par + sqrt(v_a_max^2 - w_perp^2); (v_max, v_max) = both w_par when the cross
    component alone exceeds v_a_max (the course cannot be held)."""
    c, s = math.cos(chi_rad), math.sin(chi_rad)
    w_par = w_n_mps * c + w_e_mps * s
    w_perp = -w_n_mps * s + w_e_mps * c
    room = v_a_max_mps * v_a_max_mps - w_perp * w_perp
    v_max = w_par + math.sqrt(room) if room > 0.0 else w_par
    v_min = min(w_par + v_a_min_mps, v_max)
    return max(0.0, v_min), max(0.0, v_max)


# ------------------------------------------------------------------------------------------
# 2. Legs
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Leg:
    """A straight leg from a_ne (m, north/east) to b_ne."""

    a_ne: tuple[float, float]
    b_ne: tuple[float, float]

    @property
    def length_m(self) -> float:
        return math.hypot(self.b_ne[0] - self.a_ne[0], self.b_ne[1] - self.a_ne[1])

    @property
    def course_rad(self) -> float:
        """chi_q (rad): bearing a -> b (0 for a leg of zero length)."""
        return math.atan2(self.b_ne[1] - self.a_ne[1], self.b_ne[0] - self.a_ne[0])

    def along_cross(self, p_ne: tuple[float, ...]) -> tuple[float, float]:
        """(s, e_y) (m): along-track distance from a and cross-track error, positive to the
        right of the track (docs/navigation.md nav. 5)."""
        chi = self.course_rad
        dn, de = p_ne[0] - self.a_ne[0], p_ne[1] - self.a_ne[1]
        c, s = math.cos(chi), math.sin(chi)
        return dn * c + de * s, -dn * s + de * c


# ------------------------------------------------------------------------------------------
# 3. Path following: guiding vector fields
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CourseCommand:
    """The path follower's output: commanded course chi_rad (rad), its rate along the path
    chi_dot_radps (rad/s, the path's curvature times the ground speed: feed-forward), and the
    cross-track error e_y_m (m, positive right of the path; for an arc, rho - R times the turn
    direction, positive outside a right turn... see docs/navigation.md nav. 7)."""

    chi_rad: float
    chi_dot_radps: float
    e_y_m: float
    path_course_rad: float = 0.0
    """The path's own course (rad) at the point nearest the vehicle (the leg's, or the arc's
    tangent): the track, without the field's correction toward it."""


def line_course(chi_q_rad: float, e_y_m: float, k_per_m: float, chi_inf_rad: float) -> float:
    """Course (rad) commanded on a straight leg of course chi_q_rad at cross-track error e_y_m
    (m, positive right): chi_q - chi_inf (2/pi) atan(k e_y) (Nelson et al. 2007;
    docs/navigation.md nav. 6). The vehicle converges to the line from either side, crossing it
    at no more than chi_inf."""
    return chi_q_rad - chi_inf_rad * (2.0 / math.pi) * math.atan(k_per_m * e_y_m)


def arc_course(centre_ne: tuple[float, float], radius_m: float, direction: int,
               p_ne: tuple[float, ...], k_per_m: float, v_g_mps: float) -> CourseCommand:
    """Course (rad) commanded on a circular arc about centre_ne (m) of radius_m, flown clockwise
    (direction +1, a right turn) or anticlockwise (-1) (docs/navigation.md nav. 7):
    chi_c = phi + lam (pi/2 + atan(k (rho - R))), with the arc's course rate lam v_g / R as
    feed-forward (faded out far from the arc, where the field points across it)."""
    dn, de = p_ne[0] - centre_ne[0], p_ne[1] - centre_ne[1]
    phi = math.atan2(de, dn)
    rho = math.hypot(dn, de)
    err = rho - radius_m
    chi = phi + direction * (HALF_PI + math.atan(k_per_m * err))
    near = 1.0 / (1.0 + (k_per_m * err) ** 2)
    return CourseCommand(wrap_pi(chi), direction * v_g_mps / max(radius_m, 1e-6) * near,
                         direction * err, wrap_pi(phi + direction * HALF_PI))


# ------------------------------------------------------------------------------------------
# 4. Fly-by corners
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Corner:
    """A fly-by turn at waypoint wp_ne (m) from course chi_in_rad to chi_out_rad (rad) on an arc
    of radius_m (m); theta_rad = wrap(chi_out - chi_in), positive = a right turn."""

    wp_ne: tuple[float, float]
    chi_in_rad: float
    chi_out_rad: float
    radius_m: float

    @property
    def theta_rad(self) -> float:
        return wrap_pi(self.chi_out_rad - self.chi_in_rad)

    @property
    def direction(self) -> int:
        """+1 right (clockwise), -1 left."""
        return 1 if self.theta_rad >= 0.0 else -1

    @property
    def lead_in_m(self) -> float:
        """a = R tan(|theta|/2) (m): how far before the waypoint the arc starts (nav. 8)."""
        return self.radius_m * math.tan(0.5 * min(abs(self.theta_rad), math.radians(179.0)))

    @property
    def centre_ne(self) -> tuple[float, float]:
        """The arc's centre (m): R to the inside of the incoming leg, a before the waypoint."""
        a, lam = self.lead_in_m, self.direction
        c, s = math.cos(self.chi_in_rad), math.sin(self.chi_in_rad)
        n0, e0 = self.wp_ne[0] - a * c, self.wp_ne[1] - a * s
        return n0 - lam * self.radius_m * s, e0 + lam * self.radius_m * c

    @property
    def closest_m(self) -> float:
        """How near the arc passes the waypoint (m): R (1/cos(theta/2) - 1)."""
        return self.radius_m * (1.0 / math.cos(0.5 * min(abs(self.theta_rad), math.radians(179.0))) - 1.0)


def corner_radius_fit(theta_rad: float, radius_m: float, len_in_m: float, len_out_m: float,
                      share: float = 0.5) -> float:
    """The largest arc radius (m) <= radius_m whose lead-in a = R tan(|theta|/2) takes at most
    `share` of each adjacent leg, so that the arcs of neighbouring corners do not overlap."""
    t = math.tan(0.5 * min(abs(theta_rad), math.radians(179.0)))
    if t <= 1e-9:
        return radius_m
    return min(radius_m, share * min(len_in_m, len_out_m) / t)


def passed(wp_ne: tuple[float, float], chi_in_rad: float, chi_out_rad: Optional[float],
           p_ne: tuple[float, ...]) -> bool:
    """Whether p_ne is beyond waypoint wp_ne (nav. 9): past the corner's bisector when an outgoing
    course chi_out_rad follows, past the line through wp square to the incoming course when it is
    the last (chi_out_rad None), or when the legs reverse (|theta| > 179 deg)."""
    n_n, n_e = math.cos(chi_in_rad), math.sin(chi_in_rad)
    if chi_out_rad is not None and abs(wrap_pi(chi_out_rad - chi_in_rad)) < math.radians(179.0):
        n_n += math.cos(chi_out_rad)
        n_e += math.sin(chi_out_rad)
    return (p_ne[0] - wp_ne[0]) * n_n + (p_ne[1] - wp_ne[1]) * n_e >= 0.0


@dataclass(frozen=True)
class PathGains:
    """Gains of the guiding vector fields: k_line_per_m and chi_inf_rad of the straight legs
    (nav. 6), k_arc_per_m of the arcs (nav. 7)."""

    k_line_per_m: float = 0.05
    chi_inf_rad: float = math.radians(60.0)
    k_arc_per_m: float = 0.05


def leg_command(leg: Leg, p_ne: tuple[float, ...], v_g_mps: float, gains: PathGains,
                corner_before: Optional[Corner] = None,
                corner_after: Optional[Corner] = None) -> CourseCommand:
    """Course command (nav. 10) for a vehicle flying `leg` toward its end, with the fly-by arc of
    the corner at the leg's start (corner_before: the vehicle has passed that waypoint and may
    still be on the arc's second half) and of the corner at its end (corner_after: the arc's
    first half, up to the bisector). Which element flies is chosen by the along-track distance:
    the arc of corner_before while s < its lead-in, the arc of corner_after once within its
    lead-in of the leg's end, the straight leg between."""
    s, e_y = leg.along_cross(p_ne)
    if corner_before is not None and abs(corner_before.theta_rad) > 1e-3 \
            and s < corner_before.lead_in_m:
        c = corner_before
        return arc_course(c.centre_ne, c.radius_m, c.direction, p_ne, gains.k_arc_per_m, v_g_mps)
    if corner_after is not None and abs(corner_after.theta_rad) > 1e-3 \
            and s > leg.length_m - corner_after.lead_in_m:
        c = corner_after
        return arc_course(c.centre_ne, c.radius_m, c.direction, p_ne, gains.k_arc_per_m, v_g_mps)
    chi_q = leg.course_rad
    return CourseCommand(wrap_pi(line_course(chi_q, e_y, gains.k_line_per_m, gains.chi_inf_rad)),
                         0.0, e_y, chi_q)


@dataclass(frozen=True)
class Route:
    """Points flown in order (m, north/east): points_ne[0] is where the first leg starts (the
    vehicle's position when it set out), points_ne[1:] the waypoints; radii_m[i] is the fly-by
    radius at points_ne[i] (0 or absent = a sharp corner, and the ends have none)."""

    points_ne: tuple[tuple[float, float], ...]
    radii_m: tuple[float, ...] = ()

    def leg(self, k: int) -> Leg:
        """Leg k (1 <= k < len(points)): points[k-1] -> points[k]."""
        return Leg(self.points_ne[k - 1], self.points_ne[k])

    def course_out(self, k: int) -> Optional[float]:
        """The course (rad) of the leg leaving points[k], None after the last."""
        return self.leg(k + 1).course_rad if k + 1 < len(self.points_ne) else None

    def corner(self, k: int) -> Optional[Corner]:
        """The fly-by corner at points[k] (1 <= k <= len - 2), None at the ends or with no
        radius. The radius is fitted to the adjacent legs (corner_radius_fit)."""
        if not 1 <= k < len(self.points_ne) - 1 or k >= len(self.radii_m) or self.radii_m[k] <= 0.0:
            return None
        leg_in, leg_out = self.leg(k), self.leg(k + 1)
        theta = wrap_pi(leg_out.course_rad - leg_in.course_rad)
        r = corner_radius_fit(theta, self.radii_m[k], leg_in.length_m, leg_out.length_m)
        return Corner(self.points_ne[k], leg_in.course_rad, leg_out.course_rad, r)

    def command(self, k: int, p_ne: tuple[float, ...], v_g_mps: float,
                gains: PathGains) -> CourseCommand:
        """Course command on leg k toward points[k] (leg_command, with its corners)."""
        return leg_command(self.leg(k), p_ne, v_g_mps, gains, self.corner(k - 1), self.corner(k))

    def passed(self, k: int, p_ne: tuple[float, ...]) -> bool:
        """Whether p_ne is beyond points[k] (nav. 9)."""
        return passed(self.points_ne[k], self.leg(k).course_rad, self.course_out(k), p_ne)
