"""Path-speed dynamics d v / dt = g(v) (v = v_x,b, m/s): lead and followers.

Lead (IECON'98 eqs. 8-9 with the course report's obstacle/target switch, note 2.3):

    dv/dt = g_obs(v) + g_tar(v),   g_k = -c_k (v - V_k) [exp(-(v - V_k)^2 / (2 sigma_v^2))]
    c_obs = c_v,obs (1/2 + alpha(psi)),   c_tar = c_v,tar (1/2 - alpha(psi)),
    alpha = atan(c U(psi)) / pi

Followers use the same two regimes with V_tar replaced by the formation speed v_d (note 3.6):
eq. 18 corrected (column, oblique) or eq. 25 reconstructed (line).
"""

from __future__ import annotations

import math

from autopilot.dynamics.heading import wrap


def clip_speed(v_mps: float, v_min_mps: float, v_max_mps: float) -> float:
    """v clipped to the airship's limits [v_min, v_max] (m/s)."""
    return min(max(v_mps, v_min_mps), v_max_mps)


def path_speed_term(
    v_mps: float, v_k_mps: float, c_k: float, sigma_v_mps: float | None = None
) -> float:
    """One path-speed contribution g_k (IECON'98 eq. 9; note 2.3), m/s^2:
    -c_k (v - V_k) exp(-(v - V_k)^2 / (2 sigma_v^2)). sigma_v = None drops the Gaussian window
    (plain linear relaxation), as the note advises: a window narrower than the speed range lets v
    stall far from V_k."""
    e = v_mps - v_k_mps
    if sigma_v_mps is None:
        return -c_k * e
    return -c_k * e * math.exp(-e * e / (2.0 * sigma_v_mps * sigma_v_mps))


def obstacle_speed(d_obs_m: float, t2c_obs_s: float, v_cap_mps: float = math.inf) -> float:
    """Obstacle-regime speed V_obs = min(d_obs / T2c,obs, v_cap) (m/s): constant time to contact
    with the nearest obstacle clearance d_obs (note 2.3: V = d * psidot_max, psidot_max = 1/T2c).
    The controller caps it at the goal speed (note 3.6's "min(v_d,form, V_obs)" alternative), so a
    distant obstacle, whose time-to-contact speed is high, never makes the airship speed up."""
    return min(max(d_obs_m, 0.0) / t2c_obs_s, v_cap_mps)


def target_speed(d_tar_m: float, d_stop_m: float, t2c_tar_s: float, v_cruise_mps: float) -> float:
    """Lead's target-regime speed (note 2.3), m/s: clip(max(0, d_tar - d_stop) / T2c,tar, 0,
    v_cruise). Zero once the lead is d_stop_m (the lead row's distance) from its final target, so it
    stops short of it and its followers do not run into the target."""
    return clip_speed(max(0.0, d_tar_m - d_stop_m) / t2c_tar_s, 0.0, v_cruise_mps)


def speed_switch(u_potential: float, u_scale: float, sharpness: float) -> float:
    """alpha(psi) = atan(c U(psi) / U_scale) / pi in (-1/2, 1/2) (course report, note 2.3).
    alpha > 0: the heading points into a repulsion zone, the obstacle speed takes over; alpha < 0:
    the target / formation speed takes over.

    U_scale = sum_i lambda_i sigma_i^2 (heading.obstacle_potential_scale) normalises U to
    [-1/sqrt(e), 1 - 1/sqrt(e)], which is the note's "scale c with 1/max U": without it the switch
    is only as sharp as the obstacles are strong (airship-scale lambda sigma^2 ~ 0.01 left both
    regimes half on with the course's c = 100). U_scale <= 0 (no active obstacle) gives
    alpha = -1/2, so c_obs = 0 and the goal term has its full strength (note 2.3: U = 0 would give
    two half-strength attractors)."""
    if u_scale <= 0.0:
        return -0.5
    return math.atan(sharpness * u_potential / u_scale) / math.pi


def speed_rate(
    v_mps: float,
    v_obs_mps: float,
    v_goal_mps: float,
    alpha: float,
    c_v_obs: float,
    c_v_goal: float,
    sigma_v_mps: float | None = None,
) -> float:
    """dv/dt = g_obs + g_goal (IECON'98 eq. 8; note 2.3 for the lead with V_goal = V_tar, note 3.6
    for followers with V_goal = v_d,form), m/s^2, with c_obs = c_v,obs (1/2 + alpha) and
    c_goal = c_v,goal (1/2 - alpha)."""
    c_obs = c_v_obs * (0.5 + alpha)
    c_goal = c_v_goal * (0.5 - alpha)
    return path_speed_term(v_mps, v_obs_mps, c_obs, sigma_v_mps) + path_speed_term(
        v_mps, v_goal_mps, c_goal, sigma_v_mps
    )


