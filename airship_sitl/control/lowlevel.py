"""Low-level control: heading, forward speed and altitude tracking with thrust allocation.

airship_model.md section 6: cascaded SISO loops with pole-placement gains on the effective
(added-mass-inclusive) inertias, feed-forward of the hull drag and of the net weight, and a
priority allocation to the two vectored side thrusters and the stern thruster:
altitude first, a yaw reserve next, speed gets what remains.

    heading:  r_ref  = sat(r_ff - k_psi ssa(psi - psi_d) - k_ipsi int e_psi, r_max)
              a_r    = k_r (r_ref - r)                                  k_r = 2 zeta w_n, k_psi = w_n/(2 zeta)
    altitude: hd_ref = sat(hd_ff - k_h (h - h_d) - k_ih int e_h, climb_max)
              a_down = -k_w (hd_ref - h_dot)                            k_w = 2 zeta w_n, k_h = w_n/(2 zeta)
    speed:    a_u    = u_dot_d - k_u (u - u_d) - k_iu int e_u
    body:     a_x = a_u,  a_z = (a_down + sin(theta) a_u) / cos(theta)
    tau_d  = diag(M) [a_x, ., a_z, ., ., a_r] - tau_passive(x)          (partial feedback linearisation)

tau_passive holds every modelled load but the thrusters': damping, Coriolis (Munk moment
included) and restoring forces. Cancelling it matters for yaw: the Munk moment of a turning
hull is of the size of the control authority, and a damping-only feed-forward overcompensates
and lets a 30 deg heading step overshoot to 100 deg. All gains follow from the model file's
bandwidths; the integrators stop while the allocation saturates (conditional-integration
anti-windup).

Wind (docs/control.md, "Wind"): the controller knows only what the airship measures: its
INS (body velocity over ground, attitude, rates), the pitot's body-x airspeed u_r and its
thrusters' state. Its wind estimate is control/wind_observer.py's, the wind that makes the
airship's model agree with the measured motion. tau_passive is evaluated with
the body velocity relative to that estimated air, never the simulator's true wind or gust.
Velocity, position and course references are flown with it: the heading is the direction of the
air velocity that makes the asked ground velocity good (the wind triangle); on station in a wind
the airship heads into it and holds its position with small ground velocities
(HOLD_GAIN_PER_S, HOLD_SPEED_MPS).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from airship_common.navigation import wind_triangle_values
from airship_sitl.control.references import (
    CourseSpeedAltitude,
    HeadingSpeedAltitude,
    Idle,
    PositionTarget,
    Reference,
    VelocityTarget,
)
from airship_sitl.physics.params import AirshipModel


HOLD_WIND_MPS = 0.2
"""Above this estimated wind (m/s) station keeping heads into the wind instead of holding a yaw."""
HOLD_GAIN_PER_S = 0.1
"""Station keeping: ground velocity (m/s) asked per m of position error ..."""
HOLD_SPEED_MPS = 0.5
"""... up to this ground speed (m/s)."""
STEERAGE_MPS = 0.3
"""Least airspeed (m/s) along the course that CourseSpeedAltitude asks for (steerage)."""


def _ssa(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def _clip(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


@dataclass(frozen=True)
class Measured:
    """What the controller reads each step (a real airship would estimate it)."""

    psi_rad: float
    theta_rad: float
    phi_rad: float
    r_radps: float
    u_mps: float            # body-x ground velocity
    u_r_mps: float          # body-x airspeed
    w_r_mps: float          # body-z airspeed
    h_up_m: float
    h_dot_mps: float
    p_n_m: float
    p_e_m: float
    v_n_mps: float
    v_e_mps: float
    mu_rad: float           # actual vectoring angle
    tau_passive: tuple[float, float, float, float, float, float]  # N, N m, with the wind estimate
    w_n_mps: float = 0.0    # the wind estimate (control/wind_observer.py), north
    w_e_mps: float = 0.0    # and east


@dataclass
class _LoopState:
    i_u: float = 0.0
    i_psi: float = 0.0
    i_h: float = 0.0
    h_hold_m: float | None = None
    psi_hold_rad: float | None = None
    on_station: bool = False
    mode: type | None = None


@dataclass(frozen=True)
class Allocation:
    """Thruster commands and whether any limit bound."""

    u_cmd: tuple[float, float, float, float]   # T_port, T_stbd, mu, T_stern
    saturated: bool


class LowLevelController:
    """Tracks a Reference by commanding [T_port, T_stbd, mu, T_stern]; one call per physics step."""

    def __init__(self, model: AirshipModel) -> None:
        c = model.cfg.control
        self.model = model
        z = c.zeta
        wu, wpsi, wh = c.bandwidth.speed_radps, c.bandwidth.heading_radps, c.bandwidth.altitude_radps
        self.k_u = wu
        self.k_iu = c.integral_ratio * wu * self.k_u
        self.k_r = 2.0 * z * wpsi
        self.k_psi = wpsi / (2.0 * z)
        self.k_ipsi = c.integral_ratio * wpsi * self.k_psi
        self.k_w = 2.0 * z * wh
        self.k_h = wh / (2.0 * z)
        self.k_ih = c.integral_ratio * wh * self.k_h
        M = model.M
        self.m11, self.m33, self.m66 = M[0, 0], M[2, 2], M[5, 5]
        lim = c.limits
        self.u_max, self.u_min = lim.u_max_mps, lim.u_min_mps
        self.climb_max = lim.climb_max_mps
        self.r_max = math.radians(lim.yaw_rate_max_deg_s)
        self.accept_radius = lim.accept_radius_m
        s, st = model.cfg.thrusters.side, model.cfg.thrusters.stern
        self.T_max, self.y_p, self.x_s, self.Ts_max = s.T_max_n, s.y_m, st.x_m, st.T_max_n
        self.mu_min, self.mu_max = math.radians(s.mu_min_deg), math.radians(s.mu_max_deg)
        self.yaw_reserve = c.yaw_reserve
        self.band_u = 0.1 * self.u_max
        self.band_h = self.climb_max / self.k_h * 0.2
        self.band_psi = math.radians(5.0)
        # Approach profile: the speed from which hull drag alone, (m + A11) u_dot = -(X_uu u^2 +
        # D_L11 u), stops the airship within the remaining distance d:
        #   s(u) = (m + A11)/X_uu ln(1 + X_uu u / D_L11)  =>  u(d) = D_L11/X_uu (exp(X_uu d/(m + A11)) - 1).
        # Reverse vectoring is not counted on: altitude has priority for the thrust.
        self.X_uu = 0.5 * model.cfg.atmosphere.rho_kgm3 * model.cfg.hull.V_m3 ** (2.0 / 3.0) * model.cfg.aero.C_DV
        self.d_u = max(float(model.D_L[0]), 1e-3 * self.m11)   # a floor keeps u(d) finite
        self._s = _LoopState()

    def stopping_speed(self, dist_m: float) -> float:
        """Largest forward speed (m/s) from which drag alone stops the airship within dist_m (m)."""
        x = min(self.X_uu * dist_m / self.m11, 30.0)
        return self.d_u / self.X_uu * math.expm1(x)

    def reset(self) -> None:
        """Forget integrators and holds (disarm, mode change)."""
        self._s = _LoopState()

    # -- guidance: every reference becomes (psi_d, r_ff, u_d, u_dot_ff, h_d or hd_ref) ----------

    def _guidance(self, ref: Reference, m: Measured, dt: float):
        s = self._s
        w_n, w_e = m.w_n_mps, m.w_e_mps
        if isinstance(ref, HeadingSpeedAltitude):
            return ref.psi_rad, ref.r_ff_radps, _clip(ref.u_mps, self.u_min, self.u_max), ref.u_dot_ff_mps2, ref.h_up_m, ref.h_dot_ff_mps
        if isinstance(ref, CourseSpeedAltitude):
            psi_d, _va, u_g, _vg = wind_triangle_values(ref.chi_rad, ref.v_mps, w_n, w_e, STEERAGE_MPS, self.u_max)
            align = max(0.0, math.cos(_ssa(m.psi_rad - psi_d))) ** 4
            return psi_d, ref.chi_dot_ff_radps, _clip(u_g * align, self.u_min, self.u_max), 0.0, ref.h_up_m, 0.0
        if isinstance(ref, VelocityTarget):
            vn, ve, vd = ref.v_ned_mps
            a_n, a_e = vn - w_n, ve - w_e   # the air velocity that makes (vn, ve) good
            va = math.hypot(a_n, a_e)
            if s.h_hold_m is None:
                s.h_hold_m = m.h_up_m
            hd = _clip(-vd, -self.climb_max, self.climb_max)
            s.h_hold_m += hd * dt
            if va > 0.05 * self.u_max:
                psi_d = math.atan2(a_e, a_n)
                s.psi_hold_rad = psi_d
            elif ref.yaw_rad is not None:
                psi_d = ref.yaw_rad
            elif ref.yaw_rate_radps is not None:
                s.psi_hold_rad = (s.psi_hold_rad if s.psi_hold_rad is not None else m.psi_rad) + ref.yaw_rate_radps * dt
                psi_d = s.psi_hold_rad
            else:
                if s.psi_hold_rad is None:
                    s.psi_hold_rad = m.psi_rad
                psi_d = s.psi_hold_rad
            align = max(0.0, math.cos(_ssa(m.psi_rad - psi_d)))
            u_g = vn * math.cos(psi_d) + ve * math.sin(psi_d)
            return psi_d, 0.0, _clip(u_g * align, self.u_min, self.u_max), 0.0, s.h_hold_m, hd
        if isinstance(ref, PositionTarget):
            n, e, d = ref.p_ned_m
            dn, de = n - m.p_n_m, e - m.p_e_m
            dist = math.hypot(dn, de)
            # Station keeping with hysteresis: inside the acceptance radius the airship stops and
            # holds its heading rather than chasing the point (which, underactuated, it would
            # orbit at its minimum turn radius); it re-approaches past twice that radius.
            if s.on_station and dist > 2.0 * self.accept_radius:
                s.on_station = False
            elif not s.on_station and (dist < self.accept_radius or (
                    dist < 2.0 * self.accept_radius and dn * m.v_n_mps + de * m.v_e_mps <= 0.0)):
                s.on_station = True
                s.psi_hold_rad = m.psi_rad
            if s.on_station:
                if math.hypot(w_n, w_e) < HOLD_WIND_MPS:
                    psi_d = ref.yaw_rad if ref.yaw_rad is not None else s.psi_hold_rad
                    return psi_d, 0.0, 0.0, 0.0, -d, 0.0
                # In a wind: head into the air velocity that holds the point (weathervane), the
                # position error asking for a small ground velocity.
                k = min(HOLD_GAIN_PER_S, HOLD_SPEED_MPS / dist) if dist > 0.0 else HOLD_GAIN_PER_S
                g_n, g_e = k * dn, k * de
                psi_d = math.atan2(g_e - w_e, g_n - w_n)
                u_g = g_n * math.cos(psi_d) + g_e * math.sin(psi_d)
                return psi_d, 0.0, _clip(u_g, self.u_min, self.u_max), 0.0, -d, 0.0
            u_lim = self.u_max if ref.max_speed_mps is None else min(self.u_max, ref.max_speed_mps)
            bearing = math.atan2(de, dn)
            v_g = min(u_lim, self.stopping_speed(dist))
            g_n, g_e = v_g * math.cos(bearing), v_g * math.sin(bearing)
            a_n, a_e = g_n - w_n, g_e - w_e
            psi_d = math.atan2(a_e, a_n) if math.hypot(a_n, a_e) > 1e-6 else bearing
            # cos^4: a target well off the nose is turned towards at near-zero speed (the stern
            # thruster pivots the hull) instead of being orbited at the minimum turn radius.
            align = max(0.0, math.cos(_ssa(m.psi_rad - psi_d))) ** 4
            u_g = g_n * math.cos(psi_d) + g_e * math.sin(psi_d)
            u_d = min(u_lim, max(0.0, u_g)) * align
            return psi_d, 0.0, u_d, 0.0, -d, 0.0
        raise TypeError(f"unsupported reference {ref!r}")

    # -- loops and allocation -------------------------------------------------------------------

    def update(self, ref: Reference, m: Measured, dt: float) -> Allocation:
        """Thruster commands for one physics step of dt (s); m carries the wind estimate of the
        step and tau_passive evaluated with it (Airship.measure, control/wind_observer.py)."""
        s = self._s
        if isinstance(ref, Idle):
            self.reset()
            return Allocation((0.0, 0.0, 0.0, 0.0), False)
        if s.mode is not type(ref):
            self.reset()
            s = self._s
            s.mode = type(ref)
        psi_d, r_ff, u_d, u_dot_ff, h_d, hd_ff = self._guidance(ref, m, dt)

        e_psi = _ssa(m.psi_rad - psi_d)
        r_ref = _clip(r_ff - self.k_psi * e_psi - self.k_ipsi * s.i_psi, -self.r_max, self.r_max)
        a_r = self.k_r * (r_ref - m.r_radps)

        e_h = m.h_up_m - h_d
        hd_ref = _clip(hd_ff - self.k_h * e_h - self.k_ih * s.i_h, -self.climb_max, self.climb_max)
        a_down = -self.k_w * (hd_ref - m.h_dot_mps)

        e_u = m.u_mps - u_d
        a_u = u_dot_ff - self.k_u * e_u - self.k_iu * s.i_u

        cth, sth = math.cos(m.theta_rad), math.sin(m.theta_rad)
        a_z = (a_down + sth * a_u) / max(cth, 0.2)
        tp = m.tau_passive
        X_d = self.m11 * a_u - tp[0]
        Z_d = self.m33 * a_z - tp[2]
        N_d = self.m66 * a_r - tp[5]
        alloc = self._allocate(X_d, Z_d, N_d, m.mu_rad)

        # Integrate only near the reference and unsaturated: the integrators are there for
        # steady disturbances, not for the transient of a large step (which they would overshoot).
        if not alloc.saturated:
            if abs(e_u) < self.band_u:
                s.i_u += e_u * dt
            if abs(e_h) < self.band_h:
                s.i_h += e_h * dt
            if abs(e_psi) < self.band_psi:
                s.i_psi += e_psi * dt
        return alloc

    def _allocate(self, X_d: float, Z_d: float, N_d: float, mu_actual: float) -> Allocation:
        """(X, Z, N) -> (T_port, T_stbd, mu, T_stern), airship_model.md section 6 steps 1-4."""
        T_max = self.T_max
        saturated = False
        dT_yaw = min(abs(N_d) / (2.0 * self.y_p), self.yaw_reserve * T_max)
        T_sum_max = 2.0 * T_max - 2.0 * dT_yaw
        T_req = math.hypot(X_d, Z_d)
        X_c, Z_c = X_d, Z_d
        if T_req > T_sum_max:
            saturated = True
            Z_c = _clip(Z_d, -T_sum_max, T_sum_max)
            X_c = math.copysign(math.sqrt(max(T_sum_max * T_sum_max - Z_c * Z_c, 0.0)), X_d)
        mu_cmd = math.atan2(-Z_c, X_c)
        if mu_cmd < self.mu_min or mu_cmd > self.mu_max:
            # Outside the vectoring range: pick the nearer limit (wrapping through +-pi).
            d_lo = abs(_ssa(mu_cmd - self.mu_min))
            d_hi = abs(_ssa(mu_cmd - self.mu_max))
            mu_cmd = self.mu_min if d_lo < d_hi else self.mu_max
            saturated = True
        # Thrust along the vectoring angle actually reached (the servo lags the command).
        T_sum = max(0.0, X_c * math.cos(mu_actual) - Z_c * math.sin(mu_actual))
        T_sum = min(T_sum, 2.0 * T_max)
        cmu = math.cos(mu_actual)
        N_diff = 0.0
        if abs(cmu) > 0.1:
            lim = self.y_p * abs(cmu) * min(T_sum, 2.0 * T_max - T_sum)
            N_diff = _clip(N_d, -lim, lim)
        dT = N_diff / (2.0 * self.y_p * cmu) if N_diff != 0.0 else 0.0
        T1 = T_sum / 2.0 + dT
        T2 = T_sum / 2.0 - dT
        Ts_req = (N_d - N_diff) / self.x_s
        Ts = _clip(Ts_req, -self.Ts_max, self.Ts_max)
        if Ts != Ts_req:
            saturated = True
        return Allocation((T1, T2, mu_cmd, Ts), saturated)


# -- the same controller compiled, for the physics loop ------------------------------------------
#
# `LowLevelController` above is the readable definition; `compiled_update` is the same arithmetic
# in the same order (numba, no fastmath), called by Airship.step once per physics step together
# with the RK4 step (airship_sitl/physics/dynamics.py), so a physics step is one compiled call.
# tests/unit/test_sitl_perf_physics.py holds the two to the same trajectories.

from numba import njit  # noqa: E402

from airship_sitl.control import wind_observer as _wo  # noqa: E402
from airship_sitl.physics import dynamics as _dyn  # noqa: E402

# Reference vector: [kind, f0..f5, flag0, flag1] (flags 1.0 = the optional field is set)
REF_IDLE, REF_HSA, REF_VEL, REF_POS, REF_CSA = 0.0, 1.0, 2.0, 3.0, 4.0
NREF = 9
NWIND = _wo.NW   # the wind observer's state (control/wind_observer.py), kept across mode changes
# Loop state vector: i_u, i_psi, i_h, h_hold_m, has_h_hold, psi_hold_rad, has_psi_hold, on_station, mode
S_IU, S_IPSI, S_IH, S_HHOLD, S_HAS_HHOLD, S_PSIHOLD, S_HAS_PSIHOLD, S_ONSTATION, S_MODE = range(9)
NSTATE = 9
# Gain / limit vector
(G_KU, G_KIU, G_KR, G_KPSI, G_KIPSI, G_KW, G_KH, G_KIH, G_M11, G_M33, G_M66, G_UMAX, G_UMIN,
 G_CLIMB, G_RMAX, G_ACC, G_TMAX, G_YP, G_XS, G_TSMAX, G_MUMIN, G_MUMAX, G_YAWRES, G_BANDU,
 G_BANDH, G_BANDPSI, G_XUU, G_DU) = range(28)
NGAIN = 28


def encode_reference(ref: Reference, out: np.ndarray) -> None:
    """Write `ref` into the reference vector `out` (NREF floats) of `compiled_update`."""
    out[:] = 0.0
    if isinstance(ref, HeadingSpeedAltitude):
        out[0] = REF_HSA
        out[1:7] = (ref.psi_rad, ref.u_mps, ref.h_up_m, ref.r_ff_radps, ref.u_dot_ff_mps2, ref.h_dot_ff_mps)
    elif isinstance(ref, CourseSpeedAltitude):
        out[0] = REF_CSA
        out[1:5] = (ref.chi_rad, ref.v_mps, ref.h_up_m, ref.chi_dot_ff_radps)
    elif isinstance(ref, VelocityTarget):
        out[0] = REF_VEL
        out[1:4] = ref.v_ned_mps
        if ref.yaw_rad is not None:
            out[4], out[7] = ref.yaw_rad, 1.0
        if ref.yaw_rate_radps is not None:
            out[5], out[8] = ref.yaw_rate_radps, 1.0
    elif isinstance(ref, PositionTarget):
        out[0] = REF_POS
        out[1:4] = ref.p_ned_m
        if ref.yaw_rad is not None:
            out[4], out[7] = ref.yaw_rad, 1.0
        if ref.max_speed_mps is not None:
            out[5], out[8] = ref.max_speed_mps, 1.0
    elif isinstance(ref, Idle):
        out[0] = REF_IDLE
    else:
        raise TypeError(f"unsupported reference {ref!r}")


def reset_loop_state(S: np.ndarray) -> None:
    """LowLevelController.reset on the loop state vector (in Python: one compiled entry point
    less to load at start-up)."""
    S[:] = 0.0
    S[S_MODE] = -1.0


def gain_vector(c: LowLevelController) -> np.ndarray:
    """The gains and limits of `c` as the vector `compiled_update` reads."""
    g = np.empty(NGAIN)
    g[G_KU], g[G_KIU], g[G_KR], g[G_KPSI], g[G_KIPSI] = c.k_u, c.k_iu, c.k_r, c.k_psi, c.k_ipsi
    g[G_KW], g[G_KH], g[G_KIH] = c.k_w, c.k_h, c.k_ih
    g[G_M11], g[G_M33], g[G_M66] = c.m11, c.m33, c.m66
    g[G_UMAX], g[G_UMIN], g[G_CLIMB], g[G_RMAX], g[G_ACC] = c.u_max, c.u_min, c.climb_max, c.r_max, c.accept_radius
    g[G_TMAX], g[G_YP], g[G_XS], g[G_TSMAX] = c.T_max, c.y_p, c.x_s, c.Ts_max
    g[G_MUMIN], g[G_MUMAX], g[G_YAWRES] = c.mu_min, c.mu_max, c.yaw_reserve
    g[G_BANDU], g[G_BANDH], g[G_BANDPSI] = c.band_u, c.band_h, c.band_psi
    g[G_XUU], g[G_DU] = c.X_uu, c.d_u
    return g


_JIT = dict(cache=True, nogil=True)


# The compiled controller uses the Python controller's own helpers, compiled.
_ssa_c = njit(**_JIT)(_ssa)
_clip_c = njit(**_JIT)(_clip)
_wind_triangle_c = njit(**_JIT)(wind_triangle_values)


@njit(**_JIT)
def _dl_mul(x: float, y: float):
    """x * y as an unevaluated sum hi + lo (Dekker; Veltkamp split at 2^27 + 1)."""
    t = x * 134217729.0
    xh = t - (t - x)
    xl = x - xh
    t = y * 134217729.0
    yh = t - (t - y)
    yl = y - yh
    p = xh * yh
    q = xh * yl + xl * yh
    z = p + q
    return z, p - z + q + xl * yl


@njit(**_JIT)
def _hypot_c(a: float, b: float) -> float:
    """math.hypot(a, b) as CPython computes it (vector_norm: scaled, compensated sum of squares,
    one differential correction), so compiled and Python control agree to the last bit; the C
    library's hypot differs from it in the last bit for ~0.6 % of inputs."""
    a, b = abs(a), abs(b)
    if math.isinf(a) or math.isinf(b):
        return math.inf
    if math.isnan(a) or math.isnan(b):
        return math.nan
    mx = a if a > b else b
    if mx == 0.0:
        return mx
    _m, e = math.frexp(mx)
    if e < -1020:
        return math.hypot(a, b)  # subnormal range: never met by a controller
    scale = math.ldexp(1.0, -e)
    csum, frac1, frac2 = 1.0, 0.0, 0.0
    for x in (a * scale, b * scale):
        hi, lo = _dl_mul(x, x)
        s = csum + hi
        frac2 += (csum - s) + hi
        csum = s
        frac1 += lo
    h = math.sqrt(csum - 1.0 + (frac1 + frac2))
    hi, lo = _dl_mul(-h, h)
    s = csum + hi
    frac2 += (csum - s) + hi
    csum = s
    frac1 += lo
    x = csum - 1.0 + (frac1 + frac2)
    h += x / (2.0 * h)
    return h / scale


