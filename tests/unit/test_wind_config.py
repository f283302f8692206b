"""WindConfig (scenario YAML section) and build_environment: what each mode gives the physics."""

import numpy as np
import pytest
import yaml
from pydantic import ValidationError

from airship_sitl.environment import (
    BodyDisturbance,
    CalmAir,
    DrydenWind,
    NoDisturbance,
    PaperModeDisturbance,
    ShearWind,
    WindConfig,
    WindField,
    build_environment,
)

TAU_MAX = np.array([60.0, 5.0, 60.0, 30.0, 113.2, 55.0])
P = np.array([10.0, -20.0, -50.0])


def test_yaml_section_as_a_person_types_it() -> None:
    text = """
W20_mps: 5
from_deg: 270        # from the west
origin_agl_m: 10
turbulence: dryden
intensity: light
seed: 1234
"""
    cfg = WindConfig.model_validate(yaml.safe_load(text))
    wind, dist = build_environment(cfg, 3, TAU_MAX)
    assert isinstance(wind, DrydenWind) and isinstance(dist, NoDisturbance)
    assert isinstance(wind, WindField) and isinstance(dist, BodyDisturbance)
    # Light turbulence: sigma_w = 0.1 * 15 kt.
    assert wind.sigmas_mps(60.0)[2] == pytest.approx(0.1 * 15 * 0.514444)
    # Mean wind from the west at h = 10 + 50 m: toward east.
    mean = wind.shear.wind_ned(P, 0.0)
    assert mean[1] == pytest.approx(ShearWind(5.0, 0.0).speed_mps(60.0)) and abs(mean[0]) < 1e-12


def test_unknown_or_bad_keys_are_named_in_the_error() -> None:
    with pytest.raises(ValidationError, match="turbulance"):
        WindConfig.model_validate({"W20_mps": 5, "turbulance": "dryden"})
    with pytest.raises(ValidationError, match="W20_mps"):
        WindConfig(W20_mps=-1)
    with pytest.raises(ValidationError, match="turbulence"):
        WindConfig(turbulence="karman")
    with pytest.raises(ValidationError, match="sigma_mps"):
        WindConfig(turbulence="dryden", sigma_mps=(1.0, -1.0, 0.5))
    with pytest.raises(ValidationError, match="at most one"):
        WindConfig(turbulence="dryden", intensity="light", sigma_mps=(1.0, 1.0, 0.5))
    with pytest.raises(ValidationError, match="n_modes"):
        WindConfig(n_modes=100)


def test_modes_give_the_right_parts() -> None:
    wind, dist = build_environment(WindConfig(), 1, TAU_MAX)
    assert isinstance(wind, CalmAir) and isinstance(dist, NoDisturbance)
    wind, dist = build_environment(WindConfig(W20_mps=4.0, z0_category="other"), 1, TAU_MAX)
    assert isinstance(wind, ShearWind) and wind.z0_m == pytest.approx(0.6096)
    assert np.linalg.norm(wind.wind_ned(np.array([0, 0, -6.096]), 0.0)) == pytest.approx(4.0)
    # Paper mode: the physics sees calm air; the wind acts as the capped eq. (14) body force.
    cfg = WindConfig(W20_mps=5.0, turbulence="paper", seed=9)
    assert cfg.shear_law == "paper_eq14"
    wind, dist = build_environment(cfg, 2, TAU_MAX)
    assert isinstance(wind, CalmAir) and isinstance(dist, PaperModeDisturbance)
    assert dist.wind.law == "paper_eq14" and dist.wind.z0_m == pytest.approx(0.0045)
    assert np.all(np.abs(dist.tau_body(1.0, np.eye(3), np.zeros(3), P)) <= TAU_MAX / 4)
    # An explicit law wins over the paper-mode default.
    assert WindConfig(turbulence="paper", law="mil").shear_law == "mil"


def test_every_process_gets_the_same_field_but_its_own_noise() -> None:
    cfg = WindConfig(W20_mps=6.0, from_deg=45.0, turbulence="dryden", seed=77)
    w1, _ = build_environment(cfg, 1, TAU_MAX)
    w2, _ = build_environment(cfg, 2, TAU_MAX)
    assert np.array_equal(w1.wind_ned(P, 12.5), w2.wind_ned(P, 12.5))
    paper = WindConfig(W20_mps=6.0, turbulence="paper", seed=77)
    _, d1 = build_environment(paper, 1, TAU_MAX)
    _, d2 = build_environment(paper, 2, TAU_MAX)
    assert not np.array_equal(d1.noise(3.0), d2.noise(3.0))


def test_sigma_and_length_overrides_reach_the_field() -> None:
    cfg = WindConfig(
        turbulence="dryden", sigma_mps=(0.2, 0.1, 0.05), length_scale_m=(8.0, 8.0, 4.0)
    )
    wind, _ = build_environment(cfg, 1, TAU_MAX)
    assert np.allclose(wind.sigmas_mps(30.0), [0.2, 0.1, 0.05])
    assert np.allclose(wind.length_scales_m(30.0), [8.0, 8.0, 4.0])
    rng = np.random.default_rng(1)
    g = wind.wind_ned_many(rng.uniform(-2000, 2000, (20000, 3)), np.zeros(20000))
    assert g.std(axis=0) == pytest.approx([0.2, 0.1, 0.05], rel=0.08)
