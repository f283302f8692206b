"""Scenario configuration of the environment, and the factory the airship process calls.

Every airship process of a swarm calls ``build_environment`` with the same WindConfig (same
seed): the WindField it gets is the same function of (p, t) in every process, and the body
disturbance is seeded per airship from (seed, airship_id).
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from airship_sitl.environment.dryden import INTENSITY_W20_MPS, DrydenWind
from airship_sitl.environment.paper_mode import NoDisturbance, PaperModeDisturbance
from airship_sitl.environment.protocols import BodyDisturbance, WindField
from airship_sitl.environment.shear import CalmAir, ShearWind


def _finite(**kw):
    return Field(allow_inf_nan=False, **kw)


class WindConfig(BaseModel):
    """The scenario's wind, in the units a person types in YAML.

    Mean wind: W20_mps (m/s at 20 ft = 6.096 m; the paper's "W6" with law "paper_eq14"),
    from_deg (direction the wind comes FROM, clockwise from north, deg), law ("mil":
    MIL-F-8785C in SI; "paper_eq14": the paper's printed eq. 14; default "paper_eq14" when
    turbulence is "paper", else "mil"), z0_category ("C" terminal phases / "other") or z0_m
    (roughness length, m), origin_agl_m (height of the scenario origin above ground, m).

    Turbulence: "none"; "dryden" (MIL-F-8785C low-altitude frozen field, seeded by `seed`);
    "paper" (calm air for the physics plus the paper's capped body force: white noise + the
    eq. 14 wind's force, each axis limited to tau_max/4). Dryden intensity: turbulence_W20_mps or
    intensity ("light" 15 kt, "moderate" 30 kt, "severe" 45 kt), default the mean W20_mps;
    sigma_mps (sigma_u, sigma_v, sigma_w) and length_scale_m (L_u, L_v, L_w) replace the height
    laws with constants.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    W20_mps: float = _finite(default=0.0, ge=0.0, le=100.0)
    from_deg: float = _finite(default=0.0, ge=-360.0, le=360.0)
    law: Literal["mil", "paper_eq14"] | None = None
    z0_category: Literal["C", "other"] = "C"
    z0_m: float | None = _finite(default=None, gt=0.0, lt=0.9144)
    origin_agl_m: float = _finite(default=0.0, ge=0.0)

    turbulence: Literal["none", "dryden", "paper"] = "none"
    seed: int = Field(default=0, ge=0)
    turbulence_W20_mps: float | None = _finite(default=None, ge=0.0, le=100.0)
    intensity: Literal["light", "moderate", "severe"] | None = None
    sigma_mps: tuple[float, float, float] | None = None
    length_scale_m: tuple[float, float, float] | None = None
    n_modes: int = Field(default=128, ge=8, le=4096, multiple_of=8)

    paper_noise_std_frac: tuple[float, float, float, float, float, float] = (
        0.5,
        0.5,
        0.5,
        0.0,
        0.0,
        0.0,
    )
    paper_noise_hold_s: float = _finite(default=0.05, gt=0.0)
    paper_wind_drag_Ns2pm2: tuple[float, float, float] = (0.2, 10.0, 10.0)

    @field_validator("sigma_mps", "paper_noise_std_frac", "paper_wind_drag_Ns2pm2")
    @classmethod
    def _non_negative(cls, v):
        if v is not None and not all(math.isfinite(x) and x >= 0.0 for x in v):
            raise ValueError(f"all values must be finite and >= 0, got {v}")
        return v

    @field_validator("length_scale_m")
    @classmethod
    def _positive(cls, v):
        if v is not None and not all(math.isfinite(x) and x > 0.0 for x in v):
            raise ValueError(f"all length scales must be finite and > 0 m, got {v}")
        return v

    @model_validator(mode="after")
    def _one_intensity(self) -> WindConfig:
        given = [
            n
            for n in ("turbulence_W20_mps", "intensity", "sigma_mps")
            if getattr(self, n) is not None
        ]
        if len(given) > 1:
            raise ValueError(
                f"give at most one of turbulence_W20_mps, intensity, sigma_mps (got {given})"
            )
        if self.z0_m is not None and self.shear_law == "paper_eq14" and self.z0_m >= 1.0:
            raise ValueError("z0_m must be < 1 m for law paper_eq14")
        return self

    @property
    def shear_law(self) -> Literal["mil", "paper_eq14"]:
        """The mean-wind law in force (explicit `law`, else the default of the turbulence mode)."""
        if self.law is not None:
            return self.law
        return "paper_eq14" if self.turbulence == "paper" else "mil"

    @property
    def dryden_W20_mps(self) -> float:
        """W20 (m/s) that sets the Dryden intensity."""
        if self.intensity is not None:
            return INTENSITY_W20_MPS[self.intensity]
        return self.W20_mps if self.turbulence_W20_mps is None else self.turbulence_W20_mps


def build_environment(
    cfg: WindConfig, airship_id: int, tau_max: np.ndarray
) -> tuple[WindField, BodyDisturbance]:
    """The wind field (shared by the swarm) and the body disturbance of airship `airship_id`.

    tau_max (6,): the airship's per-axis thruster reach (N, N m); paper mode caps at tau_max/4.
    turbulence "none": (ShearWind or CalmAir, NoDisturbance); "dryden": (DrydenWind,
    NoDisturbance); "paper": (CalmAir, PaperModeDisturbance), the wind acting only as the capped
    body force.
    """
    shear = ShearWind(
        cfg.W20_mps,
        cfg.from_deg,
        z0_m=cfg.z0_m,
        category=cfg.z0_category,
        law=cfg.shear_law,
        origin_agl_m=cfg.origin_agl_m,
    )
    if cfg.turbulence == "paper":
        dist = PaperModeDisturbance(
            cfg.seed,
            airship_id,
            tau_max,
            shear,
            noise_std_frac=cfg.paper_noise_std_frac,
            noise_hold_s=cfg.paper_noise_hold_s,
            wind_drag_Ns2pm2=cfg.paper_wind_drag_Ns2pm2,
        )
        return CalmAir(), dist
    if cfg.turbulence == "dryden":
        wind: WindField = DrydenWind(
            shear,
            cfg.seed,
            turbulence_W20_mps=cfg.dryden_W20_mps,
            sigma_mps=cfg.sigma_mps,
            length_scale_m=cfg.length_scale_m,
            n_modes=cfg.n_modes,
        )
        return wind, NoDisturbance()
    return (CalmAir() if cfg.W20_mps == 0.0 else shear), NoDisturbance()
