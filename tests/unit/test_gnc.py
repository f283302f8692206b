"""Kernels of the 6-DOF model against their defining properties and Fossen's expanded forms."""

from __future__ import annotations

import math

import numpy as np
import pytest

from airship_sitl.physics.added_mass import lamb_factors
from airship_sitl.physics.gnc import Rquat, Rzyx, Tzyx, euler2q, gvect, m2c, coriolis, q2euler, quat_dot

RNG = np.random.default_rng(7)


def test_coriolis_matrices_do_no_work(as800) -> None:
    """nu^T C(nu) nu = 0 for C_RB (CG offset) and C_A, for any nu."""
    for _ in range(200):
        nu = RNG.normal(scale=3.0, size=6)
        for M in (as800.M_RB, as800.M_A):
            C = m2c(M, nu)
            assert abs(nu @ C @ nu) < 1e-12 * max(1.0, np.abs(C).max() * (nu @ nu))
            assert np.allclose(C @ nu, coriolis(M, nu), atol=1e-12)


def _fossen_expanded_CRB(m, xg, zg, Ix, Iy, Iz, nu, sign16=-1.0):
    u, v, w, p, q, r = nu
    return np.array([
        [0, 0, 0, m * zg * r, -m * (xg * q - w), sign16 * m * (xg * r + v)],
        [0, 0, 0, -m * w, m * (zg * r + xg * p), m * u],
        [0, 0, 0, -m * (zg * p - v), -m * (zg * q + u), m * xg * p],
        [-m * zg * r, m * w, m * (zg * p - v), 0, Iz * r, -Iy * q],
        [m * (xg * q - w), -m * (zg * r + xg * p), m * (zg * q + u), -Iz * r, 0, Ix * p],
        [m * (xg * r + v), -m * u, -m * xg * p, Iy * q, -Ix * p, 0],
    ], dtype=float)


def test_m2c_matches_fossen_expanded_form_and_paper_eq11_does_not() -> None:
    """The paper's eq. (11) is Fossen's C_RB with + at (1,6); that sign injects power."""
    m, xg, zg, Ix, Iy, Iz = 41.65, 0.3, 0.73, 71.3, 261.0, 214.8
    rg = np.array([xg, 0.0, zg])
    from airship_sitl.physics.gnc import Smtrx

    MRB = np.zeros((6, 6))
    MRB[:3, :3] = m * np.eye(3)
    MRB[:3, 3:] = -m * Smtrx(rg)
    MRB[3:, :3] = m * Smtrx(rg)
    MRB[3:, 3:] = np.diag([Ix, Iy, Iz]) - m * Smtrx(rg) @ Smtrx(rg)
    for _ in range(50):
        nu = RNG.normal(size=6)
        Ib = MRB[3:, 3:]
        C_ref = _fossen_expanded_CRB(m, xg, zg, Ib[0, 0], Ib[1, 1], Ib[2, 2], nu)
        # Same force vector (the matrices differ, C(nu) nu does not), up to the Ixz that
        # a CG offset in x and z introduces into I_b.
        f_ours = m2c(MRB, nu) @ nu
        Ixz = -Ib[0, 2]
        f_ref = C_ref @ nu
        f_ref[3:] += np.cross(nu[3:], np.array([-Ixz * nu[5], 0.0, -Ixz * nu[3]]))
        assert np.allclose(f_ours, f_ref, atol=1e-9)
        C_paper = _fossen_expanded_CRB(m, xg, zg, Ix, Iy, Iz, nu, sign16=+1.0)
        u, v, r = nu[0], nu[1], nu[5]
        assert nu @ C_paper @ nu == pytest.approx(2 * m * (xg * r + v) * u * r, rel=1e-9)


@pytest.mark.parametrize("fineness, k1_lamb", [(1.5, 0.305), (2.0, 0.209), (2.51, 0.156), (3.99, 0.082), (4.99, 0.059), (9.97, 0.021)])
def test_lamb_factors_reproduce_lambs_table(fineness: float, k1_lamb: float) -> None:
    f = lamb_factors(fineness, 1.0)
    assert f.k1 == pytest.approx(k1_lamb, abs=0.002)
    assert f.alpha0 + 2.0 * f.beta0 == pytest.approx(2.0, abs=1e-12)


def test_lamb_factors_at_fineness_four() -> None:
    f = lamb_factors(4.0, 1.0)
    assert (f.k1, f.k2, f.k_prime) == pytest.approx((0.0816, 0.8598, 0.6079), abs=1e-4)


def test_quaternion_and_euler_agree() -> None:
    for _ in range(100):
        phi, theta, psi = RNG.uniform(-math.pi, math.pi), RNG.uniform(-1.4, 1.4), RNG.uniform(-math.pi, math.pi)
        q = euler2q(phi, theta, psi)
        assert np.allclose(Rquat(q), Rzyx(phi, theta, psi), atol=1e-12)
        assert np.allclose(q2euler(q), [phi, theta, psi], atol=1e-9)


def test_quaternion_kinematics_matches_euler_rates_away_from_gimbal_lock() -> None:
    """d/dt of the Euler angles of q equals T(phi, theta) omega."""
    q = euler2q(0.3, -0.5, 2.0)
    omega = np.array([0.1, -0.2, 0.3])
    h = 1e-6
    e0 = q2euler(q)
    e1 = q2euler((q + h * quat_dot(q, omega)) / np.linalg.norm(q + h * quat_dot(q, omega)))
    assert np.allclose((e1 - e0) / h, Tzyx(e0[0], e0[1]) @ omega, atol=1e-5)


def test_quaternion_kinematics_has_no_singularity_at_vertical() -> None:
    q = euler2q(0.0, math.pi / 2, 0.0)
    qd = quat_dot(q, np.array([0.2, 0.1, -0.3]))
    assert np.all(np.isfinite(qd))
    assert abs(q @ qd) < 1e-15   # the unit norm is preserved by the exact flow


def test_restoring_forces_match_fossen_euler_form() -> None:
    W, B, zg = 420.0, 408.0, 0.73
    rg = np.array([0.1, 0.0, zg])
    for _ in range(20):
        phi, th = RNG.uniform(-1, 1), RNG.uniform(-1, 1)
        g = gvect(W, B, Rzyx(phi, th, 0.4), rg, np.zeros(3))
        s, c = math.sin, math.cos
        ref = np.array([
            (W - B) * s(th), -(W - B) * c(th) * s(phi), -(W - B) * c(th) * c(phi),
            zg * W * c(th) * s(phi),
            zg * W * s(th) + 0.1 * W * c(th) * c(phi),
            -0.1 * W * c(th) * s(phi),
        ])
        assert np.allclose(g, ref, atol=1e-9)