@njit(**_JIT)
def _reset_c(S: np.ndarray) -> None:
    for i in range(NSTATE):
        S[i] = 0.0
    S[S_MODE] = -1.0


@njit(**_JIT)
def compiled_update(ref: np.ndarray, S: np.ndarray, G: np.ndarray, o: np.ndarray, mu_rad: float,
                    dt: float, u_cmd: np.ndarray, tp: np.ndarray, W: np.ndarray) -> bool:
    """LowLevelController.update on vectors: reference `ref`, loop state `S` (updated in place),
    gains `G`, the observation vector `o` of physics.dynamics.observe, the actual vectoring
    angle, the wind observer's state `W` and tau_passive `tp` evaluated with its estimate;
    writes [T_port, T_stbd, mu, T_stern] into u_cmd and returns whether a limit bound."""
    w_n, w_e = W[_wo.W_N], W[_wo.W_E]
    kind = ref[0]
    if kind == REF_IDLE:
        _reset_c(S)
        for i in range(4):
            u_cmd[i] = 0.0
        return False
    if S[S_MODE] != kind:
        _reset_c(S)
        S[S_MODE] = kind
    psi_m = o[_dyn.O_RPY + 2]
    theta_m = o[_dyn.O_RPY + 1]
    r_m = o[_dyn.O_W + 2]
    u_m = o[_dyn.O_VB]
    h_m = -o[_dyn.O_P + 2]
    hdot_m = -o[_dyn.O_V + 2]
    pn, pe = o[_dyn.O_P], o[_dyn.O_P + 1]
    vn_m, ve_m = o[_dyn.O_V], o[_dyn.O_V + 1]
    u_max, u_min, climb_max = G[G_UMAX], G[G_UMIN], G[G_CLIMB]
    # guidance
    if kind == REF_HSA:
        psi_d, r_ff, u_d, u_dot_ff, h_d, hd_ff = ref[1], ref[4], _clip_c(ref[2], u_min, u_max), ref[5], ref[3], ref[6]
    elif kind == REF_CSA:
        psi_d, _va, u_g, _vg = _wind_triangle_c(ref[1], ref[2], w_n, w_e, STEERAGE_MPS, u_max)
        align = max(0.0, math.cos(_ssa_c(psi_m - psi_d))) ** 4.0
        r_ff, u_d, u_dot_ff, h_d, hd_ff = ref[4], _clip_c(u_g * align, u_min, u_max), 0.0, ref[3], 0.0
    elif kind == REF_VEL:
        vn, ve, vd = ref[1], ref[2], ref[3]
        a_n, a_e = vn - w_n, ve - w_e
        va = _hypot_c(a_n, a_e)
        if S[S_HAS_HHOLD] == 0.0:
            S[S_HHOLD] = h_m
            S[S_HAS_HHOLD] = 1.0
        hd = _clip_c(-vd, -climb_max, climb_max)
        S[S_HHOLD] += hd * dt
        if va > 0.05 * u_max:
            psi_d = math.atan2(a_e, a_n)
            S[S_PSIHOLD] = psi_d
            S[S_HAS_PSIHOLD] = 1.0
        elif ref[7] != 0.0:
            psi_d = ref[4]
        elif ref[8] != 0.0:
            S[S_PSIHOLD] = (S[S_PSIHOLD] if S[S_HAS_PSIHOLD] != 0.0 else psi_m) + ref[5] * dt
            S[S_HAS_PSIHOLD] = 1.0
            psi_d = S[S_PSIHOLD]
        else:
            if S[S_HAS_PSIHOLD] == 0.0:
                S[S_PSIHOLD] = psi_m
                S[S_HAS_PSIHOLD] = 1.0
            psi_d = S[S_PSIHOLD]
        align = max(0.0, math.cos(_ssa_c(psi_m - psi_d)))
        u_g = vn * math.cos(psi_d) + ve * math.sin(psi_d)
        psi_d, r_ff, u_d, u_dot_ff, h_d, hd_ff = psi_d, 0.0, _clip_c(u_g * align, u_min, u_max), 0.0, S[S_HHOLD], hd
    else:
        n, e, d = ref[1], ref[2], ref[3]
        dn, de = n - pn, e - pe
        dist = _hypot_c(dn, de)
        acc = G[G_ACC]
        if S[S_ONSTATION] != 0.0 and dist > 2.0 * acc:
            S[S_ONSTATION] = 0.0
        elif S[S_ONSTATION] == 0.0 and (dist < acc or (
                dist < 2.0 * acc and dn * vn_m + de * ve_m <= 0.0)):
            S[S_ONSTATION] = 1.0
            S[S_PSIHOLD] = psi_m
            S[S_HAS_PSIHOLD] = 1.0
        if S[S_ONSTATION] != 0.0:
            if _hypot_c(w_n, w_e) < HOLD_WIND_MPS:
                psi_d = ref[4] if ref[7] != 0.0 else S[S_PSIHOLD]
                r_ff, u_d, u_dot_ff, h_d, hd_ff = 0.0, 0.0, 0.0, -d, 0.0
            else:
                k = min(HOLD_GAIN_PER_S, HOLD_SPEED_MPS / dist) if dist > 0.0 else HOLD_GAIN_PER_S
                g_n, g_e = k * dn, k * de
                psi_d = math.atan2(g_e - w_e, g_n - w_n)
                u_g = g_n * math.cos(psi_d) + g_e * math.sin(psi_d)
                r_ff, u_d, u_dot_ff, h_d, hd_ff = 0.0, _clip_c(u_g, u_min, u_max), 0.0, -d, 0.0
        else:
            u_lim = u_max if ref[8] == 0.0 else min(u_max, ref[5])
            bearing = math.atan2(de, dn)
            xs = min(G[G_XUU] * dist / G[G_M11], 30.0)
            stop_u = G[G_DU] / G[G_XUU] * math.expm1(xs)
            v_g = min(u_lim, stop_u)
            g_n, g_e = v_g * math.cos(bearing), v_g * math.sin(bearing)
            a_n, a_e = g_n - w_n, g_e - w_e
            psi_d = math.atan2(a_e, a_n) if _hypot_c(a_n, a_e) > 1e-6 else bearing
            align = max(0.0, math.cos(_ssa_c(psi_m - psi_d))) ** 4.0
            u_g = g_n * math.cos(psi_d) + g_e * math.sin(psi_d)
            u_d = min(u_lim, max(0.0, u_g)) * align
            r_ff, u_dot_ff, h_d, hd_ff = 0.0, 0.0, -d, 0.0
    # loops
    e_psi = _ssa_c(psi_m - psi_d)
    r_ref = _clip_c(r_ff - G[G_KPSI] * e_psi - G[G_KIPSI] * S[S_IPSI], -G[G_RMAX], G[G_RMAX])
    a_r = G[G_KR] * (r_ref - r_m)
    e_h = h_m - h_d
    hd_ref = _clip_c(hd_ff - G[G_KH] * e_h - G[G_KIH] * S[S_IH], -climb_max, climb_max)
    a_down = -G[G_KW] * (hd_ref - hdot_m)
    e_u = u_m - u_d
    a_u = u_dot_ff - G[G_KU] * e_u - G[G_KIU] * S[S_IU]
    cth, sth = math.cos(theta_m), math.sin(theta_m)
    a_z = (a_down + sth * a_u) / max(cth, 0.2)
    X_d = G[G_M11] * a_u - tp[0]
    Z_d = G[G_M33] * a_z - tp[2]
    N_d = G[G_M66] * a_r - tp[5]
    # allocation (LowLevelController._allocate)
    T_max = G[G_TMAX]
    y_p = G[G_YP]
    saturated = False
    dT_yaw = min(abs(N_d) / (2.0 * y_p), G[G_YAWRES] * T_max)
    T_sum_max = 2.0 * T_max - 2.0 * dT_yaw
    T_req = _hypot_c(X_d, Z_d)
    X_c, Z_c = X_d, Z_d
    if T_req > T_sum_max:
        saturated = True
        Z_c = _clip_c(Z_d, -T_sum_max, T_sum_max)
        X_c = math.copysign(math.sqrt(max(T_sum_max * T_sum_max - Z_c * Z_c, 0.0)), X_d)
    mu_cmd = math.atan2(-Z_c, X_c)
    mu_min, mu_max = G[G_MUMIN], G[G_MUMAX]
    if mu_cmd < mu_min or mu_cmd > mu_max:
        d_lo = abs(_ssa_c(mu_cmd - mu_min))
        d_hi = abs(_ssa_c(mu_cmd - mu_max))
        mu_cmd = mu_min if d_lo < d_hi else mu_max
        saturated = True
    T_sum = max(0.0, X_c * math.cos(mu_rad) - Z_c * math.sin(mu_rad))
    T_sum = min(T_sum, 2.0 * T_max)
    cmu = math.cos(mu_rad)
    N_diff = 0.0
    if abs(cmu) > 0.1:
        lim = y_p * abs(cmu) * min(T_sum, 2.0 * T_max - T_sum)
        N_diff = _clip_c(N_d, -lim, lim)
    dT = N_diff / (2.0 * y_p * cmu) if N_diff != 0.0 else 0.0
    Ts_req = (N_d - N_diff) / G[G_XS]
    Ts = _clip_c(Ts_req, -G[G_TSMAX], G[G_TSMAX])
    if Ts != Ts_req:
        saturated = True
    u_cmd[0] = T_sum / 2.0 + dT
    u_cmd[1] = T_sum / 2.0 - dT
    u_cmd[2] = mu_cmd
    u_cmd[3] = Ts
    if not saturated:
        if abs(e_u) < G[G_BANDU]:
            S[S_IU] += e_u * dt
        if abs(e_h) < G[G_BANDH]:
            S[S_IH] += e_h * dt
        if abs(e_psi) < G[G_BANDPSI]:
            S[S_IPSI] += e_psi * dt
    return saturated


