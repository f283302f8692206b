"""The airship's environment: mean wind shear, Dryden turbulence, the paper's body disturbance.

See docs/environment.md. The physics calls `WindField.wind_ned(p, t)` and
`BodyDisturbance.tau_body(t, R, v_rel, p)` once per physics step; `build_environment` makes both
from the scenario's WindConfig.
"""

from airship_sitl.environment.config import WindConfig, build_environment
from airship_sitl.environment.dryden import DrydenWind, dryden_correlation, dryden_parameters
from airship_sitl.environment.paper_mode import NoDisturbance, PaperModeDisturbance
from airship_sitl.environment.protocols import BodyDisturbance, WindField
from airship_sitl.environment.shear import CalmAir, ShearWind, shear_speed_mps

__all__ = [
    "BodyDisturbance",
    "CalmAir",
    "DrydenWind",
    "NoDisturbance",
    "PaperModeDisturbance",
    "ShearWind",
    "WindConfig",
    "WindField",
    "build_environment",
    "dryden_correlation",
    "dryden_parameters",
    "shear_speed_mps",
]
