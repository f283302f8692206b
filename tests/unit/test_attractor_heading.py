"""Heading dynamics: fixed points where the paper puts them, their stability (sign of dF/dpsi),
the oblique attractor on both sides and its shift with distance, and the gap/go-around bifurcation."""

import itertools
import math
import random

import pytest
from scipy.optimize import brentq

from autopilot.dynamics import heading as hd


def slope(f, psi: float, h: float = 1e-6) -> float:
    return (f(psi + h) - f(psi - h)) / (2.0 * h)


def fixed_points(f, n: int = 720) -> list[tuple[float, float]]:
    """All zeros of f on (-pi, pi] with the slope there (zeros where f jumps are skipped)."""
    grid = [-math.pi + 2.0 * math.pi * k / n for k in range(n + 1)]
    out = []
    for a, b in itertools.pairwise(grid):
        fa, fb = f(a), f(b)
        if fa == 0.0:
            out.append(a)
        elif fa * fb < 0.0:
            out.append(brentq(f, a, b, xtol=1e-12))
    return [(p, slope(f, p)) for p in out]


def attractors(f) -> list[float]:
    return [p for p, s in fixed_points(f) if s < 0.0]


@pytest.mark.parametrize("psi_tar", [0.3, -2.0, math.pi - 0.01, -math.pi + 0.01])
def test_target_attractor_and_opposite_repeller(psi_tar: float) -> None:
    lam = 0.1
    f = lambda p: hd.f_tar(p, psi_tar, lam)
    assert f(psi_tar) == pytest.approx(0.0, abs=1e-15)
    assert slope(f, psi_tar) == pytest.approx(-lam, rel=1e-6)
    assert slope(f, hd.wrap(psi_tar + math.pi)) == pytest.approx(lam, rel=1e-6)
    assert len(attractors(f)) == 1


def test_wrap_range() -> None:
    for a in (-7.0, -math.pi, 0.0, math.pi, 3.5, 100.0):
        w = hd.wrap(a)
        assert -math.pi < w <= math.pi
        assert math.sin(w) == pytest.approx(math.sin(a)) and math.cos(w) == pytest.approx(
            math.cos(a)
        )


def test_obstacle_is_a_repeller_whose_strength_and_width_grow_as_it_comes_closer() -> None:
    beta1, beta2, d_max, r_air = 0.5, 30.0, 100.0, 5.0
    near = hd.obstacle_repeller(1.0, 30.0, 10.0, r_air, beta1, beta2, d_max)
    far = hd.obstacle_repeller(1.0, 90.0, 10.0, r_air, beta1, beta2, d_max)
    too_far = hd.obstacle_repeller(1.0, 130.0, 10.0, r_air, beta1, beta2, d_max)
    assert near.lambda_obs > far.lambda_obs > 0.0 == too_far.lambda_obs
    assert near.sigma > far.sigma
    assert near.d_m == pytest.approx(15.0)
    f = lambda p: hd.f_obs(p, near.psi_obs, near.lambda_obs, near.sigma)
    assert f(1.0) == 0.0
    assert slope(f, 1.0) == pytest.approx(near.lambda_obs, rel=1e-6)
    # Limited angular range: three widths away the repeller is negligible.
    assert abs(f(1.0 + 3.0 * near.sigma)) < 0.02 * near.lambda_obs


def test_obstacle_straight_ahead_splits_the_target_attractor_into_pass_left_and_pass_right() -> (
    None
):
    rep = hd.obstacle_repeller(0.0, 40.0, 10.0, 5.0, 0.5, 30.0, 100.0)
    f = lambda p: hd.f_tar(p, 0.0, 0.08) + hd.f_obs(p, rep.psi_obs, rep.lambda_obs, rep.sigma)
    assert slope(f, 0.0) > 0.0  # the target direction has become a repeller
    att = attractors(f)
    assert len(att) == 2
    half_width = math.asin(10.0 / 40.0)
    assert min(att) < -half_width and max(att) > half_width  # both clear the obstacle's edges


def _gap_dynamics(gap_m: float, r_o: float = 8.0, d_ahead: float = 30.0, r_margin: float = 8.0):
    """Two round obstacles of radius r_o ahead at d_ahead, symmetric about the target direction 0,
    with gap_m between their edges; r_margin = airship half-width + safety margin."""
    y = r_o + gap_m / 2.0
    d_c = math.hypot(d_ahead, y)
    reps = [
        hd.obstacle_repeller(s * math.atan2(y, d_ahead), d_c, r_o, r_margin, 0.5, 30.0, 100.0)
        for s in (1.0, -1.0)
    ]
    return lambda p: hd.f_tar(p, 0.0, 0.08) + hd.f_obs_sum(p, reps)


