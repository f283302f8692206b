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
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from airship_sitl.control.references import (
    HeadingSpeedAltitude,
    Idle,
    PositionTarget,
    Reference,
    VelocityTarget,
)
from airship_sitl.physics.params import AirshipModel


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
    tau_passive: tuple[float, float, float, float, float, float]  # N, N m (see module docstring)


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
        if isinstance(ref, HeadingSpeedAltitude):
            return ref.psi_rad, ref.r_ff_radps, _clip(ref.u_mps, self.u_min, self.u_max), ref.u_dot_ff_mps2, ref.h_up_m, ref.h_dot_ff_mps
        if isinstance(ref, VelocityTarget):
            vn, ve, vd = ref.v_ned_mps
            vh = math.hypot(vn, ve)
            if s.h_hold_m is None:
                s.h_hold_m = m.h_up_m
            hd = _clip(-vd, -self.climb_max, self.climb_max)
            s.h_hold_m += hd * dt
            if vh > 0.05 * self.u_max:
                psi_d = math.atan2(ve, vn)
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
            return psi_d, 0.0, _clip(vh * align, self.u_min, self.u_max), 0.0, s.h_hold_m, hd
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
                psi_d = ref.yaw_rad if ref.yaw_rad is not None else s.psi_hold_rad
                return psi_d, 0.0, 0.0, 0.0, -d, 0.0
            u_lim = self.u_max if ref.max_speed_mps is None else min(self.u_max, ref.max_speed_mps)
            bearing = math.atan2(de, dn)
            # cos^4: a target well off the nose is turned towards at near-zero speed (the stern
            # thruster pivots the hull) instead of being orbited at the minimum turn radius.
            align = max(0.0, math.cos(_ssa(m.psi_rad - bearing))) ** 4
            u_d = min(u_lim, self.stopping_speed(dist)) * align
            return bearing, 0.0, u_d, 0.0, -d, 0.0
        raise TypeError(f"unsupported reference {ref!r}")

    # -- loops and allocation -------------------------------------------------------------------

    def update(self, ref: Reference, m: Measured, dt: float) -> Allocation:
        """Thruster commands for one physics step of dt (s)."""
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
