"""Airship model files: the shipped ones load; bad or missing values name file and key."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from airship_common.config import ConfigError
from airship_sitl.physics.params import load_airship_model

from tests.conftest import AIRSHIPS


@pytest.mark.parametrize("fname", ["as800.yaml", "indoor_blimp.yaml"])
def test_shipped_models_load_with_their_documented_derived_values(fname) -> None:
    m = load_airship_model(AIRSHIPS / fname)
    assert m.W_n == pytest.approx(m.B_n)          # both ship neutral
    assert np.all(np.linalg.eigvalsh(m.M) > 0)


def test_as800_added_mass_matches_note(as800) -> None:
    """airship_model.md 4.1: M_A diag ~ [3.14, 36.19, 36.19, 0, 153.2, 153.2], m + A22 ~ 1.87 m."""
    assert np.diag(as800.M_A) == pytest.approx([3.14, 36.19, 36.19, 0.0, 153.2, 153.2], abs=0.1)
    assert (as800.M[1, 1]) / as800.m_kg == pytest.approx(1.87, abs=0.01)


def _write(tmp_path: Path, mutate) -> Path:
    data = yaml.safe_load((AIRSHIPS / "as800.yaml").read_text())
    mutate(data)
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


@pytest.mark.parametrize("mutate, key, words", [
    (lambda d: d["hull"].pop("length_m"), "hull.length_m", "Field required"),
    (lambda d: d["hull"].__setitem__("length_m", -3.0), "hull.length_m", "greater than 0"),
    (lambda d: d["mass"].__setitem__("r_g_m", [0.0, 0.73]), "mass.r_g_m", "at least 3"),
    (lambda d: d["aero"].__setitem__("linear_damping", [1, 2, 3, 4, 5, "x"]), "aero.linear_damping[5]", "number"),
    (lambda d: d["thrusters"]["side"].__setitem__("T_max_n", float("nan")), "thrusters.side.T_max_n", "finite"),
    (lambda d: d["aero"]["fins"].__setitem__("x_m", 2.0), "aero.fins.x_m", "less than 0"),
    (lambda d: d["control"].__setitem__("gains", {}), "control.gains", "Extra inputs"),
    (lambda d: d["hull"].__setitem__("diameter_m", 2.0), "hull", "exactly one of"),
])
def test_bad_values_name_file_and_key(tmp_path, mutate, key, words) -> None:
    p = _write(tmp_path, mutate)
    with pytest.raises(ConfigError) as e:
        load_airship_model(p)
    msg = str(e.value)
    assert f"{p}: {key}" in msg
    assert words in msg


def test_yaml_syntax_error_names_line(tmp_path) -> None:
    p = tmp_path / "broken.yaml"
    p.write_text("name: x\nhull:\n  length_m: [1, 2\n")
    with pytest.raises(ConfigError, match=r"broken.yaml: YAML syntax error: line \d+"):
        load_airship_model(p)


def test_missing_file_is_named(tmp_path) -> None:
    with pytest.raises(ConfigError, match="nope.yaml: cannot read"):
        load_airship_model(tmp_path / "nope.yaml")



