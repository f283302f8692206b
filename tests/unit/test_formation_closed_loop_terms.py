"""Properties of the terms the closed loop on the full physics needed beyond the paper
(autopilot.dynamics.heading: anticipated_geometry, place_heading_offset, stiffened_bearing):
each vanishes where the paper's formation is already exact, and each has the sign and size its
derivation says."""

import math

import pytest

from autopilot.dynamics.heading import (
    anticipated_geometry,
    bearing,
    bearing_stiffness,
    horizontal_distance,
    place_heading_offset,
    place_proximity,
    stiffened_bearing,
    wrap,
)


def _place(
    p_j: tuple[float, float], psi_j: float, l_d: float, dgamma: float
) -> tuple[float, float]:
    return (p_j[0] - l_d * math.cos(psi_j - dgamma), p_j[1] - l_d * math.sin(psi_j - dgamma))


def test_without_anticipation_or_relative_motion_the_geometry_is_the_measured_one() -> None:
    p_i, p_j = (3.0, -4.0, 0.0), (30.0, 10.0, 0.0)
    g, l = anticipated_geometry(p_i, p_j, (2.0, 0.5, 0.0), (2.0, 0.5, 0.0), 4.0)
    assert g == pytest.approx(bearing(p_i, p_j))
    assert l == pytest.approx(horizontal_distance(p_i, p_j))
    g0, l0 = anticipated_geometry(p_i, p_j, (0.0, 3.0, 0.0), (2.0, 0.0, 0.0), 0.0)
    assert g0 == pytest.approx(bearing(p_i, p_j))
    assert l0 == pytest.approx(horizontal_distance(p_i, p_j))


def test_a_follower_drifting_away_sideways_sees_its_leader_further_ahead() -> None:
    """Line on the right of a north-flying leader, follower drifting east (away) at 0.5 m/s:
    4 s ahead the distance is 2 m larger."""
    p_j, p_i = (0.0, 0.0, 0.0), (0.0, 30.0, 0.0)
    g, l = anticipated_geometry(p_i, p_j, (2.5, 0.5, 0.0), (2.5, 0.0, 0.0), 4.0)
    assert l == pytest.approx(32.0)
    assert g == pytest.approx(-math.pi / 2)


@pytest.mark.parametrize("dgamma_deg", [0.0, 45.0, -45.0, 90.0, -90.0])
def test_a_rigid_turn_at_the_leaders_yaw_rate_is_not_anticipated(dgamma_deg: float) -> None:
    """Follower exactly at its place, moving with the formation turning at r_j: the anticipated
    geometry is the measured one, so a steady turn leaves no bias."""
    r, psi_j, l_d, g = 0.02, 0.3, 30.0, math.radians(dgamma_deg)
    p_j = (100.0, 50.0)
    v_j = (2.5 * math.cos(psi_j), 2.5 * math.sin(psi_j))
    p_i = _place(p_j, psi_j, l_d, g)
    d = (p_i[0] - p_j[0], p_i[1] - p_j[1])
    v_i = (v_j[0] - r * d[1], v_j[1] + r * d[0])
    ga, la = anticipated_geometry((*p_i, 0.0), (*p_j, 0.0), (*v_i, 0.0), (*v_j, 0.0), 4.0, r)
    assert la == pytest.approx(l_d)
    assert wrap(ga - (psi_j - g)) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("dgamma_deg", [0.0, 30.0, -45.0, 90.0, -90.0])
def test_straight_flight_needs_no_heading_offset_even_in_a_crosswind(dgamma_deg: float) -> None:
    psi_j = 0.4
    wind = (0.3, -0.5)  # the same wind at both airships, known to the follower
    v_j = (2.5 * math.cos(psi_j) + wind[0], 2.5 * math.sin(psi_j) + wind[1], 0.0)
    delta = place_heading_offset(psi_j, v_j, 0.0, 30.0, math.radians(dgamma_deg), wind)
    assert delta == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("dgamma_deg", [0.0, 45.0, -90.0])
def test_a_leader_drifting_in_a_gust_the_follower_does_not_feel_is_matched(
    dgamma_deg: float,
) -> None:
    psi_j = 0.4
    drift = math.radians(8.0)  # the leader's ground velocity 8 deg off its heading, calm here
    v_j = (2.5 * math.cos(psi_j + drift), 2.5 * math.sin(psi_j + drift), 0.0)
    delta = place_heading_offset(psi_j, v_j, 0.0, 30.0, math.radians(dgamma_deg), (0.0, 0.0))
    assert delta == pytest.approx(drift)
    # without a wind estimate the drift may be a shared wind: only the turn is fed forward
    assert place_heading_offset(psi_j, v_j, 0.0, 30.0, math.radians(dgamma_deg)) == pytest.approx(
        0.0, abs=1e-12
    )


