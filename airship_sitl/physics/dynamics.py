"""6-DOF airship equations of motion with wind-relative aerodynamics, and their RK4 integration.

Fossen (2021) vector form, with air in place of current (airship_model.md section 2.2):

    M_RB nu_dot + C_RB(nu) nu + M_A nu_r_dot + C_A(nu_r) nu_r + D(nu_r) nu_r + g(eta) = tau_thr + tau_dist
    nu_r = nu - [R^T v_w^n; 0]

Quasi-steady in the wind: the gust-acceleration terms (M_A R^T v_w_dot and Froude-Krylov) are
dropped, as in the Gazebo LTA plugins, so that

    nu_dot = M^-1 (tau_thr + tau_dist - C_RB(nu) nu - C_A(nu_r) nu_r - D(nu_r) nu_r - g(eta)),  M = M_RB + M_A
    p_dot  = R(q) v,   q_dot = T_q(q) omega                    (Fossen eqs. 2.40, 2.78)

The body origin is the centre of buoyancy (CB); the CG lies at r_g below it. Attitude is a unit
quaternion, so no attitude the airship can reach is singular.

State vector x (17): p_ned (0:3) m, q (3:7), nu (7:13) [u v w p q r] m/s rad/s,
actuators (13:17) [T_port N, T_stbd N, mu rad, T_stern N].
Command u_cmd (4): [T_port, T_stbd, mu, T_stern] before limits and lags.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from airship_sitl.physics.gnc import Rquat, coriolis, cross, gvect, m2c, quat_dot

_JIT = dict(cache=True, nogil=True)

NX = 17
IX_P, IX_Q, IX_NU, IX_ACT = 0, 3, 7, 13

# Indices into the packed scalar parameter vector P (see params.AirshipModel.pack()).
P_W, P_B, P_RHO, P_XUU, P_CDC, P_FINQ, P_XF, P_TANSTALL, P_MUNK = 0, 1, 2, 3, 4, 5, 6, 7, 8
P_THR_X, P_THR_Y, P_THR_Z, P_STERN_X, P_STERN_Z = 9, 10, 11, 12, 13
P_TMIN, P_TMAX, P_MUMIN, P_MUMAX, P_TAUT, P_MURATE, P_TAUMU, P_TSMAX, P_TAUTS = (
    14, 15, 16, 17, 18, 19, 20, 21, 22)
P_XG, P_YG, P_ZG = 23, 24, 25
NP = 26


@njit(**_JIT)
def tau_aero(nu_r: np.ndarray, P: np.ndarray, DL: np.ndarray, strip_x: np.ndarray,
             strip_Ddx: np.ndarray) -> np.ndarray:
    """-D(nu_r) nu_r: aerodynamic force and moment on the body (N, N m), airship_model.md 2.5:
    linear damping, axial hull drag, strip-theory hull cross-flow, and fin lift (X layout)."""
    u, v, w, p, q, r = nu_r[0], nu_r[1], nu_r[2], nu_r[3], nu_r[4], nu_r[5]
    tau = np.empty(6)
    for i in range(6):
        tau[i] = -DL[i] * nu_r[i]
    tau[0] -= P[P_XUU] * abs(u) * u
    half_rho_cdc = 0.5 * P[P_RHO] * P[P_CDC]
    Y = 0.0
    N = 0.0
    Z = 0.0
    M = 0.0
    for i in range(strip_x.shape[0]):
        x = strip_x[i]
        dA = strip_Ddx[i]
        vy = v + x * r
        vz = w - x * q
        fy = dA * abs(vy) * vy
        fz = dA * abs(vz) * vz
        Y -= fy
        N -= x * fy
        Z -= fz
        M += x * fz
    tau[1] += half_rho_cdc * Y
    tau[5] += half_rho_cdc * N
    tau[2] += half_rho_cdc * Z
    tau[4] += half_rho_cdc * M
    U = abs(u)
    qf = P[P_FINQ] * U
    xf = P[P_XF]
    lim = P[P_TANSTALL] * U
    vf = min(max(v + xf * r, -lim), lim)
    wf = min(max(w - xf * q, -lim), lim)
    tau[1] -= qf * vf
    tau[5] -= qf * xf * vf
    tau[2] -= qf * wf
    tau[4] += qf * xf * wf
    return tau


@njit(**_JIT)
def tau_thrusters(act: np.ndarray, P: np.ndarray) -> np.ndarray:
    """tau_thr = sum_i [f_i; r_i x f_i] of the two vectored side thrusters and the stern thruster
    (airship_model.md 2.7); act = [T_port, T_stbd, mu, T_stern]."""
    T1, T2, mu, Ts = act[0], act[1], act[2], act[3]
    cmu, smu = math.cos(mu), math.sin(mu)
    tau = np.zeros(6)
    r = np.empty(3)
    f = np.empty(3)
    for side in range(2):
        T = T1 if side == 0 else T2
        r[0] = P[P_THR_X]
        r[1] = -P[P_THR_Y] if side == 0 else P[P_THR_Y]
        r[2] = P[P_THR_Z]
        f[0] = T * cmu
        f[1] = 0.0
        f[2] = -T * smu
        m = cross(r, f)
        for i in range(3):
            tau[i] += f[i]
            tau[i + 3] += m[i]
    r[0] = P[P_STERN_X]
    r[1] = 0.0
    r[2] = P[P_STERN_Z]
    f[0] = 0.0
    f[1] = Ts
    f[2] = 0.0
    m = cross(r, f)
    for i in range(3):
        tau[i] += f[i]
        tau[i + 3] += m[i]
    return tau


@njit(**_JIT)
def actuator_rates(act: np.ndarray, u_cmd: np.ndarray, P: np.ndarray) -> np.ndarray:
    """First-order thrust lags, rate-limited vectoring, all commands clipped to their ranges."""
    d = np.empty(4)
    Tmin, Tmax = P[P_TMIN], P[P_TMAX]
    for i in range(2):
        Tc = min(max(u_cmd[i], Tmin), Tmax)
        d[i] = (Tc - act[i]) / P[P_TAUT]
    muc = min(max(u_cmd[2], P[P_MUMIN]), P[P_MUMAX])
    rate = (muc - act[2]) / P[P_TAUMU]
    d[2] = min(max(rate, -P[P_MURATE]), P[P_MURATE])
    Tsc = min(max(u_cmd[3], -P[P_TSMAX]), P[P_TSMAX])
    d[3] = (Tsc - act[3]) / P[P_TAUTS]
    return d


@njit(**_JIT)
def coriolis_A(MA: np.ndarray, nu_r: np.ndarray, munk: bool) -> np.ndarray:
    """C_A(nu_r) nu_r; with munk=False the Munk-moment couplings are removed as in Fossen's
    remus100 (entries (1,5),(5,1),(1,6),(6,1),(2,6),(6,2),(3,5),(5,3), 1-based), which keeps C_A
    skew-symmetric."""
    if munk:
        return coriolis(MA, nu_r)
    C = m2c(MA, nu_r)
    for (i, j) in ((0, 4), (0, 5), (1, 5), (2, 4)):
        C[i, j] = 0.0
        C[j, i] = 0.0
    out = np.zeros(6)
    for i in range(6):
        for j in range(6):
            out[i] += C[i, j] * nu_r[j]
    return out


@njit(**_JIT)
def tau_passive(x: np.ndarray, vw_ned: np.ndarray, P: np.ndarray, MRB: np.ndarray,
                MA: np.ndarray, DL: np.ndarray, strip_x: np.ndarray,
                strip_Ddx: np.ndarray) -> np.ndarray:
    """Every modelled generalised force except the thrusters' (N, N m), body frame:
    -D(nu_r) nu_r - C_RB(nu) nu - C_A(nu_r) nu_r - g(eta). Used by the low-level controller's
    partial feedback linearisation of the actuated directions (surge, heave, yaw)."""
    q = x[IX_Q:IX_Q + 4]
    nu = x[IX_NU:IX_NU + 6]
    R = Rquat(q)
    nu_r = nu.copy()
    for i in range(3):
        nu_r[i] -= R[0, i] * vw_ned[0] + R[1, i] * vw_ned[1] + R[2, i] * vw_ned[2]
    r_g = np.empty(3)
    r_g[0] = P[P_XG]
    r_g[1] = P[P_YG]
    r_g[2] = P[P_ZG]
    tau = tau_aero(nu_r, P, DL, strip_x, strip_Ddx)
    tau -= coriolis(MRB, nu)
    tau -= coriolis_A(MA, nu_r, P[P_MUNK] > 0.5)
    tau -= gvect(P[P_W], P[P_B], R, r_g, np.zeros(3))
    return tau


@njit(**_JIT)
def xdot(x: np.ndarray, u_cmd: np.ndarray, vw_ned: np.ndarray, tau_dist: np.ndarray,
         P: np.ndarray, MRB: np.ndarray, MA: np.ndarray, Minv: np.ndarray, DL: np.ndarray,
         strip_x: np.ndarray, strip_Ddx: np.ndarray) -> np.ndarray:
    """Time derivative of the full state x (see module docstring) for held inputs."""
    q = x[IX_Q:IX_Q + 4]
    nu = x[IX_NU:IX_NU + 6]
    act = x[IX_ACT:IX_ACT + 4]
    R = Rquat(q)
    rhs = tau_thrusters(act, P) + tau_dist + tau_passive(x, vw_ned, P, MRB, MA, DL, strip_x, strip_Ddx)
    dx = np.empty(NX)
    for i in range(3):
        dx[IX_P + i] = R[i, 0] * nu[0] + R[i, 1] * nu[1] + R[i, 2] * nu[2]
    qd = quat_dot(q, nu[3:6])
    for i in range(4):
        dx[IX_Q + i] = qd[i]
    for i in range(6):
        s = 0.0
        for j in range(6):
            s += Minv[i, j] * rhs[j]
        dx[IX_NU + i] = s
    ad = actuator_rates(act, u_cmd, P)
    for i in range(4):
        dx[IX_ACT + i] = ad[i]
    return dx


@njit(**_JIT)
def rk4_step(x: np.ndarray, u_cmd: np.ndarray, vw_ned: np.ndarray, tau_dist: np.ndarray,
             dt: float, P: np.ndarray, MRB: np.ndarray, MA: np.ndarray, Minv: np.ndarray,
             DL: np.ndarray, strip_x: np.ndarray, strip_Ddx: np.ndarray) -> np.ndarray:
    """One classical Runge-Kutta step of length dt (s) with u_cmd, wind and tau_dist held over the
    step (zero-order hold); the quaternion is renormalised afterwards."""
    k1 = xdot(x, u_cmd, vw_ned, tau_dist, P, MRB, MA, Minv, DL, strip_x, strip_Ddx)
    k2 = xdot(x + 0.5 * dt * k1, u_cmd, vw_ned, tau_dist, P, MRB, MA, Minv, DL, strip_x, strip_Ddx)
    k3 = xdot(x + 0.5 * dt * k2, u_cmd, vw_ned, tau_dist, P, MRB, MA, Minv, DL, strip_x, strip_Ddx)
    k4 = xdot(x + dt * k3, u_cmd, vw_ned, tau_dist, P, MRB, MA, Minv, DL, strip_x, strip_Ddx)
    xn = x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    n = math.sqrt(xn[3] ** 2 + xn[4] ** 2 + xn[5] ** 2 + xn[6] ** 2)
    for i in range(4):
        xn[IX_Q + i] /= n
    return xn


@njit(**_JIT)
def energy(x: np.ndarray, P: np.ndarray, M: np.ndarray) -> float:
    """Mechanical energy (J), E = 1/2 nu^T M nu - W z_CG + B z_CB with z positive down,
    z_CG = z + (R r_g)_z and z_CB = z (body origin at the CB). Conserved when D = 0 and tau = 0."""
    nu = x[IX_NU:IX_NU + 6]
    R = Rquat(x[IX_Q:IX_Q + 4])
    kin = 0.0
    for i in range(6):
        for j in range(6):
            kin += 0.5 * nu[i] * M[i, j] * nu[j]
    z = x[2]
    z_cg = z + R[2, 0] * P[P_XG] + R[2, 1] * P[P_YG] + R[2, 2] * P[P_ZG]
    return kin - P[P_W] * z_cg + P[P_B] * z



# Layout of the observation vector returned by observe().
O_P, O_V, O_A, O_Q, O_RPY, O_VB, O_W, O_WIND, O_AIRSPEED, O_VREL, O_TAUP = 0, 3, 6, 9, 13, 16, 19, 22, 25, 26, 29
NO = 35


@njit(**_JIT)
def observe(x: np.ndarray, vw_ned: np.ndarray, v_ned_prev: np.ndarray, dt: float, P: np.ndarray,
            MRB: np.ndarray, MA: np.ndarray, DL: np.ndarray, strip_x: np.ndarray,
            strip_Ddx: np.ndarray) -> np.ndarray:
    """Everything the flight controller and the low-level controller read, in one pass:
    p_ned, v_ned, a_ned (mean over the last step), q, [phi theta psi], v_body, omega, wind_ned,
    airspeed, air-relative body velocity and tau_passive (see the O_* offsets)."""
    o = np.empty(NO)
    q = x[IX_Q:IX_Q + 4]
    R = Rquat(q)
    vb = x[IX_NU:IX_NU + 3]
    for i in range(3):
        o[O_P + i] = x[i]
        v = R[i, 0] * vb[0] + R[i, 1] * vb[1] + R[i, 2] * vb[2]
        o[O_V + i] = v
        o[O_A + i] = (v - v_ned_prev[i]) / dt if dt > 0.0 else 0.0
        o[O_VB + i] = vb[i]
        o[O_W + i] = x[IX_NU + 3 + i]
        o[O_WIND + i] = vw_ned[i]
    for i in range(4):
        o[O_Q + i] = q[i]
    o[O_RPY] = math.atan2(R[2, 1], R[2, 2])
    o[O_RPY + 1] = math.asin(min(1.0, max(-1.0, -R[2, 0])))
    o[O_RPY + 2] = math.atan2(R[1, 0], R[0, 0])
    s2 = 0.0
    for i in range(3):
        d = vb[i] - (R[0, i] * vw_ned[0] + R[1, i] * vw_ned[1] + R[2, i] * vw_ned[2])
        o[O_VREL + i] = d
        s2 += d * d
    o[O_AIRSPEED] = math.sqrt(s2)
    tp = tau_passive(x, vw_ned, P, MRB, MA, DL, strip_x, strip_Ddx)
    for i in range(6):
        o[O_TAUP + i] = tp[i]
    return o