def _gap_threshold(**kw) -> float:
    gaps = [0.25 * k for k in range(1, 161)]
    through = [slope(_gap_dynamics(g, **kw), 0.0) < 0.0 for g in gaps]
    # One bifurcation: closed below a threshold gap, open above it.
    assert not through[0] and through[-1]
    switch = through.index(True)
    assert all(through[switch:]) and not any(through[:switch])
    return gaps[switch]


@pytest.mark.parametrize("d_ahead", [20.0, 30.0, 40.0])
@pytest.mark.parametrize("r_o", [2.0, 8.0])
def test_two_close_obstacles_merge_into_one_repeller_and_a_wide_gap_is_flown_through(
    d_ahead: float, r_o: float
) -> None:
    r_air, margin = 5.0, 3.0
    threshold = _gap_threshold(r_o=r_o, d_ahead=d_ahead, r_margin=r_air + margin)
    # With the safety margin a gap is flown through only when it is wider than the airship.
    assert 2.0 * r_air < threshold < 2.0 * (r_air + margin) + 2.0
    closed = _gap_dynamics(threshold - 1.0, r_o=r_o, d_ahead=d_ahead, r_margin=r_air + margin)
    att = attractors(closed)
    edge = math.atan2(r_o + (threshold - 1.0) / 2.0 + r_o, d_ahead)
    assert len(att) == 2 and all(abs(a) > edge for a in att)  # around, not through
    opened = _gap_dynamics(threshold + 1.0, r_o=r_o, d_ahead=d_ahead, r_margin=r_air + margin)
    assert any(abs(a) < 1e-6 for a in attractors(opened))


def test_without_a_safety_margin_the_target_attractor_opens_gaps_narrower_than_the_airship() -> (
    None
):
    """Why the controller adds obstacle_margin_m: IECON's half-vehicle margin alone is not enough
    once the target attractor is superposed."""
    assert _gap_threshold(r_o=8.0, d_ahead=30.0, r_margin=5.0) < 10.0


def test_noise_pushes_the_state_off_a_repeller_in_finite_time() -> None:
    lam, dt, q = 0.1, 0.1, 1e-3
    f = lambda p: hd.f_tar(p, 0.0, lam)
    rng = random.Random(3)
    still, noisy = math.pi, math.pi
    for _ in range(1500):
        still += dt * f(still)
        noisy = hd.wrap(noisy + dt * f(noisy) + hd.noise_increment(rng.gauss(0.0, 1.0), q, dt))
    assert hd.wrap(still) == pytest.approx(math.pi)
    assert abs(noisy) < 0.1


@pytest.mark.parametrize("gamma", [0.4, math.pi - 0.05, -math.pi + 0.05])
def test_column_attractor_is_the_leader_direction(gamma: float) -> None:
    f = lambda p: hd.f_col(p, gamma, 0.25)
    att = attractors(f)
    assert len(att) == 1 and hd.wrap(att[0] - gamma) == pytest.approx(0.0, abs=1e-9)
    assert slope(f, gamma) == pytest.approx(-0.25, rel=1e-6)


@pytest.mark.parametrize("dgamma_deg", [45.0, -45.0, 90.0, -90.0, 20.0, -70.0])
def test_oblique_attractor_sits_at_gamma_plus_dgamma_at_the_desired_distance(
    dgamma_deg: float,
) -> None:
    gamma, dg, l_d, mu = 2.5, math.radians(dgamma_deg), 30.0, 3.0
    f = lambda p: hd.f_oblique(p, gamma, l_d, l_d, dg, 0.25, mu)
    att = attractors(f)
    assert len(att) == 1
    assert hd.wrap(att[0] - (gamma + dg)) == pytest.approx(0.0, abs=1e-9)
    assert slope(f, att[0]) == pytest.approx(
        -hd.oblique_relaxation_rate(l_d, l_d, dg, 0.25, mu), rel=1e-5
    )
    assert slope(f, att[0]) == pytest.approx(-0.25 * math.cos(hd.oblique_swing(dg)), rel=1e-5)
    assert slope(f, att[0]) <= -0.25 / math.sqrt(2.0) + 1e-9  # the rate the time-scale rules use


