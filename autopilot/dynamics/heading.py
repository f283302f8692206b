"""Heading-direction dynamics d psi / dt = f(psi): lead (target + obstacles + noise) and followers
(column, oblique, line + obstacles).

All angles in radians, NED, clockwise from north; rates in rad/s; distances in m. Functions are
pure: the noise sample is an argument.

Lead (paper Sec. 3 defers to ref. [12]; forms from Bicho, Mallet & Schoener, IECON'98, note 2.1):

    d psi/dt = f_tar(psi) + sum_i f_obs,i(psi) + f_stoch

Followers (note 3.1, additive integration as in IECON eq. 7):

    d psi_i/dt = f_form(psi_i) + sum_k f_obs,k(psi_i) + f_stoch,   f_form in {f_col, f_oblique}

Obstacle avoidance dominates formation keeping because the repellers are stronger
(lambda_obs >> lambda_form, checked in autopilot.dynamics.timescales).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import NamedTuple

_TWO_PI = 2.0 * math.pi
_INV_SQRT_E = math.exp(-0.5)


def wrap(angle_rad: float) -> float:
    """Angle mapped to (-pi, pi] (rad). Every angle difference in a forcelet is wrapped (note 1):
    the printed forms omit it, which breaks the formation terms across +-pi."""
    a = math.fmod(angle_rad + math.pi, _TWO_PI)
    if a <= 0.0:
        a += _TWO_PI
    return a - math.pi


def bearing(p_from_ned_m: tuple[float, ...], p_to_ned_m: tuple[float, ...]) -> float:
    """World-frame direction (rad, NED, clockwise from north) from one point to another: psi_tar
    (IECON eq. 5 with atan2) or gamma_i, the direction at which follower i sees its leader (Fig. 5)."""
    return math.atan2(p_to_ned_m[1] - p_from_ned_m[1], p_to_ned_m[0] - p_from_ned_m[0])


def horizontal_distance(p_a_ned_m: tuple[float, ...], p_b_ned_m: tuple[float, ...]) -> float:
    """Horizontal distance (m) between two NED points: l_i between follower and leader."""
    return math.hypot(p_b_ned_m[0] - p_a_ned_m[0], p_b_ned_m[1] - p_a_ned_m[1])


# ---------------------------------------------------------------------------------------------
# Lead airship: target acquisition, obstacle repellers, noise
# ---------------------------------------------------------------------------------------------


def f_tar(psi: float, psi_tar: float, lambda_tar: float) -> float:
    """Target-acquisition attractor (IECON'98 eq. 6; note 2.1): -lambda_tar * sin(psi - psi_tar)
    (rad/s). Attractor at psi_tar with slope -lambda_tar, repeller at psi_tar + pi; range 360 deg."""
    return -lambda_tar * math.sin(psi - psi_tar)


def obstacle_strength(d_m: float, beta1: float, beta2_m: float, d_max_m: float) -> float:
    """Repeller strength lambda_i (1/s) for an obstacle at clearance d_m (IECON'98 eq. 2; cut-off
    "TOO_FAR" from the course code, note 2.1): beta1 * exp(-d / beta2), 0 beyond d_max_m.
    beta1 = lambda_obs,max is the strength at contact."""
    if d_m > d_max_m:
        return 0.0
    return beta1 * math.exp(-max(d_m, 0.0) / beta2_m)


def obstacle_sector_width(d_centre_m: float, r_obstacle_m: float) -> float:
    """Angular width Delta theta (rad) of a round obstacle of radius r_obstacle_m whose centre is
    d_centre_m away: 2 asin(min(1, R_o / d_c)) (airship adaptation of IECON's sensor sector, note
    2.1). Pi when the airship is inside the obstacle's radius."""
    if d_centre_m <= r_obstacle_m:
        return math.pi
    return 2.0 * math.asin(r_obstacle_m / d_centre_m)


def obstacle_width(d_m: float, delta_theta: float, r_airship_m: float) -> float:
    """Angular range sigma_i (rad) of a repeller (IECON'98 eq. 3): atan(tan(Delta theta / 2) +
    R / (R + d)). The second term is the angle subtended by half the airship at clearance d_m,
    a safety margin on each side; it makes sigma grow as the obstacle comes closer."""
    half = min(0.5 * delta_theta, 0.5 * math.pi - 1e-9)
    return math.atan(math.tan(half) + r_airship_m / (r_airship_m + max(d_m, 0.0)))


def f_obs(psi: float, psi_obs: float, lambda_obs: float, sigma: float) -> float:
    """One obstacle repeller (IECON'98 eq. 1; note 2.1), rad/s:
    lambda_i * wrap(psi - psi_i) * exp(-wrap(psi - psi_i)^2 / (2 sigma_i^2)).
    Repeller at psi_i with slope +lambda_i; its effect fades beyond about +-sigma_i."""
    x = wrap(psi - psi_obs)
    return lambda_obs * x * math.exp(-x * x / (2.0 * sigma * sigma))


class Repeller(NamedTuple):
    """A repeller erected by one obstacle: direction psi_obs (rad, NED), strength lambda_obs (1/s),
    range sigma (rad), clearance d_m (m) used by the path-speed dynamics."""

    psi_obs: float
    lambda_obs: float
    sigma: float
    d_m: float


def obstacle_repeller(
    psi_obs: float,
    d_centre_m: float,
    r_obstacle_m: float,
    r_airship_m: float,
    beta1: float,
    beta2_m: float,
    d_max_m: float,
) -> Repeller:
    """Repeller of a round obstacle (radius r_obstacle_m, centre d_centre_m away in direction
    psi_obs) for an airship of half-width r_airship_m (note 2.1, airship adaptations): clearance
    d = d_c - R_o - R_airship, strength from obstacle_strength, width from obstacle_width with
    Delta theta = obstacle_sector_width. Other airships are obstacles of their hull half-width."""
    d_m = max(d_centre_m - r_obstacle_m - r_airship_m, 0.0)
    lam = obstacle_strength(d_m, beta1, beta2_m, d_max_m)
    sigma = obstacle_width(d_m, obstacle_sector_width(d_centre_m, r_obstacle_m), r_airship_m)
    return Repeller(psi_obs, lam, sigma, d_m)


def footprint_repeller(
    psi_obs: float,
    d_centre_m: float,
    r_obstacle_m: float,
    r_airship_m: float,
    ext_left_m: float,
    ext_right_m: float,
    beta1: float,
    beta2_m: float,
    d_max_m: float,
) -> Repeller:
    """Repeller of a round obstacle for a lead whose formation reaches ext_left_m to its left and
    ext_right_m to its right (m, beyond the lead's centre); not in the paper. To pass the
    obstacle on its left (the obstacle to the lead's right, the formation's right wing between
    them) the lead's course must keep a_L = asin((R_o + R + ext_right) / d_c) off the obstacle's
    direction; to pass it on its right, a_R = asin((R_o + R + ext_left) / d_c). The repeller
    spans [psi_obs - a_L, psi_obs + a_R]:

        psi' = psi_obs + (a_R - a_L) / 2,   sigma' = max(sigma, (a_L + a_R) / 2)

    so the bifurcation sends the lead by the side that keeps its whole formation clear, where
    the paper's repeller (ext = 0, obstacle_repeller) knows only the lead. Strength and clearance
    are the lead's own."""
    rep = obstacle_repeller(psi_obs, d_centre_m, r_obstacle_m, r_airship_m, beta1, beta2_m, d_max_m)
    if ext_left_m <= 0.0 and ext_right_m <= 0.0:
        return rep

    def half(ext: float) -> float:
        return math.asin(min(1.0, (r_obstacle_m + r_airship_m + max(ext, 0.0)) / max(d_centre_m, 1e-9)))

    a_l, a_r = half(ext_right_m), half(ext_left_m)
    return Repeller(wrap(psi_obs + 0.5 * (a_r - a_l)), rep.lambda_obs, max(rep.sigma, 0.5 * (a_l + a_r)),
                    rep.d_m)


def static_ahead_weight(closing_mps: float | None, own, psi_obs: float,
                        tolerance_mps: float = 0.5) -> float:
    """Weight in [0, 1] of an obstacle as a fixed thing ahead of the lead; not in the paper. A
    fixed obstacle closes at the lead's own ground velocity toward it, v . e(psi_obs); one
    closing within tolerance_mps of that is fixed (weight falling linearly to 0 at twice it),
    and it counts only ahead (full within 45 deg of the lead's course, none beyond 90). The
    lead's formation mates, moving with it or changing places behind it, are neither, so
    footprint_repeller does not make them walls. Unknown closing speed or ground velocity: 0."""
    v = own.v_ned_mps
    if closing_mps is None or v is None:
        return 0.0
    toward = v[0] * math.cos(psi_obs) + v[1] * math.sin(psi_obs)
    fixed = max(0.0, min(1.0, 2.0 - abs(closing_mps - toward) / tolerance_mps))
    course = math.atan2(v[1], v[0])
    c = math.cos(wrap(psi_obs - course))
    ahead = max(0.0, min(1.0, c / math.cos(math.pi / 4.0)))
    return fixed * ahead


def approach_weight(
    closing_mps: float | None,
    d_m: float,
    d_always_m: float,
    v_ignore_mps: float,
    v_full_mps: float,
) -> float:
    """Weight in [0, 1] of an obstacle's repeller by how fast it comes closer; not in the paper.

    closing_mps: rate (m/s) at which the clearance shrinks (positive = approaching), None when
    unknown (then 1: the paper's static obstacle). d_m: clearance (m). Full weight within
    d_always_m of the surface, whatever the motion; beyond it 0 below v_ignore_mps of closing
    speed, 1 above v_full_mps, linear between. The paper's repellers assume static obstacles;
    airships of the own formation fly alongside at constant range, and their repellers' Gaussian
    tails pushed column followers 3 deg off their places (paper_fig6, measured: 6.1 deg with the
    mates as static repellers, 3.8 deg without). A fixed obstacle ahead closes at the own speed and
    keeps its full repeller."""
    if closing_mps is None or d_m < d_always_m:
        return 1.0
    if closing_mps <= v_ignore_mps:
        return 0.0
    if closing_mps >= v_full_mps:
        return 1.0
    return (closing_mps - v_ignore_mps) / (v_full_mps - v_ignore_mps)


def f_obs_sum(psi: float, repellers: Iterable[Repeller]) -> float:
    """Sum of the obstacle repellers at psi (IECON'98 eq. 7), rad/s."""
    return sum(f_obs(psi, r.psi_obs, r.lambda_obs, r.sigma) for r in repellers)


def obstacle_potential(psi: float, repellers: Iterable[Repeller]) -> float:
    """Potential U(psi) of the repellers (course report, note 2.3), rad^2/s:
    sum_i lambda_i sigma_i^2 (exp(-wrap(psi - psi_i)^2 / (2 sigma_i^2)) - 1/sqrt(e)).
    -dU/dpsi = sum f_obs,i; U_i > 0 exactly when |psi - psi_i| < sigma_i, i.e. the heading points
    into a repulsion zone. Drives the obstacle/target switch of the path-speed dynamics."""
    total = 0.0
    for r in repellers:
        x = wrap(psi - r.psi_obs)
        s2 = r.sigma * r.sigma
        total += r.lambda_obs * s2 * (math.exp(-x * x / (2.0 * s2)) - _INV_SQRT_E)
    return total


def obstacle_potential_scale(repellers: Iterable[Repeller]) -> float:
    """sum_i lambda_i sigma_i^2 (rad^2/s): the scale of obstacle_potential (U_i ranges over
    lambda_i sigma_i^2 [-1/sqrt(e), 1 - 1/sqrt(e)]); 0 when no repeller is active."""
    return sum(r.lambda_obs * r.sigma * r.sigma for r in repellers)


def noise_increment(xi: float, q_rad2ps: float, dt_s: float) -> float:
    """Euler-Maruyama increment of the stochastic force f_stoch = sqrt(Q) xi(t) over dt_s
    (note 2.1, 2.4): sqrt(Q dt) * xi (rad), xi a standard-normal sample. Small Q: it only has to
    push the state off repellers in finite time. (The course code adds dt*sqrt(Q)*xi, whose
    variance scales with dt^2; Q values are not interchangeable.)"""
    return math.sqrt(q_rad2ps * dt_s) * xi


# ---------------------------------------------------------------------------------------------
# Followers: column, oblique, line
# ---------------------------------------------------------------------------------------------


def anticipated_geometry(
    p_i_ned_m: tuple[float, ...],
    p_j_ned_m: tuple[float, ...],
    v_i_ned_mps: tuple[float, ...],
    v_j_ned_mps: tuple[float, ...],
    t_a_s: float,
    r_j_radps: float = 0.0,
) -> tuple[float, float]:
    """(gamma, l) (rad, m): the leader's bearing and distance as the follower will see them t_a_s
    seconds ahead if the relative motion goes on (not in the paper; it is the damping of the
    formation loop, docs/attractor_dynamics.md section 4):

        p_rel' = p_rel + t_a [ (v_j - v_i) - r_j x p_rel ],   p_rel = p_j - p_i (horizontal),

    r_j x p_rel = r_j (-p_rel,e, p_rel,n) is the part of the relative velocity that a formation
    turning rigidly with its leader (yaw rate r_j, clockwise positive) has at its place: it is
    taken out, so only the drift off the place is anticipated and a steady turn leaves no bias.
    t_a_s = 0 gives the measured gamma_i, l_i."""
    pn = p_j_ned_m[0] - p_i_ned_m[0]
    pe = p_j_ned_m[1] - p_i_ned_m[1]
    dn = pn + t_a_s * (v_j_ned_mps[0] - v_i_ned_mps[0] + r_j_radps * pe)
    de = pe + t_a_s * (v_j_ned_mps[1] - v_i_ned_mps[1] - r_j_radps * pn)
    return math.atan2(de, dn), math.hypot(dn, de)


def place_offset(psi_j: float, l_d_m: float, dgamma_d: float) -> tuple[float, float]:
    """(north, east) (m) from the leader to the follower's formation place (Sec. 3, Fig. 5):
    d = -l_d (cos(psi_j - dgamma_d), sin(psi_j - dgamma_d)); from the place the follower sees its
    leader at gamma_i = psi_j - dgamma_d, l_d away."""
    return -l_d_m * math.cos(psi_j - dgamma_d), -l_d_m * math.sin(psi_j - dgamma_d)


def place_heading_offset(
    psi_j: float,
    v_j_ned_mps: tuple[float, ...],
    r_j_radps: float,
    l_d_m: float,
    dgamma_d: float,
    wind_ne_mps: tuple[float, float] | None = None,
) -> float:
    """Heading offset delta (rad) from the leader's heading psi_j that moves the follower with its
    formation place; not in the paper. The place p_j + d, d = -l_d (cos(psi_j - dgamma_d),
    sin(psi_j - dgamma_d)), of a formation turning with its leader (yaw rate r_j, clockwise
    positive) moves over ground at V = v_j + r_j x d, r_j x d = r_j (-d_e, d_n). An airship
    flies its air velocity along its heading, so with the wind W (the follower's own estimate)
    the follower must head along V - W:

        delta = wrap( atan2(V - W) - psi_j ),   |delta| <= pi/4.

    Straight flight in a uniform wind: 0 (the leader's air velocity v_j - W lies along psi_j).
    Where the wind differs between the two (turbulence 60 m apart) or the leader side-slips,
    delta is the leader's drift seen with the follower's wind, so the follower matches its
    leader's ground velocity instead of its heading: measured against atan2(v_j - W), the first
    form of this term, a 60 m oblique follower in paper_fig8 reached 6.0 deg of bearing error
    while its leader drifted 10 deg off its heading in a gust, and 3.7 deg with psi_j. Without a
    wind estimate (wind_ne_mps None) the leader's drift cannot be told from a wind the follower
    shares, so the reference stays atan2(v_j) (W = 0 in the first form): only the turn is fed
    forward. A column behind a leader turning right in calm air:
    -atan(r_j l_d / v_j), the place swings to the leader's left; a line: 0, its place only moves
    faster or slower (speed.turn_speed_feedforward). Added to the column and oblique attractors it
    removes the pursuit lag r_j l_d / (2 v_j) of eq. 17 in turns, and with W the bias of turning
    in wind (heading delta off its leader, the follower drifts differently). W = 0 when no wind
    estimate is known. Faded out below |v_j - W| = 0.5 m/s, where that course means nothing."""
    dn, de = place_offset(psi_j, l_d_m, dgamma_d)
    w_n, w_e = (0.0, 0.0) if wind_ne_mps is None else wind_ne_mps
    an = v_j_ned_mps[0] - w_n
    ae = v_j_ned_mps[1] - w_e
    v_air = math.hypot(an, ae)
    if v_air <= 0.0:
        return 0.0
    reference = math.atan2(ae, an) if wind_ne_mps is None else psi_j
    delta = wrap(math.atan2(ae + r_j_radps * dn, an - r_j_radps * de) - reference)
    delta *= min(1.0, v_air / 0.5)
    return max(-math.pi / 4.0, min(math.pi / 4.0, delta))


def stiffened_bearing(gamma: float, psi_j: float, dgamma_d: float, k_gamma: float) -> float:
    """Bearing (rad) handed to the column / oblique attractors instead of gamma; not in the paper:
    gamma + k_gamma wrap(gamma - (psi_j - dgamma_d)). psi_j - dgamma_d is the bearing of the leader
    seen from the formation place, so the bearing error counts (1 + k_gamma) times. Eq. 17 alone
    (k_gamma = 0) turns the follower by the bearing error itself, which moves it back sideways only
    at the rate v / l_d (0.08 1/s at 2.5 m/s and 30 m): too slow against turbulence."""
    return gamma + k_gamma * wrap(gamma - (psi_j - dgamma_d))


def bearing_stiffness(k_gamma: float, l_d_m: float, l_ref_m: float) -> float:
    """Stiffening factor (dimensionless) for stiffened_bearing at formation distance l_d_m (m); not
    in the paper: (1 + k_gamma) max(1, l_d / l_ref) - 1. A bearing error e_b puts the follower
    l_d e_b sideways and, steered by (1 + k) e_b, it comes back at (1 + k) e_b v, so the sideways
    loop runs at (1 + k) v / l_d: half as fast at 60 m as at 30 m, and a turbulence-driven drift
    that a 30 m follower holds within 3 deg takes a 60 m one to 7 deg (paper_fig8). Growing the
    factor with l_d beyond l_ref keeps the loop's rate (1 + k_gamma) v / l_ref, which the heading
    loop was tuned for; up to l_ref it is k_gamma unchanged."""
    return (1.0 + k_gamma) * max(1.0, l_d_m / l_ref_m) - 1.0


def place_proximity(
    gamma: float, l_m: float, psi_j: float, l_d_m: float, dgamma_d: float, sigma: float
) -> float:
    """How near the follower is to its formation place, in (0, 1]; not in the paper:
    exp(-(e_b^2 + e_l^2) / (2 sigma^2)), e_b = wrap(psi_j - gamma - dgamma_d) the bearing error
    (rad), e_l = (l - l_d)/l_d the distance error. 1 at the place; below 0.01 beyond about
    3 sigma. Weights the terms that assume a rigid formation (turn terms, stiffened bearing), so a
    follower far from its place (after a formation switch, behind a manoeuvring leader) flies by
    the paper's attractors alone."""
    e_b = wrap(psi_j - gamma - dgamma_d)
    e_l = (l_m - l_d_m) / l_d_m
    return math.exp(-(e_b * e_b + e_l * e_l) / (2.0 * sigma * sigma))


def f_col(psi: float, gamma: float, lambda_col: float) -> float:
    """Column formation (eq. 17), rad/s: -lambda_col * sin(psi_i - gamma_i). Attractor at gamma_i,
    the direction at which the follower sees its leader (the text after eq. 17 says psi_i; note 4
    item 3: it must be gamma_i)."""
    return -lambda_col * math.sin(psi - gamma)


def oblique_weights(l_m: float, l_d_m: float, mu_m: float) -> tuple[float, float]:
    """Distance-dependent weights (lambda_attract, lambda_repel) of eqs. 22 and 24:
    w_a = 1 / (1 + exp(-(l - l_d) / mu)), w_r = 1 - w_a. Too far (l > l_d): w_a > w_r. (The text
    after eq. 24 says the opposite for l < l_d; the equations are right, note 4 item 7.)"""
    z = (l_m - l_d_m) / mu_m
    if z >= 0.0:
        w_a = 1.0 / (1.0 + math.exp(-z))
    else:
        ez = math.exp(z)
        w_a = ez / (1.0 + ez)
    return w_a, 1.0 - w_a


def oblique_swing(dgamma_d: float) -> float:
    """Angle delta (rad) by which gamma_attract / gamma_repel are turned from gamma + dgamma_d:
    min(pi/4, |dgamma_d|). The paper uses pi/4 for every oblique (eqs. 21, 23). For
    |dgamma_d| < pi/4 that swings the attractor past the leader's bearing, and the closed loop has a
    second, wrong stable state: at 10 deg a follower starting 30 % too far settled 42 % off with a
    44 deg bearing error. Capping the swing at |dgamma_d| (note 3.4's optional smaller offset)
    removes it; for |dgamma_d| >= 45 deg it is the paper's pi/4."""
    return min(math.pi / 4.0, abs(dgamma_d))


def oblique_directions(gamma: float, dgamma_d: float) -> tuple[float, float]:
    """(gamma_attract, gamma_repel) (rad) of eqs. 21 and 23 with the sign correction of note 3.4 /
    4 item 6: gamma + dgamma_d - s*delta and gamma + dgamma_d + s*delta with s = sign(dgamma_d),
    delta = oblique_swing(dgamma_d) (pi/4 in the paper). gamma_attract is turned toward the
    leader's bearing, gamma_repel away from it, on both sides. The printed s = +1 is right for one
    side only; on the other the follower runs away."""
    s = math.copysign(1.0, dgamma_d) if dgamma_d != 0.0 else 0.0
    delta = oblique_swing(dgamma_d)
    psi_d = gamma + dgamma_d
    return psi_d - s * delta, psi_d + s * delta


def f_oblique(
    psi: float,
    gamma: float,
    l_m: float,
    l_d_m: float,
    dgamma_d: float,
    lambda_obl: float,
    mu_m: float,
) -> float:
    """Oblique formation (eqs. 19-24, sign-corrected), rad/s:
    -lambda_obl [w_a(l) sin(psi - gamma_attract) + w_r(l) sin(psi - gamma_repel)].
    Resultant attractor psi* = gamma + dgamma_d - s atan(tan(delta) tanh((l - l_d) / (2 mu))) (see
    oblique_attractor): gamma + dgamma_d at l = l_d, turned up to delta = min(pi/4, |dgamma_d|)
    toward the leader when too far and away from it when too close."""
    w_a, w_r = oblique_weights(l_m, l_d_m, mu_m)
    g_att, g_rep = oblique_directions(gamma, dgamma_d)
    return -lambda_obl * (w_a * math.sin(psi - g_att) + w_r * math.sin(psi - g_rep))


def f_line(
    psi: float,
    gamma: float,
    l_m: float,
    l_d_m: float,
    dgamma_d: float,
    lambda_obl: float,
    mu_m: float,
) -> float:
    """Line formation heading (Sec. 3.3): f_oblique with dgamma_d = +-pi/2 (NED: +pi/2 = follower on
    the leader's right). Raises ValueError for any other dgamma_d."""
    if abs(abs(dgamma_d) - math.pi / 2.0) > 1e-9:
        raise ValueError(f"line formation needs |dgamma_d| = pi/2, got {dgamma_d!r} rad")
    return f_oblique(psi, gamma, l_m, l_d_m, dgamma_d, lambda_obl, mu_m)


BEHIND_RAMP_RAD = math.radians(30.0)
"""Over this angle past the start of the "behind" sector the follower's waiting weight rises from
0 to 1 (leader_behind_weight)."""


def leader_behind_weight(beta: float, dgamma_d: float) -> float:
    """Weight in [0, 1] with which a column or oblique follower waits for its place instead of
    turning back toward a leader that is behind it; not in the paper. beta: the bearing to the
    leader relative to the formation's course (rad; -dgamma_d on the place, +-pi straight
    behind). 0 while |beta| <= beta_0 = max(pi/2, |dgamma_d| + 30 deg), 1 from beta_0 + 30 deg,
    linear in between. The column law (eq. 17) points the follower at its leader; a follower
    ahead of it (after a switch from line to column) then flies head-on past it and turns about
    again, a 100 m loop where the wind leaves it no way to slow down. Waiting is the paper's own
    line-formation rule (eq. 25: decelerate while the leader is behind) applied to the other
    formations: hold the formation's course at the least speed until the leader comes abeam."""
    b0 = max(math.pi / 2.0, abs(dgamma_d) + BEHIND_RAMP_RAD)
    return max(0.0, min(1.0, (abs(wrap(beta)) - b0) / BEHIND_RAMP_RAD))


def f_formation(
    psi: float,
    gamma: float,
    l_m: float,
    l_d_m: float,
    dgamma_d: float,
    lambda_col: float,
    lambda_obl: float,
    mu_m: float,
) -> float:
    """Formation-keeping term of a follower (rad/s): f_col (eq. 17) for dgamma_d = 0, otherwise
    f_oblique (eqs. 19-24 corrected; the line is the case |dgamma_d| = pi/2)."""
    if dgamma_d == 0.0:
        return f_col(psi, gamma, lambda_col)
    return f_oblique(psi, gamma, l_m, l_d_m, dgamma_d, lambda_obl, mu_m)


def oblique_attractor(
    gamma: float, l_m: float, l_d_m: float, dgamma_d: float, mu_m: float
) -> float:
    """Closed-form attractor of f_oblique (note 3.4 for delta = pi/4, checked there numerically;
    tested here against the root for every delta), rad (wrapped):
    gamma + dgamma_d - s * atan(tan(delta) tanh((l - l_d) / (2 mu)))."""
    s = math.copysign(1.0, dgamma_d) if dgamma_d != 0.0 else 0.0
    k = math.tanh((l_m - l_d_m) / (2.0 * mu_m))
    return wrap(gamma + dgamma_d - s * math.atan(math.tan(oblique_swing(dgamma_d)) * k))


def oblique_relaxation_rate(
    l_m: float, l_d_m: float, dgamma_d: float, lambda_obl: float, mu_m: float
) -> float:
    """Relaxation rate (1/s) of f_oblique at its attractor: lambda_obl * sqrt(cos^2 delta +
    sin^2 delta (2 w_a - 1)^2); for delta = pi/4 this is note 3.4's
    lambda_obl sqrt((1 + (2 w_a - 1)^2) / 2). Smallest at l = l_d: lambda_obl cos(delta) >=
    lambda_obl / sqrt(2), the value the time-scale rules use."""
    w_a, _ = oblique_weights(l_m, l_d_m, mu_m)
    delta = oblique_swing(dgamma_d)
    k = 2.0 * w_a - 1.0
    return lambda_obl * math.sqrt(math.cos(delta) ** 2 + (math.sin(delta) * k) ** 2)


# ---------------------------------------------------------------------------------------------
# Formation switch: pass the mates in the way on the side of the new place
# ---------------------------------------------------------------------------------------------


def formation_place(
    p_j_ned_m: tuple[float, ...], psi_j: float, l_d_m: float, dgamma_d: float
) -> tuple[float, float]:
    """(north, east) (m) of a follower's formation place: its leader's position p_j plus
    place_offset (section 1 of docs/attractor_dynamics.md)."""
    dn, de = place_offset(psi_j, l_d_m, dgamma_d)
    return p_j_ned_m[0] + dn, p_j_ned_m[1] + de


def pass_side_weight(
    transit: float, d_m: float, d_centre_m: float, d_place_m: float, d_full_m: float
) -> float:
    """Weight in [0, 1] of the pass-side shift (place_side_repeller) of one repeller (eq. 1 of
    IECON'98, the repellers of eq. 15's heading dynamics); not in the paper.

    transit: how far the follower still is from its place after a formation switch, in [0, 1]
    (1 - place_proximity while the switch lasts, 0 otherwise). d_m: the obstacle's clearance
    (m, IECON eq. 2's d_i); d_centre_m, d_place_m: horizontal distances (m) from the follower to
    the obstacle and to its place. Product of
    - transit: in formation the repellers are the paper's, symmetric;
    - min(1, d_m / d_full_m): the shift fades out toward contact, where only the plain repeller
      may decide (a close obstacle is never steered into);
    - min(1, max(0, (d_place_m - d_centre_m) / d_full_m)): only an obstacle nearer than the
      place is in the way to it."""
    if transit <= 0.0:
        return 0.0
    near = min(1.0, max(0.0, d_m / d_full_m))
    ahead = min(1.0, max(0.0, (d_place_m - d_centre_m) / d_full_m))
    return min(1.0, transit) * near * ahead


def place_side_repeller(
    psi: float, psi_obs: float, sigma: float, psi_place: float, weight: float
) -> float:
    """Direction (rad) at which to erect an obstacle's repeller (IECON'98 eq. 1) so that a
    follower heading psi passes the obstacle on the side of its formation place; not in the paper:

        psi_obs' = psi_obs - weight g(psi) max(0, cos x) sigma clip(x / sigma, -1, 1),
        x = wrap(psi_place - psi_obs),  g(psi) = exp(-wrap(psi - psi_obs)^2 / (2 sigma^2)).

    At a formation switch a mate that the follower did not see as a repeller before (it was its
    leader, whose sensor sectors are left out) can sit straight ahead, on the new formation
    attractor: the attractor then bifurcates into two, one on each side of the repeller, and the
    heading state at the switch picks the side (Sec. 3's decisions by bifurcation). paper_fig7
    with turbulence seed 3: at the column -> V switch airship 3 headed 6.8 deg, 6 deg right of
    airship 2 dead ahead, passed it on the right, the side of airship 2's new place, and stayed
    there: 39 % / 99.6 deg, 10.1 m between the two. The repeller moved by up to its width
    sigma_i (IECON eq. 3) away from the place's side turns the headings near the obstacle's
    direction, on either side, toward the place's side. g keeps the paper's repeller for a
    heading already well clear of the obstacle (about sigma and more): there the moved repeller
    would push the heading further to the side it is on, and the place's side may be the other.
    weight = 0 (pass_side_weight), x = 0 (place straight behind the obstacle) or an obstacle
    abeam or behind on the way to the place (|x| >= 90 deg): the paper's repeller at psi_obs."""
    x = wrap(psi_place - psi_obs)
    if weight <= 0.0 or math.cos(x) <= 0.0:
        return psi_obs
    y = wrap(psi - psi_obs)
    g = math.exp(-y * y / (2.0 * sigma * sigma))
    shift = sigma * max(-1.0, min(1.0, x / sigma))
    return wrap(psi_obs - weight * g * math.cos(x) * shift)