def test_the_column_place_swings_to_the_outside_of_a_turn_by_atan_r_l_over_v() -> None:
    r, v, l_d = 0.01, 2.5, 30.0
    delta = place_heading_offset(0.0, (v, 0.0, 0.0), r, l_d, 0.0)
    assert delta == pytest.approx(-math.atan(r * l_d / v))
    assert place_heading_offset(0.0, (v, 0.0, 0.0), -r, l_d, 0.0) == pytest.approx(-delta)


@pytest.mark.parametrize("dgamma_deg", [90.0, -90.0])
def test_the_line_place_only_changes_speed_in_a_turn(dgamma_deg: float) -> None:
    delta = place_heading_offset(0.0, (2.5, 0.0, 0.0), 0.02, 30.0, math.radians(dgamma_deg))
    assert delta == pytest.approx(0.0, abs=1e-12)


def test_the_heading_offset_fades_out_for_a_leader_at_rest_and_is_capped() -> None:
    assert place_heading_offset(0.0, (0.0, 0.0, 0.0), 0.05, 30.0, 0.0) == 0.0
    assert abs(place_heading_offset(0.0, (0.1, 0.0, 0.0), 0.05, 30.0, 0.0)) <= math.pi / 4 + 1e-12
    assert place_heading_offset(0.0, (2.5, 0.0, 0.0), 1.0, 30.0, 0.0) == pytest.approx(-math.pi / 4)


@pytest.mark.parametrize("dgamma_deg", [0.0, 45.0, -45.0])
def test_the_stiffened_bearing_is_gamma_at_the_place_and_counts_the_error_twice(
    dgamma_deg: float,
) -> None:
    psi_j, g = 0.2, math.radians(dgamma_deg)
    at_place = psi_j - g
    assert stiffened_bearing(at_place, psi_j, g, 1.0) == pytest.approx(at_place)
    err = math.radians(3.0)
    assert stiffened_bearing(at_place + err, psi_j, g, 1.0) == pytest.approx(at_place + 2 * err)
    assert stiffened_bearing(at_place + err, psi_j, g, 0.0) == pytest.approx(at_place + err)


@pytest.mark.parametrize("dgamma_deg", [0.0, 45.0, -90.0])
def test_place_proximity_is_one_at_the_place_and_fades_with_bearing_and_distance_error(
    dgamma_deg: float,
) -> None:
    psi_j, g, l_d, sigma = 0.3, math.radians(dgamma_deg), 30.0, 0.35
    at_place = psi_j - g
    assert place_proximity(at_place, l_d, psi_j, l_d, g, sigma) == pytest.approx(1.0)
    one_sigma = place_proximity(at_place + sigma, l_d, psi_j, l_d, g, sigma)
    assert one_sigma == pytest.approx(math.exp(-0.5))
    assert place_proximity(at_place, l_d * (1 + sigma), psi_j, l_d, g, sigma) == pytest.approx(
        math.exp(-0.5)
    )
    assert place_proximity(at_place + math.pi, l_d, psi_j, l_d, g, sigma) < 1e-10


@pytest.mark.parametrize("dgamma_deg", [0.0, 45.0, -45.0])
def test_in_wind_the_offset_heading_moves_the_follower_with_its_turning_place(
    dgamma_deg: float,
) -> None:
    """Leader turning at r in a 2 m/s wind, heading along its air velocity: a follower heading
    psi_j + delta, at the air speed that the place needs, moves over ground exactly with it."""
    r, l_d, g = 0.01, 30.0, math.radians(dgamma_deg)
    wind = (-1.0, -math.sqrt(3.0))  # 2 m/s from 060 deg
    psi_j = 1.2
    v_j = (3.5 * math.cos(psi_j) + wind[0], 3.5 * math.sin(psi_j) + wind[1], 0.0)
    d = (-l_d * math.cos(psi_j - g), -l_d * math.sin(psi_j - g))
    v_place = (v_j[0] - r * d[1], v_j[1] + r * d[0])
    delta = place_heading_offset(psi_j, v_j, r, l_d, g, wind)
    air = math.hypot(v_place[0] - wind[0], v_place[1] - wind[1])
    v_follower = (air * math.cos(psi_j + delta) + wind[0], air * math.sin(psi_j + delta) + wind[1])
    assert v_follower == pytest.approx(v_place, abs=1e-9)
    assert delta != pytest.approx(place_heading_offset(psi_j, v_j, r, l_d, g), abs=1e-3)


def test_the_bearing_stiffness_keeps_the_sideways_rate_beyond_the_reference_distance() -> None:
    k, l_ref, v = 1.0, 30.0, 2.5
    assert bearing_stiffness(k, 20.0, l_ref) == pytest.approx(k)
    assert bearing_stiffness(k, 30.0, l_ref) == pytest.approx(k)
    for l_d in (45.0, 60.0, 120.0):
        # sideways loop rate (1 + k_eff) v / l_d equals that of the reference distance
        assert (1.0 + bearing_stiffness(k, l_d, l_ref)) * v / l_d == pytest.approx(
            (1.0 + k) * v / l_ref
        )