@njit(**_JIT)
def observe_and_passive(x: np.ndarray, o: np.ndarray, W: np.ndarray, dt: float, P: np.ndarray,
                        MRB: np.ndarray, MA: np.ndarray, DL: np.ndarray, strip_x: np.ndarray,
                        strip_Ddx: np.ndarray) -> np.ndarray:
    """One step of the wind observer on W (its pitot reading is o's body-x airspeed), then
    tau_passive of x with the air moving at the estimate: what the
    controller can know of the loads on the hull (module docstring, "Wind")."""
    _wo.observe(W, x, o[_dyn.O_VREL], dt, P, MRB, MA, DL, strip_x, strip_Ddx)
    vw = np.zeros(3)
    vw[0], vw[1], vw[2] = W[_wo.W_N], W[_wo.W_E], W[_wo.W_D]
    return _dyn.tau_passive(x, vw, P, MRB, MA, DL, strip_x, strip_Ddx)


@njit(**_JIT)
def closed_loop_rk4(x: np.ndarray, ref: np.ndarray, S: np.ndarray, G: np.ndarray, o: np.ndarray,
                    vw_ned: np.ndarray, tau_dist: np.ndarray, dt: float, u_cmd: np.ndarray,
                    W: np.ndarray, P: np.ndarray, MRB: np.ndarray, MA: np.ndarray, Minv: np.ndarray,
                    DL: np.ndarray, strip_x: np.ndarray, strip_Ddx: np.ndarray):
    """One closed-loop physics step: `compiled_update` from the observation `o` of x (and the
    wind estimate W, updated in place), then physics.dynamics.rk4_step in the true wind vw_ned
    with the commands held. Returns (x after dt, saturated)."""
    tp = observe_and_passive(x, o, W, dt, P, MRB, MA, DL, strip_x, strip_Ddx)
    sat = compiled_update(ref, S, G, o, x[_dyn.IX_ACT + 2], dt, u_cmd, tp, W)
    xn = _dyn.rk4_step(x, u_cmd, vw_ned, tau_dist, dt, P, MRB, MA, Minv, DL, strip_x, strip_Ddx)
    return xn, sat


