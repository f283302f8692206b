"""Airship model files (configs/airships/*.yaml) and the derived matrices of the 6-DOF model.

`load_airship_model(path)` reads a model file once, validates it (errors name file and key) and
derives M_RB, M_A (Lamb), M, its inverse, the linear damping, the hull strips and the packed
parameter vector that the compiled dynamics use.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Optional

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from airship_common.config import ConfigError, load_yaml_model
from airship_sitl.physics import dynamics as dyn
from airship_sitl.physics.added_mass import added_mass_matrix
from airship_sitl.physics.gnc import Smtrx

Pos = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
NonNeg = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]
Finite = Annotated[float, Field(allow_inf_nan=False)]
Vec3 = Annotated[list[Finite], Field(min_length=3, max_length=3)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class HullCfg(_Strict):
    length_m: Pos
    volume_m3: Optional[Pos] = None
    diameter_m: Optional[Pos] = None

    @model_validator(mode="after")
    def _one_of(self) -> "HullCfg":
        if (self.volume_m3 is None) == (self.diameter_m is None):
            raise ValueError("give exactly one of volume_m3 or diameter_m")
        if self.D_m >= self.length_m:
            raise ValueError(f"hull must be prolate: diameter {self.D_m:.3f} m >= length {self.length_m} m")
        return self

    @property
    def D_m(self) -> float:
        """Equivalent prolate-ellipsoid diameter, D = sqrt(6 V / (pi L)) when V is given."""
        if self.diameter_m is not None:
            return self.diameter_m
        assert self.volume_m3 is not None
        return math.sqrt(6.0 * self.volume_m3 / (math.pi * self.length_m))

    @property
    def V_m3(self) -> float:
        return math.pi / 6.0 * self.length_m * self.D_m**2


class AtmosphereCfg(_Strict):
    rho_kgm3: Pos = 1.225
    g_mps2: Pos = 9.80665


class InertiaCfg(_Strict):
    Ix: Pos
    Iy: Pos
    Iz: Pos
    Ixz: Finite = 0.0


class MassCfg(_Strict):
    heaviness: Annotated[float, Field(ge=-0.2, le=0.2)] = 0.0  # W = (1 + heaviness) B
    r_g_m: Vec3                                                # CG w.r.t. CB, body FRD, m
    inertia_cb_kgm2: InertiaCfg                                 # about the CB (body origin)


class FinsCfg(_Strict):
    area_each_m2: Pos
    C_La_per_rad: Pos
    x_m: Annotated[float, Field(lt=0.0)]
    alpha_stall_deg: Annotated[float, Field(gt=0.0, lt=60.0)] = 20.0


class AeroCfg(_Strict):
    C_DV: Pos                   # axial drag coefficient on V^(2/3)
    C_dc: Pos                   # hull cross-flow drag coefficient
    strips: Annotated[int, Field(ge=4, le=400)] = 40
    fins: FinsCfg
    linear_damping: Annotated[list[NonNeg], Field(min_length=6, max_length=6)]  # D_L diag
    munk_terms: bool = True


class SideThrustersCfg(_Strict):
    x_m: Finite
    y_m: Pos                    # lateral arm, port at -y, starboard at +y
    z_m: Finite
    T_max_n: Pos
    T_min_n: NonNeg = 0.0
    mu_min_deg: Annotated[float, Field(ge=-180.0, le=180.0)]
    mu_max_deg: Annotated[float, Field(ge=-180.0, le=180.0)]
    tau_T_s: Pos
    tau_mu_s: Pos = 0.2
    mu_rate_deg_s: Pos

    @model_validator(mode="after")
    def _ranges(self) -> "SideThrustersCfg":
        if self.mu_min_deg >= self.mu_max_deg:
            raise ValueError("mu_min_deg must be below mu_max_deg")
        if self.T_min_n >= self.T_max_n:
            raise ValueError("T_min_n must be below T_max_n")
        return self


class SternThrusterCfg(_Strict):
    x_m: Annotated[float, Field(lt=0.0)]
    z_m: Finite = 0.0
    T_max_n: Pos
    tau_T_s: Pos


class ThrustersCfg(_Strict):
    side: SideThrustersCfg
    stern: SternThrusterCfg


class BandwidthCfg(_Strict):
    speed_radps: Pos
    heading_radps: Pos
    altitude_radps: Pos


class ControlLimitsCfg(_Strict):
    u_max_mps: Pos
    u_min_mps: Finite = 0.0
    climb_max_mps: Pos
    yaw_rate_max_deg_s: Pos
    accept_radius_m: Pos = 5.0


class ControlCfg(_Strict):
    bandwidth: BandwidthCfg
    zeta: Pos = 1.0
    integral_ratio: Annotated[float, Field(ge=0.0, le=1.0)] = 0.1   # Ki = ratio * wn * Kp
    yaw_reserve: Annotated[float, Field(ge=0.0, le=0.9)] = 0.3      # of T_max kept for yaw
    limits: ControlLimitsCfg


class AirshipModelCfg(_Strict):
    name: str
    description: str = ""
    hull: HullCfg
    atmosphere: AtmosphereCfg = AtmosphereCfg()
    mass: MassCfg
    aero: AeroCfg
    thrusters: ThrustersCfg
    control: ControlCfg


@dataclass(frozen=True)
class AirshipModel:
    """Derived model of one airship type: matrices in Fossen's symbols plus the config it came from."""

    cfg: AirshipModelCfg
    source: str
    m_kg: float
    W_n: float
    B_n: float
    r_g_m: np.ndarray
    M_RB: np.ndarray
    M_A: np.ndarray
    M: np.ndarray
    Minv: np.ndarray
    D_L: np.ndarray
    strip_x_m: np.ndarray
    strip_Ddx_m2: np.ndarray
    P: np.ndarray

    @property
    def tau_max(self) -> np.ndarray:
        """Per-axis reach of the thrusters (N, N m): what the paper's disturbance cap refers to."""
        s, st = self.cfg.thrusters.side, self.cfg.thrusters.stern
        T2 = 2.0 * s.T_max_n
        return np.array([
            T2, st.T_max_n, T2,
            s.y_m * s.T_max_n + abs(st.z_m) * st.T_max_n,
            T2 * math.hypot(s.z_m, s.x_m),
            s.y_m * s.T_max_n + abs(st.x_m) * st.T_max_n,
        ])

    @property
    def period_roll_s(self) -> float:
        """Small-angle roll pendulum period 2 pi sqrt(M44 / (W z_G)) (airship_model.md 2.6)."""
        return 2.0 * math.pi * math.sqrt(self.M[3, 3] / (self.W_n * self.r_g_m[2]))

    @property
    def period_pitch_s(self) -> float:
        """Small-angle pitch pendulum period 2 pi sqrt(M55 / (W z_G))."""
        return 2.0 * math.pi * math.sqrt(self.M[4, 4] / (self.W_n * self.r_g_m[2]))


