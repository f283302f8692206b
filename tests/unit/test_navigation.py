"""airship_common.navigation (docs/navigation.md): the wind triangle, legs, vector fields, fly-by
corners and the pass test, checked against their definitions and closed loops on a point."""

from __future__ import annotations

import math

import pytest

from airship_common.navigation import (
    Corner,
    Leg,
    PathGains,
    Route,
    arc_course,
    corner_radius_fit,
    ground_speed_band,
    line_course,
    passed,
    wind_triangle,
    wrap_pi,
)


@pytest.mark.parametrize("chi_deg", [0.0, 37.0, 90.0, 200.0, -120.0])
@pytest.mark.parametrize("wind", [(0.0, 0.0), (0.0, -1.3), (1.0, 0.8), (-1.5, 0.0)])
def test_the_air_vector_makes_the_course_good(chi_deg: float, wind: tuple[float, float]) -> None:
    """nav. 1: V_a e(psi) + w is the asked ground velocity; u is its part along the heading."""
    chi = math.radians(chi_deg)
    av = wind_triangle(chi, 2.5, *wind, v_a_min_mps=0.0, v_a_max_mps=10.0)
    g = (av.v_a_mps * math.cos(av.psi_rad) + wind[0], av.v_a_mps * math.sin(av.psi_rad) + wind[1])
    assert g == pytest.approx((2.5 * math.cos(chi), 2.5 * math.sin(chi)), abs=1e-9)
    assert av.v_g_mps == pytest.approx(2.5)
    assert av.u_mps == pytest.approx(g[0] * math.cos(av.psi_rad) + g[1] * math.sin(av.psi_rad))


def test_a_crosswind_is_met_by_crabbing_into_it() -> None:
    """North at 2.5 m/s with 1.3 m/s from the east: head asin(1.3 / V_a) east of north."""
    av = wind_triangle(0.0, 2.5, 0.0, -1.3)
    assert av.psi_rad == pytest.approx(math.atan2(1.3, 2.5))
    assert av.v_a_mps == pytest.approx(math.hypot(2.5, 1.3))


def test_the_airspeed_floor_raises_the_ground_speed_in_a_tailwind() -> None:
    """nav. 2: 1 m/s asked with 1.5 m/s of tailwind: the airship flies 0.5 m/s forward through
    the air and makes 2 m/s over ground, heading along its course."""
    av = wind_triangle(0.0, 1.0, 1.5, 0.0, v_a_min_mps=0.5)
    assert av.psi_rad == pytest.approx(0.0) and av.v_a_mps == pytest.approx(0.5)
    assert av.v_g_mps == pytest.approx(2.0)


def test_the_airspeed_ceiling_lowers_the_ground_speed_into_the_wind() -> None:
    """nav. 3: 3 m/s asked into 1.5 m/s with a 4 m/s ceiling: 2.5 m/s over ground."""
    av = wind_triangle(0.0, 3.0, -1.5, 0.0, v_a_max_mps=4.0)
    assert av.v_a_mps == pytest.approx(4.0) and av.v_g_mps == pytest.approx(2.5)


def test_a_crosswind_beyond_the_ceiling_is_met_square() -> None:
    av = wind_triangle(0.0, 2.0, 0.0, -5.0, v_a_max_mps=4.0)
    assert av.psi_rad == pytest.approx(math.pi / 2) and av.v_a_mps == pytest.approx(4.0)


@pytest.mark.parametrize("chi_deg", [0.0, 60.0, 135.0, -90.0])
def test_the_ground_speed_band_is_what_the_triangle_makes_good(chi_deg: float) -> None:
    """nav. 4 against nav. 1-3: at the band's ends the air vector sits on its limits."""
    chi, w = math.radians(chi_deg), (0.6, -1.1)
    lo, hi = ground_speed_band(chi, *w, 0.5, 3.4)
    top = wind_triangle(chi, hi + 1.0, *w, 0.5, 3.4)
    assert top.v_g_mps == pytest.approx(hi) and top.v_a_mps == pytest.approx(3.4)
    bottom = wind_triangle(chi, max(lo - 1.0, 0.0), *w, 0.5, 3.4)
    assert bottom.v_g_mps == pytest.approx(lo)


def test_along_and_cross_track_of_a_leg() -> None:
    """nav. 5: a leg north-east; a point 10 m along and 3 m to its right."""
    leg = Leg((0.0, 0.0), (100.0, 100.0))
    c = math.radians(45.0)
    right = (-math.sin(c), math.cos(c))   # e(chi + 90 deg): to the right of a course chi
    p = (10.0 * math.cos(c) + 3.0 * right[0], 10.0 * math.sin(c) + 3.0 * right[1])
    s, e_y = leg.along_cross(p)
    assert (s, e_y) == pytest.approx((10.0, 3.0))