@njit(**_JIT)
def closed_loop_step_calm(x: np.ndarray, ref: np.ndarray, S: np.ndarray, G: np.ndarray, o: np.ndarray,
                          tau_dist: np.ndarray, dt: float, u_cmd: np.ndarray, W: np.ndarray,
                          P: np.ndarray, MRB: np.ndarray, MA: np.ndarray, Minv: np.ndarray,
                          DL: np.ndarray, strip_x: np.ndarray, strip_Ddx: np.ndarray):
    """`closed_loop_rk4` in calm air (true wind 0) followed by physics.dynamics.observe of the
    new state: returns (x after dt, its observation vector, saturated)."""
    vw = np.zeros(3)
    tp = observe_and_passive(x, o, W, dt, P, MRB, MA, DL, strip_x, strip_Ddx)
    sat = compiled_update(ref, S, G, o, x[_dyn.IX_ACT + 2], dt, u_cmd, tp, W)
    xn = _dyn.rk4_step(x, u_cmd, vw, tau_dist, dt, P, MRB, MA, Minv, DL, strip_x, strip_Ddx)
    v_prev = o[_dyn.O_V:_dyn.O_V + 3]
    on = _dyn.observe(xn, vw, v_prev, dt, P, MRB, MA, DL, strip_x, strip_Ddx)
    return xn, on, sat