def build_model(cfg: AirshipModelCfg, source: str = "<memory>") -> AirshipModel:
    """Derive the model matrices from a validated configuration."""
    rho, g = cfg.atmosphere.rho_kgm3, cfg.atmosphere.g_mps2
    L, D = cfg.hull.length_m, cfg.hull.D_m
    V = cfg.hull.V_m3
    B = rho * g * V
    W = (1.0 + cfg.mass.heaviness) * B
    m = W / g
    r_g = np.array(cfg.mass.r_g_m, dtype=float)
    I = cfg.mass.inertia_cb_kgm2
    I_b = np.array([[I.Ix, 0.0, -I.Ixz], [0.0, I.Iy, 0.0], [-I.Ixz, 0.0, I.Iz]])
    M_RB = np.zeros((6, 6))
    M_RB[:3, :3] = m * np.eye(3)
    M_RB[:3, 3:] = -m * Smtrx(r_g)
    M_RB[3:, :3] = m * Smtrx(r_g)
    M_RB[3:, 3:] = I_b
    M_A = added_mass_matrix(L, D, rho)
    M = M_RB + M_A
    if np.any(np.linalg.eigvalsh(M) <= 0.0):
        raise ConfigError(f"{source}: mass.inertia_cb_kgm2: mass matrix is not positive definite")
    Minv = np.linalg.inv(M)
    n = cfg.aero.strips
    edges = np.linspace(-L / 2.0, L / 2.0, n + 1)
    x_mid = 0.5 * (edges[:-1] + edges[1:])
    dx = edges[1] - edges[0]
    Ddx = D * np.sqrt(np.clip(1.0 - (2.0 * x_mid / L) ** 2, 0.0, None)) * dx
    fins = cfg.aero.fins
    s, st = cfg.thrusters.side, cfg.thrusters.stern
    P = np.zeros(dyn.NP)
    P[dyn.P_W], P[dyn.P_B], P[dyn.P_RHO] = W, B, rho
    P[dyn.P_XUU] = 0.5 * rho * V ** (2.0 / 3.0) * cfg.aero.C_DV
    P[dyn.P_CDC] = cfg.aero.C_dc
    # Four fins in X: projected area per plane sum S_f cos^2 45deg = 2 S_f.
    P[dyn.P_FINQ] = 0.5 * rho * 2.0 * fins.area_each_m2 * fins.C_La_per_rad
    P[dyn.P_XF] = fins.x_m
    P[dyn.P_TANSTALL] = math.tan(math.radians(fins.alpha_stall_deg))
    P[dyn.P_MUNK] = 1.0 if cfg.aero.munk_terms else 0.0
    P[dyn.P_THR_X], P[dyn.P_THR_Y], P[dyn.P_THR_Z] = s.x_m, s.y_m, s.z_m
    P[dyn.P_STERN_X], P[dyn.P_STERN_Z] = st.x_m, st.z_m
    P[dyn.P_TMIN], P[dyn.P_TMAX] = s.T_min_n, s.T_max_n
    P[dyn.P_MUMIN], P[dyn.P_MUMAX] = math.radians(s.mu_min_deg), math.radians(s.mu_max_deg)
    P[dyn.P_TAUT], P[dyn.P_MURATE] = s.tau_T_s, math.radians(s.mu_rate_deg_s)
    P[dyn.P_TAUMU], P[dyn.P_TSMAX], P[dyn.P_TAUTS] = s.tau_mu_s, st.T_max_n, st.tau_T_s
    P[dyn.P_XG], P[dyn.P_YG], P[dyn.P_ZG] = r_g
    for arr in (r_g, M_RB, M_A, M, Minv, P):
        arr.setflags(write=False)
    D_L = np.array(cfg.aero.linear_damping, dtype=float)
    for arr in (D_L, x_mid, Ddx):
        arr.setflags(write=False)
    return AirshipModel(cfg=cfg, source=source, m_kg=m, W_n=W, B_n=B, r_g_m=r_g, M_RB=M_RB,
                        M_A=M_A, M=M, Minv=Minv, D_L=D_L, strip_x_m=x_mid, strip_Ddx_m2=Ddx, P=P)


def load_airship_model(path: str | Path) -> AirshipModel:
    """Read an airship model file (configs/airships/*.yaml) into a derived AirshipModel."""
    cfg = load_yaml_model(path, AirshipModelCfg)
    return build_model(cfg, str(path))