@pytest.mark.parametrize("e0", [-60.0, -5.0, 5.0, 60.0])
def test_a_point_on_the_line_field_converges_to_the_leg(e0: float) -> None:
    """nav. 6 on a unicycle with a first-order course lag: from either side onto the line, never
    crossing it at more than chi_inf."""
    g = PathGains()
    n, e, chi = 0.0, e0, 0.0
    worst = 0.0
    for _ in range(3000):
        chi_c = line_course(0.0, e, g.k_line_per_m, g.chi_inf_rad)
        chi += 0.1 * 0.3 * wrap_pi(chi_c - chi)
        worst = max(worst, abs(chi))
        n += 0.1 * 2.5 * math.cos(chi)
        e += 0.1 * 2.5 * math.sin(chi)
    assert abs(e) < 0.2
    assert worst <= g.chi_inf_rad + 1e-9


def test_the_arc_field_is_tangent_on_the_circle_and_points_in_from_outside() -> None:
    """nav. 7, a right (clockwise) turn about the origin of radius 50 m."""
    on = arc_course((0.0, 0.0), 50.0, 1, (0.0, -50.0), 0.02, 2.5)
    assert on.chi_rad == pytest.approx(0.0, abs=1e-12)   # west of the centre, heading north
    assert on.chi_dot_radps == pytest.approx(2.5 / 50.0)
    assert on.path_course_rad == pytest.approx(0.0, abs=1e-12)
    far = arc_course((0.0, 0.0), 50.0, 1, (0.0, -5000.0), 0.02, 2.5)
    assert far.chi_rad == pytest.approx(math.pi / 2, abs=0.02)   # toward the centre
    assert abs(far.chi_dot_radps) < 1e-4


def test_a_corner_starts_its_arc_r_tan_half_theta_before_the_waypoint() -> None:
    """nav. 8 and the arc's geometry: a 90 deg right turn of R = 60 m at (500, 0)."""
    c = Corner((500.0, 0.0), 0.0, math.pi / 2, 60.0)
    assert c.theta_rad == pytest.approx(math.pi / 2) and c.direction == 1
    assert c.lead_in_m == pytest.approx(60.0)
    assert c.centre_ne == pytest.approx((440.0, 60.0))
    assert c.closest_m == pytest.approx(60.0 * (math.sqrt(2.0) - 1.0))
    assert corner_radius_fit(math.pi / 2, 200.0, 100.0, 500.0) == pytest.approx(50.0)


def test_a_waypoint_is_passed_on_the_bisector() -> None:
    """nav. 9: a right turn at the origin from north to east; the arc's midpoint lies on the
    bisector; the last waypoint is passed on the line square to the leg."""
    c = Corner((0.0, 0.0), 0.0, math.pi / 2, 60.0)
    cn, ce = c.centre_ne
    mid = (cn + 60.0 * math.cos(math.radians(-45.0)), ce + 60.0 * math.sin(math.radians(-45.0)))
    assert passed((0.0, 0.0), 0.0, math.pi / 2, mid)
    assert passed((0.0, 0.0), 0.0, math.pi / 2, (mid[0] - 0.5, mid[1] + 0.6))
    assert not passed((0.0, 0.0), 0.0, math.pi / 2, (mid[0] - 1.0, mid[1] - 1.0))
    assert passed((0.0, 0.0), 0.0, None, (0.1, -80.0)) and not passed((0.0, 0.0), 0.0, None, (-0.1, 80.0))


def test_a_route_flies_its_corner_and_passes_every_waypoint() -> None:
    """nav. 10 on a unicycle: a 500 m square's first two corners with 100 m fly-bys; it never
    strays over 2 m from the path and passes each waypoint by the bisector."""
    route = Route(((0.0, 0.0), (500.0, 0.0), (500.0, 500.0), (0.0, 500.0)), (0.0, 100.0, 100.0, 0.0))
    g = PathGains()
    n, e, chi, k, v = 0.0, 0.0, 0.0, 1, 2.5
    passed_at = []
    worst = 0.0
    for step in range(8000):
        if k < 3 and route.passed(k, (n, e)):
            passed_at.append(step)
            k += 1
        cmd = route.command(k, (n, e), v, g)
        worst = max(worst, abs(cmd.e_y_m))
        chi += 0.1 * (0.5 * wrap_pi(cmd.chi_rad - chi) + cmd.chi_dot_radps)
        n += 0.1 * v * math.cos(chi)
        e += 0.1 * v * math.sin(chi)
        if k == 3 and route.leg(3).along_cross((n, e))[0] > 250.0:
            break
    assert len(passed_at) == 2
    assert worst < 2.0
