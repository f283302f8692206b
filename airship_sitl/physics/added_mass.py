"""Added mass of a prolate-spheroid hull from Lamb's inertia coefficients.

H. Lamb (1918), "The inertia-coefficients of an ellipsoid moving in fluid", ARC R&M 623;
Fossen (2021) section 8.4.2 uses the same formulas for a torpedo-shaped hull.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class LambFactors:
    """Lamb's k-factors: k1 axial, k2 transverse, k_prime rotational (pitch/yaw)."""

    k1: float
    k2: float
    k_prime: float
    alpha0: float
    beta0: float


def lamb_factors(L_m: float, D_m: float) -> LambFactors:
    """Lamb's k1, k2, k' for a prolate spheroid with length L (m) and diameter D (m), L > D."""
    if not (L_m > D_m > 0.0):
        raise ValueError(f"prolate spheroid needs L > D > 0 (L={L_m}, D={D_m})")
    a, b = 0.5 * L_m, 0.5 * D_m
    e = math.sqrt(1.0 - (b / a) ** 2)
    lnr = math.log((1.0 + e) / (1.0 - e))
    alpha0 = 2.0 * (1.0 - e**2) / e**3 * (0.5 * lnr - e)
    beta0 = 1.0 / e**2 - (1.0 - e**2) / (2.0 * e**3) * lnr
    k1 = alpha0 / (2.0 - alpha0)
    k2 = beta0 / (2.0 - beta0)
    k_prime = e**4 * (beta0 - alpha0) / ((2.0 - e**2) * (2.0 * e**2 - (2.0 - e**2) * (beta0 - alpha0)))
    return LambFactors(k1, k2, k_prime, alpha0, beta0)


def added_mass_matrix(L_m: float, D_m: float, rho_kgm3: float) -> np.ndarray:
    """M_A = diag(k1 m_d, k2 m_d, k2 m_d, 0, k' I_d, k' I_d) about the CB (kg, kg m^2), with the
    displaced air mass m_d = rho V and its transverse inertia I_d = m_d (a^2 + b^2) / 5.
    Fins' contributions and A44 are neglected (airship_model.md section 2.3)."""
    f = lamb_factors(L_m, D_m)
    a, b = 0.5 * L_m, 0.5 * D_m
    V = 4.0 / 3.0 * math.pi * a * b * b
    m_d = rho_kgm3 * V
    I_d = m_d * (a * a + b * b) / 5.0
    return np.diag([f.k1 * m_d, f.k2 * m_d, f.k2 * m_d, 0.0, f.k_prime * I_d, f.k_prime * I_d])