@njit(**_JIT)
def closed_loop_steps_calm(n: int, x: np.ndarray, ref: np.ndarray, S: np.ndarray, G: np.ndarray,
                           o: np.ndarray, tau_dist: np.ndarray, dt: float, u_cmd: np.ndarray,
                           W: np.ndarray, P: np.ndarray, MRB: np.ndarray, MA: np.ndarray,
                           Minv: np.ndarray, DL: np.ndarray, strip_x: np.ndarray,
                           strip_Ddx: np.ndarray):
    """`n` steps of `closed_loop_step_calm` under one reference, in one call: returns (x after
    n dt, its observation vector, saturated in the last step, |T_port| + |T_stbd| + |T_stern|
    (N) after each step, p_ned (m, n x 3) after each step). The same arithmetic as n single
    calls, so the same trajectory."""
    thrust = np.empty(n)
    p_ned = np.empty((n, 3))
    sat = False
    for i in range(n):
        x, o, sat = closed_loop_step_calm(x, ref, S, G, o, tau_dist, dt, u_cmd, W, P, MRB, MA,
                                          Minv, DL, strip_x, strip_Ddx)
        thrust[i] = abs(x[_dyn.IX_ACT]) + abs(x[_dyn.IX_ACT + 1]) + abs(x[_dyn.IX_ACT + 3])
        p_ned[i, 0], p_ned[i, 1], p_ned[i, 2] = x[_dyn.IX_P], x[_dyn.IX_P + 1], x[_dyn.IX_P + 2]
    return x, o, sat, thrust, p_ned
