"""Dryden turbulence (MIL-F-8785C, low altitude) as a frozen, seeded, swarm-wide random field.

Model (docs/environment.md, "Turbulence" explains the choice):

* Each gust component (u along the mean wind, v horizontal across it, w vertical, positive down)
  is one component of an isotropic, divergence-free random field with the Dryden energy spectrum

      E(k) = (8/pi) sigma^2 L (kL)^4 / (1 + (kL)^2)^3,

  whose longitudinal correlation is exp(-r/L) and transverse correlation exp(-r/L)(1 - r/(2L)).
  A path along any direction therefore sees, for the component along the path, the MIL-F-8785C
  longitudinal spectrum H_u and, for the components across it, the lateral spectrum H_v / H_w.
  Each component uses its own (sigma, L) from MIL-F-8785C at the airship's height, which is how
  the specification's anisotropy at low altitude (L_w = h != L_u) is represented.
* The field is a randomized spectral sum (Kraichnan 1970) of N cosine modes per component,
  drawn once from the scenario seed; the along-wind wave numbers are stratified samples of the
  exact along-wind marginal, so the along-wind spectrum is reproduced closely with N = 128.
* Taylor's frozen-turbulence hypothesis: the field is advected with the mean wind,
  g(p, t) = g0(p - U t e_along), so an airship at rest in wind sees the Dryden temporal spectrum at
  V = U and an airship moving through still air sees it at its own speed.
* Height dependence: 13 independent layers at heights geometrically spaced from 10 ft to
  1000 ft, each with the MIL-F-8785C length scales of its height and advected with the mean
  wind of its height. Between layers the two neighbours are blended with weights (1-a, a)
  divided by sqrt((1-a)^2 + a^2), which keeps the variance exact; sigma(h) is applied at the
  exact height.

MIL-F-8785C low altitude (h in ft, clamped to [10, 1000] ft)::

    sigma_w = 0.1 W20,  sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4
    L_w = h,            L_u = L_v = h / (0.177 + 0.000823 h)^1.2
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from airship_sitl.environment.shear import FT_M, ShearWind

DRYDEN_H_MIN_M = 10.0 * FT_M  # 3.048 m: MIL-F-8785C uses h >= 10 ft for the low-altitude model
DRYDEN_H_MAX_M = 1000.0 * FT_M  # 304.8 m: top of the low-altitude model
N_LAYERS = 13  # height ratio 100^(1/12) = 1.468 between layers
INTENSITY_W20_MPS = {  # MIL-F-8785C: W20 = 15 / 30 / 45 kt
    "light": 15.0 * 0.514444,
    "moderate": 30.0 * 0.514444,
    "severe": 45.0 * 0.514444,
}
_MAX_KL = 1.0e5  # cap on k*L of a mode; the energy above it is ~1e-5 of sigma^2
_SEED_TAG = 0x44525944  # "DRYD": keeps this stream apart from others built from the seed


def dryden_parameters(
    h_agl_m: float, W20_mps: float
) -> tuple[float, float, float, float, float, float]:
    """MIL-F-8785C low-altitude Dryden parameters at height h_agl_m (m above ground).

    Returns (sigma_u, sigma_v, sigma_w) in m/s and (L_u, L_v, L_w) in m for W20_mps, the mean
    wind at 20 ft (m/s). h is clamped to [10, 1000] ft; the formulas are evaluated in ft.
    """
    h_ft = min(max(h_agl_m, DRYDEN_H_MIN_M), DRYDEN_H_MAX_M) / FT_M
    d = 0.177 + 0.000823 * h_ft
    sigma_w = 0.1 * W20_mps
    sigma_uv = sigma_w / d**0.4
    L_w_ft = h_ft
    L_uv_ft = h_ft / d**1.2
    return sigma_uv, sigma_uv, sigma_w, L_uv_ft * FT_M, L_uv_ft * FT_M, L_w_ft * FT_M


def dryden_correlation(xi_m, L_m: float, longitudinal: bool):
    """Normalized Dryden correlation at separation xi_m (m) along the path.

    Longitudinal (u): exp(-xi/L); lateral (v, w): exp(-xi/L) (1 - xi/(2L)) (MIL-F-8785C H_u, H_v).
    """
    x = np.abs(np.asarray(xi_m, dtype=float)) / L_m
    return np.exp(-x) if longitudinal else np.exp(-x) * (1.0 - 0.5 * x)


def _transverse_inverse_cdf_table() -> tuple[np.ndarray, np.ndarray]:
    # Half-line CDF of the Dryden lateral spectrum in theta = atan(kL): (2 theta - sin(2 theta)/2) / pi.
    theta = np.linspace(0.0, 0.5 * math.pi, 20001)
    F = (2.0 * theta - 0.5 * np.sin(2.0 * theta)) / math.pi
    return F, theta


def _sample_component_modes(
    rng: np.random.Generator, L_m: float, axis: int, n_modes: int
) -> np.ndarray:
    """(n_modes, 3) wave vectors (rad/m, turbulence frame along/cross/down) of gust component `axis`.

    Target density: Phi_aa(k) = E(k)/(4 pi k^2) (1 - k_a^2/k^2), the spectrum of component a of the
    isotropic Dryden field. In X = kL it is proportional to (|X|^2 - X_a^2)/(1 + |X|^2)^3.
    The along-wind wave number X_1 >= 0 (k and -k give the same covariance) is drawn by stratified
    inverse CDF of its exact marginal (Dryden longitudinal spectrum for a = 0, lateral for a = 1, 2),
    one mode per equal-probability bin; the cross-wind part (rho, beta) from its exact conditional.
    """
    q = (np.arange(n_modes) + rng.random(n_modes)) / n_modes
    if axis == 0:
        a = np.tan(0.5 * math.pi * q)
    else:
        F, theta = _transverse_inverse_cdf_table()
        a = np.tan(np.interp(q, F, theta))
    a = np.minimum(a, _MAX_KL)
    b2 = 1.0 + a * a
    # Radial rho = b tan(s): for a = 0 the conditional CDF is sin^4 s; for a = 1, 2 it is
    # [a^2 (1 - cos^4 s) + (b^2/2) sin^4 s] / (a^2 + b^2/2).
    # Latin-hypercube pairing: the radial and azimuthal draws are stratified too, in random order,
    # which keeps paths across the wind close to the Dryden spectra as well.
    r = (rng.permutation(n_modes) + rng.random(n_modes)) / n_modes
    if axis == 0:
        s = np.arcsin(r**0.25)
    else:
        lo = np.zeros(n_modes)
        hi = np.full(n_modes, 0.5 * math.pi)
        target = r * (a * a + 0.5 * b2)
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            c = np.cos(mid)
            val = a * a * (1.0 - c**4) + 0.5 * b2 * np.sin(mid) ** 4
            below = val < target
            lo = np.where(below, mid, lo)
            hi = np.where(below, hi, mid)
        s = 0.5 * (lo + hi)
    rho = np.minimum(np.sqrt(b2) * np.tan(np.minimum(s, 0.5 * math.pi - 1e-12)), _MAX_KL)
    # Azimuth beta of (X_2, X_3) = rho (cos beta, sin beta): uniform for a = 0, otherwise density
    # proportional to a^2 + rho^2 sin^2 beta (a = 1) or a^2 + rho^2 cos^2 beta (a = 2), whose CDF
    # is [(a^2 + rho^2/2) beta -+ (rho^2/4) sin 2 beta] / (2 pi (a^2 + rho^2/2)).
    ub = (rng.permutation(n_modes) + rng.random(n_modes)) / n_modes
    if axis == 0:
        beta = 2.0 * math.pi * ub
    else:
        c0 = a * a + 0.5 * rho * rho
        c1 = (0.25 if axis == 1 else -0.25) * rho * rho
        target = ub * 2.0 * math.pi * c0
        lo = np.zeros(n_modes)
        hi = np.full(n_modes, 2.0 * math.pi)
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            below = c0 * mid - c1 * np.sin(2.0 * mid) < target
            lo = np.where(below, mid, lo)
            hi = np.where(below, hi, mid)
        beta = 0.5 * (lo + hi)
    X = np.stack([a, rho * np.cos(beta), rho * np.sin(beta)], axis=1)
    return X / L_m


# Floating-point flags of the kernels: no reassociation and no FMA contraction, so the result
# depends only on the source order of operations, never on how LLVM chose to vectorize or inline
# a particular compilation (with fastmath=True a fresh compile and a cached one differed in the
# last bits, which breaks "every process evaluates the same field").
_FP = {"nnan", "ninf", "nsz"}
_ROUND = 6755399441055744.0  # 1.5 * 2^52: (x + _ROUND) - _ROUND rounds x to an integer


@njit(inline="always", fastmath=_FP)
def _fast_cos(x: float) -> float:
    # cos x = (-1)^n sin(pi f) with x/pi + 1/2 = n + f, |f| <= 1/2; odd Taylor polynomial to
    # degree 13 on [-pi/2, pi/2] (|error| < 1e-9). Branch-free, so the mode loop vectorizes.
    t = x * 0.3183098861837907 + 0.5
    n = (t + _ROUND) - _ROUND
    r = (t - n) * 3.141592653589793
    half = (0.5 * n + _ROUND) - _ROUND
    sgn = 1.0 - 2.0 * abs(n - 2.0 * half)
    z = r * r
    return (
        sgn
        * r
        * (
            1.0
            + z
            * (
                -1.0 / 6.0
                + z
                * (
                    1.0 / 120.0
                    + z
                    * (
                        -1.0 / 5040.0
                        + z * (1.0 / 362880.0 + z * (-1.0 / 39916800.0 + z * (1.0 / 6227020800.0)))
                    )
                )
            )
        )
    )


@njit(fastmath=_FP)
def _mode_sum(
    modes: np.ndarray, j: int, c: int, px: float, py: float, pz: float, t: float, buf: np.ndarray
) -> float:
    # Unit-variance sum sqrt(2/N) sum_n cos(k_n . p - omega_n t + phi_n) of layer j, component c.
    m = modes[j, c]
    kx, ky, kz, om, ph = m[0], m[1], m[2], m[3], m[4]
    n = m.shape[1]
    for i in range(n):  # elementwise: vectorizes without reassociation
        buf[i] = _fast_cos(kx[i] * px + ky[i] * py + kz[i] * pz - om[i] * t + ph[i])
    # Eight running sums in a fixed order (N is a multiple of 8), combined pairwise.
    a0 = a1 = a2 = a3 = a4 = a5 = a6 = a7 = 0.0
    for i in range(0, n, 8):
        a0 += buf[i]
        a1 += buf[i + 1]
        a2 += buf[i + 2]
        a3 += buf[i + 3]
        a4 += buf[i + 4]
        a5 += buf[i + 5]
        a6 += buf[i + 6]
        a7 += buf[i + 7]
    return (((a0 + a1) + (a2 + a3)) + ((a4 + a5) + (a6 + a7))) * math.sqrt(2.0 / n)


# Layout of the `params` vector shared by the kernels.
_P_GAIN, _P_Z0, _P_HMIN, _P_HMAX, _P_ORIGIN = 0, 1, 2, 3, 4
_P_EX, _P_EY, _P_CX, _P_CY = 5, 6, 7, 8
_P_OVERRIDE, _P_W20T, _P_SU, _P_SV, _P_SW = 9, 10, 11, 12, 13
_P_LOGH0, _P_LOGR = 14, 15
_N_PARAMS = 16


@njit(fastmath=_FP)
def _wind_kernel(
    modes: np.ndarray,
    params: np.ndarray,
    px: float,
    py: float,
    pz: float,
    t: float,
    out: np.ndarray,
    buf: np.ndarray,
) -> None:
    h = params[_P_ORIGIN] - pz
    hm = min(max(h, params[_P_HMIN]), params[_P_HMAX])
    U = params[_P_GAIN] * math.log(hm / params[_P_Z0])
    ht = min(max(h, 3.048), 304.8)
    if params[_P_OVERRIDE] > 0.5:
        su = params[_P_SU]
        sv = params[_P_SV]
        sw = params[_P_SW]
    else:
        sw = 0.1 * params[_P_W20T]
        su = sw / (0.177 + 0.000823 * ht / 0.3048) ** 0.4
        sv = su
    gu = 0.0
    gv = 0.0
    gw = 0.0
    if su != 0.0 or sv != 0.0 or sw != 0.0:
        K = modes.shape[0]
        j = 0
        a = 0.0
        if K > 1:
            s = (math.log(ht) - params[_P_LOGH0]) / params[_P_LOGR]
            j = min(max(int(math.floor(s)), 0), K - 2)
            a = min(max(s - j, 0.0), 1.0)
            if a > 1.0 - 1e-9:  # on a layer height: that layer alone (no rounding blend)
                j += 1
                a = 0.0
            elif a < 1e-9:
                a = 0.0
        w0 = 1.0 - a
        gu = w0 * _mode_sum(modes, j, 0, px, py, pz, t, buf)
        gv = w0 * _mode_sum(modes, j, 1, px, py, pz, t, buf)
        gw = w0 * _mode_sum(modes, j, 2, px, py, pz, t, buf)
        if a > 0.0:
            gu += a * _mode_sum(modes, j + 1, 0, px, py, pz, t, buf)
            gv += a * _mode_sum(modes, j + 1, 1, px, py, pz, t, buf)
            gw += a * _mode_sum(modes, j + 1, 2, px, py, pz, t, buf)
        norm = 1.0 / math.sqrt(w0 * w0 + a * a)
        gu *= su * norm
        gv *= sv * norm
        gw *= sw * norm
    ua = U + gu
    out[0] = ua * params[_P_EX] + gv * params[_P_CX]
    out[1] = ua * params[_P_EY] + gv * params[_P_CY]
    out[2] = gw


@njit(fastmath=_FP, cache=True)
def _wind_one(modes: np.ndarray, params: np.ndarray, p: np.ndarray, t: float) -> np.ndarray:
    out = np.empty(3)
    _wind_kernel(modes, params, p[0], p[1], p[2], t, out, np.empty(modes.shape[3]))
    return out


@njit(fastmath=_FP, cache=True)
def _wind_many(modes: np.ndarray, params: np.ndarray, P: np.ndarray, T: np.ndarray) -> np.ndarray:
    out = np.empty((P.shape[0], 3))
    buf = np.empty(modes.shape[3])
    for i in range(P.shape[0]):
        _wind_kernel(modes, params, P[i, 0], P[i, 1], P[i, 2], T[i], out[i], buf)
    return out


class DrydenWind:
    """Mean log-shear wind plus frozen Dryden turbulence advected with it (module docstring).

    A pure function of (p_ned_m, t_s): two instances built with the same arguments, in any
    process, return the same values.
    """

    def __init__(
        self,
        shear: ShearWind,
        seed: int,
        *,
        turbulence_W20_mps: float | None = None,
        sigma_mps: tuple[float, float, float] | None = None,
        length_scale_m: tuple[float, float, float] | None = None,
        n_modes: int = 128,
    ) -> None:
        """shear: the mean wind (its direction also fixes the u/v/w axes when its speed is 0).
        seed: scenario seed (int >= 0). turbulence_W20_mps: W20 (m/s) that sets the MIL-F-8785C
        intensity, default shear.W20_mps. sigma_mps: constant (sigma_u, sigma_v, sigma_w) in m/s
        replacing the height law. length_scale_m: constant (L_u, L_v, L_w) in m replacing the
        height law (one layer). n_modes: cosine modes per component and layer."""
        if seed < 0:
            raise ValueError(f"seed must be >= 0, got {seed}")
        if n_modes < 8 or n_modes % 8:
            raise ValueError(f"n_modes must be a positive multiple of 8, got {n_modes}")
        self.shear = shear
        self.seed = int(seed)
        self.turbulence_W20_mps = (
            shear.W20_mps if turbulence_W20_mps is None else float(turbulence_W20_mps)
        )
        self.sigma_override_mps = None if sigma_mps is None else tuple(float(s) for s in sigma_mps)
        self.length_scale_override_m = (
            None if length_scale_m is None else tuple(float(x) for x in length_scale_m)
        )
        if length_scale_m is None:
            self.layer_h_m = np.geomspace(DRYDEN_H_MIN_M, DRYDEN_H_MAX_M, N_LAYERS)
            L = np.array([dryden_parameters(h, 1.0)[3:] for h in self.layer_h_m])
        else:
            if min(length_scale_m) <= 0.0:
                raise ValueError(f"length_scale_m must be > 0, got {length_scale_m}")
            self.layer_h_m = np.array([max(shear.origin_agl_m, DRYDEN_H_MIN_M)])
            L = np.array([self.length_scale_override_m])
        U = np.array([shear.speed_mps(h) for h in self.layer_h_m])
        self.layer_L_m = L
        self.layer_U_mps = U

        rng = np.random.default_rng(np.random.SeedSequence([self.seed, _SEED_TAG]))
        e_a, e_c = shear.e_along_ned, shear.e_cross_ned
        e_d = np.array([0.0, 0.0, 1.0])
        modes = np.empty((len(self.layer_h_m), 3, 5, n_modes))
        for j in range(len(self.layer_h_m)):
            for c in range(3):
                k = _sample_component_modes(rng, L[j, c], c, n_modes)
                k_ned = k[:, 0:1] * e_a + k[:, 1:2] * e_c + k[:, 2:3] * e_d
                modes[j, c, 0:3] = k_ned.T
                modes[j, c, 3] = U[j] * k[:, 0]
                modes[j, c, 4] = rng.uniform(0.0, 2.0 * math.pi, n_modes)
        self._modes = np.ascontiguousarray(modes)

        p = np.zeros(_N_PARAMS)
        p[_P_GAIN] = shear._gain
        p[_P_Z0] = shear.z0_m
        p[_P_HMIN] = shear.h_min_m
        p[_P_HMAX] = shear.h_max_m
        p[_P_ORIGIN] = shear.origin_agl_m
        p[_P_EX], p[_P_EY] = e_a[0], e_a[1]
        p[_P_CX], p[_P_CY] = e_c[0], e_c[1]
        p[_P_W20T] = self.turbulence_W20_mps
        if self.sigma_override_mps is not None:
            p[_P_OVERRIDE] = 1.0
            p[_P_SU], p[_P_SV], p[_P_SW] = self.sigma_override_mps
        p[_P_LOGH0] = math.log(self.layer_h_m[0])
        p[_P_LOGR] = (
            math.log(self.layer_h_m[1] / self.layer_h_m[0]) if len(self.layer_h_m) > 1 else 1.0
        )
        self._params = p

    def sigmas_mps(self, h_agl_m: float) -> np.ndarray:
        """(3,) gust standard deviations (sigma_u, sigma_v, sigma_w) in m/s at h_agl_m (m)."""
        if self.sigma_override_mps is not None:
            return np.array(self.sigma_override_mps)
        return np.array(dryden_parameters(h_agl_m, self.turbulence_W20_mps)[:3])

    def length_scales_m(self, h_agl_m: float) -> np.ndarray:
        """(3,) specified length scales (L_u, L_v, L_w) in m at h_agl_m (m)."""
        if self.length_scale_override_m is not None:
            return np.array(self.length_scale_override_m)
        return np.array(dryden_parameters(h_agl_m, 1.0)[3:])

    def wind_ned(self, p_ned_m: np.ndarray, t_s: float) -> np.ndarray:
        """(3,) air velocity (NED, m/s) at p_ned_m (NED, m) and sim time t_s (s): mean + gust."""
        return _wind_one(
            self._modes, self._params, np.asarray(p_ned_m, dtype=np.float64), float(t_s)
        )

    def wind_ned_many(self, P_ned_m: np.ndarray, t_s: np.ndarray) -> np.ndarray:
        """(n, 3) air velocities at n positions P_ned_m (n, 3) and times t_s (n,) (m, s)."""
        P = np.ascontiguousarray(P_ned_m, dtype=np.float64).reshape(-1, 3)
        T = np.ascontiguousarray(np.broadcast_to(np.asarray(t_s, dtype=np.float64), (P.shape[0],)))
        return _wind_many(self._modes, self._params, P, T)
