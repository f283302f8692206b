"""Guidance-navigation-control kernels in Fossen's symbols.

T. I. Fossen (2021), Handbook of Marine Craft Hydrodynamics and Motion Control, 2nd ed.
Every function is pure and compiled with numba (no Python objects), so the 6-DOF derivative in
`dynamics.py` can call them at native speed; they are equally callable from Python.

Conventions: NED earth frame, FRD body frame; quaternion q = [eta_q, eps1, eps2, eps3]
(scalar first) rotating body vectors into NED; nu = [u, v, w, p, q, r].
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_JIT = dict(cache=True, fastmath=False, nogil=True)


@njit(**_JIT)
def Smtrx(a: np.ndarray) -> np.ndarray:
    """S = Smtrx(a): the skew-symmetric matrix with S(a) b = a x b (Fossen eq. 2.10)."""
    S = np.zeros((3, 3))
    S[0, 1] = -a[2]
    S[0, 2] = a[1]
    S[1, 0] = a[2]
    S[1, 2] = -a[0]
    S[2, 0] = -a[1]
    S[2, 1] = a[0]
    return S


@njit(**_JIT)
def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b for 3-vectors, without numpy's dispatch overhead."""
    c = np.empty(3)
    c[0] = a[1] * b[2] - a[2] * b[1]
    c[1] = a[2] * b[0] - a[0] * b[2]
    c[2] = a[0] * b[1] - a[1] * b[0]
    return c


@njit(**_JIT)
def Rzyx(phi: float, theta: float, psi: float) -> np.ndarray:
    """R = Rzyx(phi, theta, psi): body-to-NED rotation from Z-Y-X Euler angles (Fossen eq. 2.18)."""
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    cpsi, spsi = math.cos(psi), math.sin(psi)
    R = np.empty((3, 3))
    R[0, 0] = cpsi * cth
    R[0, 1] = -spsi * cphi + cpsi * sth * sphi
    R[0, 2] = spsi * sphi + cpsi * cphi * sth
    R[1, 0] = spsi * cth
    R[1, 1] = cpsi * cphi + sphi * sth * spsi
    R[1, 2] = -cpsi * sphi + sth * spsi * cphi
    R[2, 0] = -sth
    R[2, 1] = cth * sphi
    R[2, 2] = cth * cphi
    return R


@njit(**_JIT)
def Tzyx(phi: float, theta: float) -> np.ndarray:
    """T = Tzyx(phi, theta): Euler-angle rates from body rates, Theta_dot = T omega (Fossen eq. 2.29).

    Singular at theta = +-90 deg; used only for output and cross-checks, never for integration."""
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, tth = math.cos(theta), math.tan(theta)
    T = np.empty((3, 3))
    T[0, 0] = 1.0
    T[0, 1] = sphi * tth
    T[0, 2] = cphi * tth
    T[1, 0] = 0.0
    T[1, 1] = cphi
    T[1, 2] = -sphi
    T[2, 0] = 0.0
    T[2, 1] = sphi / cth
    T[2, 2] = cphi / cth
    return T


@njit(**_JIT)
def Rquat(q: np.ndarray) -> np.ndarray:
    """R = Rquat(q): body-to-NED rotation of a unit quaternion, R = I + 2 eta S(eps) + 2 S(eps)^2
    (Fossen eq. 2.64)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    R = np.empty((3, 3))
    R[0, 0] = 1.0 - 2.0 * (y * y + z * z)
    R[0, 1] = 2.0 * (x * y - z * w)
    R[0, 2] = 2.0 * (x * z + y * w)
    R[1, 0] = 2.0 * (x * y + z * w)
    R[1, 1] = 1.0 - 2.0 * (x * x + z * z)
    R[1, 2] = 2.0 * (y * z - x * w)
    R[2, 0] = 2.0 * (x * z - y * w)
    R[2, 1] = 2.0 * (y * z + x * w)
    R[2, 2] = 1.0 - 2.0 * (x * x + y * y)
    return R


@njit(**_JIT)
def quat_dot(q: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """q_dot = T_q(q) omega = 1/2 [-eps^T; eta I + S(eps)] omega (Fossen eq. 2.78). No singularity."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    p, qq, r = omega[0], omega[1], omega[2]
    qd = np.empty(4)
    qd[0] = 0.5 * (-x * p - y * qq - z * r)
    qd[1] = 0.5 * (w * p - z * qq + y * r)
    qd[2] = 0.5 * (z * p + w * qq - x * r)
    qd[3] = 0.5 * (-y * p + x * qq + w * r)
    return qd


