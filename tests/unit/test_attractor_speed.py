"""Path-speed dynamics: where the fixed points sit (V_obs, V_tar, formation speed), their
stability, the lead stopping short of its target, and the follower and line speed laws."""

import itertools
import math

import pytest

from autopilot.dynamics import heading as hd
from autopilot.dynamics import speed as sp


def test_each_speed_term_is_a_stable_fixed_point_at_its_speed() -> None:
    for sigma in (None, 10.0):
        g = lambda v, sigma=sigma: sp.path_speed_term(v, 3.0, 2.0, sigma)
        assert g(3.0) == 0.0
        assert (g(3.0 + 1e-6) - g(3.0 - 1e-6)) / 2e-6 == pytest.approx(-2.0, rel=1e-6)
        assert g(1.0) > 0.0 > g(5.0)


def test_target_speed_is_zero_within_the_stop_distance_and_capped_at_cruise() -> None:
    assert sp.target_speed(10.0, 15.0, 40.0, 4.0) == 0.0
    assert sp.target_speed(55.0, 15.0, 40.0, 4.0) == pytest.approx(1.0)
    assert sp.target_speed(5000.0, 15.0, 40.0, 4.0) == 4.0


def test_lead_approaching_its_target_stops_short_at_the_stop_distance() -> None:
    d_tar, v, dt = 400.0, 4.0, 0.1
    closest = d_tar
    for _ in range(6000):
        v_tar = sp.target_speed(d_tar, 15.0, 40.0, 4.0)
        v += dt * sp.speed_rate(v, 0.0, v_tar, sp.speed_switch(0.0, 0.0, 100.0), 2.0, 0.4)
        d_tar -= dt * v
        closest = min(closest, d_tar)
    assert closest > 15.0 - 0.5
    assert d_tar == pytest.approx(15.0, abs=1.0)
    assert v < 0.05


def test_speed_switches_to_the_obstacle_regime_when_heading_into_an_obstacle() -> None:
    rep = hd.obstacle_repeller(0.0, 50.0, 10.0, 8.0, 0.5, 30.0, 100.0)
    v_obs, v_tar = sp.obstacle_speed(rep.d_m, 10.0, 4.0), 4.0
    assert v_obs == pytest.approx(rep.d_m / 10.0) and v_obs < v_tar
    assert sp.obstacle_speed(90.0, 10.0, 4.0) == 4.0  # a far obstacle never speeds the airship up
    scale = hd.obstacle_potential_scale([rep])

    def v_star(psi: float) -> float:
        alpha = sp.speed_switch(hd.obstacle_potential(psi, [rep]), scale, 100.0)
        g = lambda v: sp.speed_rate(v, v_obs, v_tar, alpha, 2.0, 0.4)
        # Linear terms: the fixed point is the c-weighted mean of the two regime speeds.
        c_obs, c_tar = 2.0 * (0.5 + alpha), 0.4 * (0.5 - alpha)
        v = (c_obs * v_obs + c_tar * v_tar) / (c_obs + c_tar)
        assert g(v) == pytest.approx(0.0, abs=1e-12)
        assert g(v + 1e-6) - g(v - 1e-6) < 0.0
        return v

    sweep = [v_star(0.05 * k) for k in range(25)]
    assert sweep[0] == pytest.approx(v_obs, abs=0.05 * (v_tar - v_obs))  # heading at the obstacle
    assert sweep[-1] == pytest.approx(v_tar, abs=0.05 * (v_tar - v_obs))  # heading well clear of it
    assert all(b >= a - 1e-12 for a, b in itertools.pairwise(sweep))


def test_no_obstacle_gives_the_goal_term_its_full_strength() -> None:
    alpha = sp.speed_switch(0.0, 0.0, 100.0)
    assert alpha == -0.5
    assert sp.speed_rate(1.0, 0.0, 3.0, alpha, 2.0, 0.4) == pytest.approx(-0.4 * (1.0 - 3.0))


@pytest.mark.parametrize("dgamma_deg", [0.0, 30.0, -30.0, 45.0, -45.0, 75.0, -75.0])
def test_follower_speed_equals_leader_speed_in_formation_and_closes_range_at_one_over_t2c(
    dgamma_deg: float,
) -> None:
    dg, v_j, l_d, t2c = math.radians(dgamma_deg), 4.0, 30.0, 20.0
    psi_j = 0.3
    gamma = (
        psi_j - dg
    )  # in formation the follower flies psi_j and sees the leader at psi_j - dgamma
    assert sp.follower_speed(v_j, l_d, l_d, gamma, psi_j, dg, t2c) == pytest.approx(v_j)
    for l in (20.0, 29.0, 31.0, 45.0):
        v_d = sp.follower_speed(v_j, l, l_d, gamma, psi_j, dg, t2c)
        range_rate = v_j * math.cos(psi_j - gamma) - v_d * math.cos(dg)
        assert range_rate == pytest.approx(-(l - l_d) / t2c)


def test_column_speed_is_the_printed_first_branch_and_continuous_where_the_print_jumps() -> None:
    v_j, l_d, t2c = 4.0, 30.0, 20.0
    for l in (30.0, 35.0, 60.0):
        assert sp.follower_speed(v_j, l, l_d, 0.0, 0.0, 0.0, t2c) == pytest.approx(
            v_j - (l_d - l) / t2c
        )
    below = sp.follower_speed(v_j, l_d - 1e-6, l_d, 0.0, 0.0, 0.0, t2c)
    above = sp.follower_speed(v_j, l_d + 1e-6, l_d, 0.0, 0.0, 0.0, t2c)
    assert abs(above - below) < 1e-6
    printed_else = -v_j - (l_d - (l_d - 1e-6)) / t2c
    assert abs(above - printed_else) > 2.0 * v_j - 1e-3


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_line_speed_holds_abeam_accelerates_when_behind_and_decelerates_when_ahead(
    side: float,
) -> None:
    v_j, k_v, psi_j = 4.0, 1.0, 0.8
    abeam = psi_j - side * math.pi / 2
    assert sp.line_speed(v_j, abeam, psi_j, k_v) == pytest.approx(v_j)
    # Follower lagging behind the line: the leader is seen ahead of abeam -> accelerate.
    assert sp.line_speed(v_j, abeam + side * 0.2, psi_j, k_v) > v_j
    assert sp.line_speed(v_j, abeam - side * 0.2, psi_j, k_v) < v_j
    eps = 1e-7
    assert sp.line_speed(v_j, abeam + eps, psi_j, k_v) == pytest.approx(
        sp.line_speed(v_j, abeam - eps, psi_j, k_v), abs=1e-5
    )


def test_printed_eq25_matches_the_unified_law_on_world_axes_and_jumps_off_them() -> None:
    for psi_j in (0.0, math.pi / 2, math.pi, -math.pi / 2):
        for k in range(24):
            gamma = -math.pi + k * math.pi / 12 + 0.01
            assert sp.line_speed_eq25(4.0, gamma, psi_j, 1.0) == pytest.approx(
                sp.line_speed(4.0, gamma, psi_j, 1.0)
            )
    gamma = math.radians(45.0) - math.pi / 2 + 0.3
    jump = abs(
        sp.line_speed_eq25(4.0, gamma, math.radians(44.0), 1.0)
        - sp.line_speed_eq25(4.0, gamma, math.radians(46.0), 1.0)
    )
    smooth = abs(
        sp.line_speed(4.0, gamma, math.radians(44.0), 1.0)
        - sp.line_speed(4.0, gamma, math.radians(46.0), 1.0)
    )
    assert jump > 10.0 * smooth


def test_clip_speed() -> None:
    assert (
        sp.clip_speed(-1.0, 0.0, 8.0) == 0.0
        and sp.clip_speed(9.0, 0.0, 8.0) == 8.0
        and sp.clip_speed(3.0, 0.0, 8.0) == 3.0
    )


def test_alignment_factor_turns_first_then_goes() -> None:
    """1 within ALIGNED_RAD of the course the speed law assumes, cos(e)/cos(ALIGNED_RAD) beyond,
    0 from 90 deg; symmetric and continuous."""
    a = sp.ALIGNED_RAD
    assert sp.alignment_factor(0.0) == 1.0 and sp.alignment_factor(-a) == pytest.approx(1.0)
    assert sp.alignment_factor(math.radians(60.0)) == pytest.approx(0.5 / math.cos(a))
    assert sp.alignment_factor(math.radians(-60.0)) == sp.alignment_factor(math.radians(60.0))
    for deg in (90.0, 135.0, 180.0, -120.0):
        assert sp.alignment_factor(math.radians(deg)) == pytest.approx(0.0, abs=1e-12)
    xs = [math.radians(d) for d in range(0, 181)]
    ys = [sp.alignment_factor(x) for x in xs]
    assert all(b <= a_ + 1e-12 for a_, b in zip(ys, ys[1:]))   # falls monotonically
    assert max(abs(b - a_) for a_, b in zip(ys, ys[1:])) < 0.03   # no jump