def follower_speed(
    v_j_mps: float,
    l_m: float,
    l_d_m: float,
    gamma: float,
    psi_j: float,
    dgamma_d: float,
    t2c_s: float,
    v_drift_gamma_mps: float = 0.0,
) -> float:
    """Desired follower speed in column and oblique (eq. 18 corrected; note 3.3, 3.4, 4 item 5), m/s:

        v_d = [ v_j cos(psi_j - gamma) - w_gamma + (l - l_d) / T2c ] / cos(dgamma_d)

    psi_j is the direction of the leader's velocity (its course; its heading when there is no
    wind). w_gamma (v_drift_gamma_mps) is the part of the follower's own ground velocity along
    gamma that its speed command does not produce (wind drift when v is an airspeed); 0 without
    wind or when unknown.

    One continuous law for every l. The printed else-branch (-v_j - ...) jumps from +v_j to -v_j at
    l = l_d and is dropped. The form follows from the range rate
    dl/dt = v_j cos(psi_j - gamma) - v_i cos(psi_i - gamma): with psi_i at its desired value
    gamma + dgamma_d it makes dl/dt = -(l - l_d)/T2c. In steady column (psi_j = gamma,
    dgamma_d = 0) it is the printed first branch v_j - (l_d - l)/T2c; in steady oblique it also
    gives v_j at l = l_d. The leader's radial motion (cos(psi_j - gamma)) is fed forward, so a
    turning leader leaves no steady distance error. Valid for |dgamma_d| < pi/2 (the formation
    matrix allows <= 75 deg); not clipped (see clip_speed)."""
    return (
        v_j_mps * math.cos(psi_j - gamma) - v_drift_gamma_mps + (l_m - l_d_m) / t2c_s
    ) / math.cos(dgamma_d)


ALIGNED_RAD = math.radians(45.0)
"""Within this angle of the course a speed law assumes, alignment_factor leaves the speed alone."""


def alignment_factor(course_error_rad: float, aligned_rad: float = ALIGNED_RAD) -> float:
    """Weight in [0, 1] of a speed goal by how far the airship's course state is from the course
    that goal assumes ("turn first, then go"; not in the paper): 1 within aligned_rad, then
    cos(error) / cos(aligned_rad), 0 from 90 deg. The paper's speed laws take the heading at its
    attractor (eq. 18 derives the range rate from psi_i = gamma + dgamma_d); an airship pointed
    away that speeds up to close a gap only opens it, and at 2 m/s a 120 deg turn takes the hull
    40 m off (measured in a 1.5 m/s tailwind: a column follower looped 90 m out)."""
    c = math.cos(wrap(course_error_rad))
    return max(0.0, min(1.0, c / math.cos(aligned_rad)))


def line_speed(v_j_mps: float, gamma: float, psi_j: float, k_v: float) -> float:
    """Desired follower speed in line formation (eq. 25 reconstructed as one frame-independent law,
    note 3.5 and 4 item 8), m/s, with beta = wrap(gamma - psi_j) the leader's bearing relative to
    the leader's own heading:

        v_d = v_j (1 + K_v |cos beta|)   if cos beta >= 0   (leader ahead:  accelerate, "AC")
        v_d = v_j (1 -     |cos beta|)   if cos beta <  0   (leader behind: decelerate, "DE")

    Continuous (v_j at cos beta = 0, the line itself). Distance is kept by the heading dynamics
    (f_line); speed has no first-order effect on it at |dgamma_d| = pi/2. Not clipped."""
    c = math.cos(wrap(gamma - psi_j))
    if c >= 0.0:
        return v_j_mps * (1.0 + k_v * abs(c))
    return v_j_mps * (1.0 - abs(c))


def turn_speed_feedforward(r_j_radps: float, l_d_m: float, dgamma_d: float) -> float:
    """Speed change (m/s) a follower needs to hold its place while the leader turns at r_j
    (rad/s, clockwise positive), not in the paper: -r_j * l_d * sin(dgamma_d). The place lies
    l_d sin(dgamma_d) to the leader's right; in a rigid turn a point there moves forward at
    v_j - r_j y_right (inside of the turn slower, outside faster). Added to line_speed, whose
    heuristic otherwise holds the outer follower back by about asin(r_j l_d / (K_v v_j))."""
    return -r_j_radps * l_d_m * math.sin(dgamma_d)


def line_speed_eq25(v_j_mps: float, gamma: float, psi_j: float, k_v: float) -> float:
    """Eq. 25 as printed, with the activation truth table reconstructed (note 3.5, [R]; the table of
    ref. [13] was not available), m/s:

        v_d = DE1 v_j (1 - |sin gamma|) + DE2 v_j (1 - |cos gamma|)
            + AC1 v_j (1 + K_v |sin gamma|) + AC2 v_j (1 + K_v |cos gamma|)

    The leader's world axis picks sin (leader moving along +-east) or cos (along +-north); AC when
    the leader is ahead (cos(gamma - psi_j) >= 0), DE otherwise. Equals line_speed exactly when the
    leader's heading lies on a world axis; jumps where the heading crosses 45 deg, which is why the
    controller uses line_speed."""
    along_east = abs(math.sin(psi_j)) > abs(math.cos(psi_j))
    offset = abs(math.sin(gamma)) if along_east else abs(math.cos(gamma))
    ahead = math.cos(wrap(gamma - psi_j)) >= 0.0
    if ahead:
        return v_j_mps * (1.0 + k_v * offset)
    return v_j_mps * (1.0 - offset)