@pytest.mark.parametrize("dgamma_deg", [45.0, -45.0, 90.0, -90.0, 10.0, -10.0, 60.0])
def test_oblique_attractor_turns_toward_the_leader_when_too_far_and_away_when_too_close(
    dgamma_deg: float,
) -> None:
    """Both sides: too far -> heading closer to the leader's bearing gamma; too close -> further."""
    gamma, dg, l_d, mu, lam = -0.7, math.radians(dgamma_deg), 30.0, 3.0, 0.25
    previous_offset = None
    for l in (20.0, 26.0, 29.0, 30.0, 31.0, 34.0, 40.0):
        f = lambda p, l=l: hd.f_oblique(p, gamma, l, l_d, dg, lam, mu)
        (psi_star,) = attractors(f)
        assert slope(f, psi_star) < 0.0
        assert slope(f, psi_star) == pytest.approx(
            -hd.oblique_relaxation_rate(l, l_d, dg, lam, mu), rel=1e-4
        )
        assert psi_star == pytest.approx(hd.oblique_attractor(gamma, l, l_d, dg, mu), abs=1e-9)
        side = hd.wrap(psi_star - gamma)  # angle between heading and leader bearing
        offset = abs(side)
        if l > l_d:
            assert offset < abs(dg)
        elif l < l_d:
            assert offset > abs(dg)
        assert abs(offset - abs(dg)) < min(math.pi / 4.0, abs(dg))
        # Never swung past the leader's bearing onto the other side.
        assert math.copysign(1.0, side) == math.copysign(1.0, dg)
        if previous_offset is not None:
            assert offset < previous_offset  # monotonic shift with distance
        previous_offset = offset


def test_the_printed_oblique_signs_turn_the_wrong_way_on_the_left_side() -> None:
    """Eqs. 21/23 as printed (s = +1) vs corrected: for dgamma < 0 the printed attractor turns away
    from the leader when the follower is too far, i.e. the follower would run away."""
    gamma, dg, l, l_d, mu, lam = 0.0, -math.pi / 4, 40.0, 30.0, 3.0, 0.25
    w_a, w_r = hd.oblique_weights(l, l_d, mu)

    def printed(p: float) -> float:
        return -lam * (
            w_a * math.sin(p - (gamma + dg - math.pi / 4))
            + w_r * math.sin(p - (gamma + dg + math.pi / 4))
        )

    (psi_printed,) = attractors(printed)
    (psi_fixed,) = attractors(lambda p: hd.f_oblique(p, gamma, l, l_d, dg, lam, mu))
    assert abs(hd.wrap(psi_printed - gamma)) > abs(dg)
    assert abs(hd.wrap(psi_fixed - gamma)) < abs(dg)


def test_line_heading_requires_ninety_degrees() -> None:
    assert hd.f_line(0.1, 0.0, 30.0, 30.0, math.pi / 2, 0.25, 3.0) == hd.f_oblique(
        0.1, 0.0, 30.0, 30.0, math.pi / 2, 0.25, 3.0
    )
    with pytest.raises(ValueError):
        hd.f_line(0.1, 0.0, 30.0, 30.0, math.pi / 4, 0.25, 3.0)


def test_follower_obstacle_repeller_dominates_the_formation_attractor() -> None:
    """A close obstacle in the formation direction moves the heading attractor off it."""
    gamma = 0.0
    rep = hd.obstacle_repeller(0.0, 25.0, 8.0, 5.0, 0.5, 30.0, 100.0)
    f = lambda p: hd.f_col(p, gamma, 0.25) + hd.f_obs(p, rep.psi_obs, rep.lambda_obs, rep.sigma)
    assert slope(f, 0.0) > 0.0
    assert all(abs(a) > math.asin(8.0 / 25.0) for a in attractors(f))


def test_potential_is_positive_inside_the_repulsion_zone_and_its_gradient_is_the_force() -> None:
    rep = hd.obstacle_repeller(0.5, 40.0, 10.0, 5.0, 0.5, 30.0, 100.0)
    u = lambda p: hd.obstacle_potential(p, [rep])
    assert u(0.5) > 0.0 and u(0.5 + 0.9 * rep.sigma) > 0.0 and u(0.5 + 1.1 * rep.sigma) < 0.0
    for p in (0.2, 0.6, 1.0):
        assert -slope(u, p) == pytest.approx(hd.f_obs_sum(p, [rep]), rel=1e-5, abs=1e-9)


def test_a_leader_behind_weighs_in_waiting() -> None:
    """0 with the leader ahead or abeam (|beta| <= max(90 deg, |dgamma_d| + 30 deg)), 1 from 30
    deg further back, linear in between; the same on both sides."""
    w = hd.leader_behind_weight
    r = math.radians
    assert w(0.0, 0.0) == 0.0 and w(r(90.0), 0.0) == 0.0 and w(r(-90.0), 0.0) == 0.0
    assert w(r(105.0), 0.0) == pytest.approx(0.5) and w(r(-105.0), 0.0) == pytest.approx(0.5)
    assert w(r(120.0), 0.0) == pytest.approx(1.0) and w(math.pi, 0.0) == 1.0
    # An oblique follower's place lies 135 deg from the course: its sector starts at 165 deg.
    assert w(r(-135.0), r(135.0)) == 0.0
    assert w(r(170.0), r(135.0)) == pytest.approx(5.0 / 30.0)