@njit(**_JIT)
def euler2q(phi: float, theta: float, psi: float) -> np.ndarray:
    """q = euler2q(phi, theta, psi): unit quaternion of the Z-Y-X Euler angles (Fossen eq. 2.84)."""
    cr, sr = math.cos(0.5 * phi), math.sin(0.5 * phi)
    cp, sp = math.cos(0.5 * theta), math.sin(0.5 * theta)
    cy, sy = math.cos(0.5 * psi), math.sin(0.5 * psi)
    q = np.empty(4)
    q[0] = cr * cp * cy + sr * sp * sy
    q[1] = sr * cp * cy - cr * sp * sy
    q[2] = cr * sp * cy + sr * cp * sy
    q[3] = cr * cp * sy - sr * sp * cy
    return q


@njit(**_JIT)
def q2euler(q: np.ndarray) -> np.ndarray:
    """[phi, theta, psi] = q2euler(q): Z-Y-X Euler angles from R(q) (Fossen eq. 2.69)."""
    R = Rquat(q)
    out = np.empty(3)
    out[0] = math.atan2(R[2, 1], R[2, 2])
    s = -R[2, 0]
    out[1] = math.asin(min(1.0, max(-1.0, s)))
    out[2] = math.atan2(R[1, 0], R[0, 0])
    return out


@njit(**_JIT)
def _momenta(M: np.ndarray, nu: np.ndarray):
    """[a; b] = sym(M) nu: linear and angular momentum parts used by m2c."""
    Ms = 0.5 * (M + M.T)
    a = np.zeros(3)
    b = np.zeros(3)
    for i in range(3):
        for j in range(3):
            a[i] += Ms[i, j] * nu[j] + Ms[i, j + 3] * nu[j + 3]
            b[i] += Ms[i + 3, j] * nu[j] + Ms[i + 3, j + 3] * nu[j + 3]
    return a, b


@njit(**_JIT)
def m2c(M: np.ndarray, nu: np.ndarray) -> np.ndarray:
    """C = m2c(M, nu): Coriolis-centripetal matrix of a 6x6 mass matrix, built skew-symmetric
    (Fossen eq. 3.46 for M_RB, eq. 6.43 for M_A), so nu^T C(nu) nu = 0 for every nu.

    The paper's eq. (11) prints C_RB with a sign error at (1,6); it is not used."""
    a, b = _momenta(M, nu)
    Sa = Smtrx(a)
    Sb = Smtrx(b)
    C = np.zeros((6, 6))
    for i in range(3):
        for j in range(3):
            C[i, j + 3] = -Sa[i, j]
            C[i + 3, j] = -Sa[i, j]
            C[i + 3, j + 3] = -Sb[i, j]
    return C


@njit(**_JIT)
def coriolis(M: np.ndarray, nu: np.ndarray) -> np.ndarray:
    """C(nu) nu for C = m2c(M, nu), without forming the matrix: [-a x omega; -a x v - b x omega]."""
    a, b = _momenta(M, nu)
    v = nu[0:3]
    w = nu[3:6]
    out = np.empty(6)
    f = cross(a, w)
    m1 = cross(a, v)
    m2 = cross(b, w)
    for i in range(3):
        out[i] = -f[i]
        out[i + 3] = -m1[i] - m2[i]
    return out


@njit(**_JIT)
def gvect(W: float, B: float, R: np.ndarray, r_bg: np.ndarray, r_bb: np.ndarray) -> np.ndarray:
    """g = gvect(W, B, R, r_bg, r_bb): restoring forces of weight W (N) at the CG r_bg and buoyancy
    B (N) at the CB r_bb, body frame, as they stand on the left-hand side of M nu_dot + ... + g = tau
    (Fossen eq. 4.6). Written with R instead of Euler angles, so it holds in any attitude."""
    f_g = np.empty(3)
    f_b = np.empty(3)
    for i in range(3):
        f_g[i] = R[2, i] * W      # R^T [0, 0, W]
        f_b[i] = -R[2, i] * B     # R^T [0, 0, -B]
    m_g = cross(r_bg, f_g)
    m_b = cross(r_bb, f_b)
    g = np.empty(6)
    for i in range(3):
        g[i] = -(f_g[i] + f_b[i])
        g[i + 3] = -(m_g[i] + m_b[i])
    return g


@njit(**_JIT)
def ssa(angle: float) -> float:
    """Smallest signed angle, wrapped to [-pi, pi) (Fossen eq. 15.? ssa)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi
