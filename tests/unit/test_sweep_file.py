"""Sweep files (airship_swarm.sweep.spec) and the runs they expand to (airship_swarm.sweep.grid):
defaults, errors naming file, key and value, the grid, the wind at formation altitude through
the scenario's own shear law, and the scenario copy each run flies."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from airship_sitl.environment.config import WindConfig
from airship_sitl.environment.shear import ShearWind
from airship_swarm.scenario import load_scenario
from airship_swarm.sweep.command import plan_sweep
from airship_swarm.sweep.grid import expand_runs, formation_altitude_agl_m, speed_at, w20_for_speed, write_run_scenario
from airship_swarm.sweep.spec import SweepError, load_sweep

REPO = Path(__file__).resolve().parents[2]
FIG7 = REPO / "configs" / "scenarios" / "paper_fig7.yaml"
FIG8 = REPO / "configs" / "scenarios" / "paper_fig8.yaml"


def _write(tmp_path: Path, doc: dict, name: str = "s.yaml") -> Path:
    p = tmp_path / name
    p.write_text(yaml.safe_dump(doc))
    return p


def _doc(**over) -> dict:
    return {"scenario": str(FIG7), "seeds": [1, 2], "wind": {"speeds_mps": [0.75, 1.5], "from_deg": [0, 90, 180]},
            **over}


def test_defaults_name_calm_turbulence_and_no_time_limit(tmp_path) -> None:
    (tmp_path / "scenarios").mkdir()
    (tmp_path / "scenarios" / "fig7.yaml").write_text(FIG7.read_text())
    (tmp_path / "sweeps").mkdir()
    spec = load_sweep(_write(tmp_path / "sweeps", {"scenario": "../scenarios/fig7.yaml", "seeds": [4], "wind": {}},
                             "my_sweep.yaml"))
    assert spec.scenario == (tmp_path / "scenarios" / "fig7.yaml").resolve()   # relative to the sweep file
    assert spec.sweep_name == "my_sweep" and spec.name is None and spec.description == ""
    assert spec.wind.calm is True and spec.wind.turbulence == "dryden"
    assert spec.wind.speeds_mps == [] and spec.wind.from_deg == []
    assert spec.run_timeout_s is None
    assert load_sweep(_write(tmp_path, _doc(name="fig7_wind"))).sweep_name == "fig7_wind"


@pytest.mark.parametrize("change, key, value", [
    ({"seeds": [1, -3]}, "seeds[1]", "-3"),
    ({"seeds": [2, 2]}, "seeds[1]", "2"),
    ({"seeds": []}, "seeds", "at least 1 item"),
    ({"wind": {"speeds_mps": [1.0, 0.0], "from_deg": [0]}}, "wind.speeds_mps[1]", "0.0"),
    ({"wind": {"speeds_mps": [1.0], "from_deg": [0, 360]}}, "wind.from_deg[1]", "360"),
    ({"wind": {"speeds_mps": [1.0], "from_deg": [45, 45]}}, "wind.from_deg[1]", "45"),
    ({"wind": {"speeds_mps": [1.0]}}, "wind.from_deg", "speeds_mps and from_deg together"),
    ({"wind": {"calm": False}}, "wind", "no run"),
    ({"wind": {"speeds_mps": [1.0], "from_deg": [0], "turbulence": "paper"}}, "wind.turbulence", "'paper'"),
    ({"run_timeout_s": -5}, "run_timeout_s", "-5"),
    ({"scenario": "nowhere.yaml"}, "scenario", "nowhere.yaml"),
    ({"name": "a b"}, "name", "'a b'"),
    ({"sedes": [1]}, "sedes", "Extra inputs"),
])
def test_errors_name_the_file_the_key_and_the_value(tmp_path, change, key, value) -> None:
    path = _write(tmp_path, _doc(**change))
    with pytest.raises(SweepError) as err:
        load_sweep(path)
    line = next(ln for ln in str(err.value).splitlines() if f": {key}:" in ln)
    assert line.startswith(str(path)) and value in line, str(err.value)


def test_seeds_from_the_command_line_are_checked_as_the_files(tmp_path) -> None:
    spec = load_sweep(_write(tmp_path, _doc()))
    assert spec.with_seeds([7, 8]).seeds == [7, 8] and spec.with_seeds([7]).sweep_name == "s"
    with pytest.raises(SweepError, match=r"--seeds: seeds\[1\]: seed 7 given twice"):
        spec.with_seeds([7, 7])


def test_the_grid_is_calm_per_seed_then_every_speed_from_every_direction_per_seed(tmp_path) -> None:
    spec = load_sweep(_write(tmp_path, _doc()))
    sc = load_scenario(FIG7)
    runs = expand_runs(spec, sc)
    assert len(runs) == 2 + 2 * 3 * 2
    assert len({r.run_id for r in runs}) == len(runs)
    calm = [r for r in runs if r.calm]
    assert [(r.seed, r.speed_mps, r.W20_mps, r.turbulence) for r in calm] == [(1, 0.0, 0.0, "none"),
                                                                               (2, 0.0, 0.0, "none")]
    windy = [r for r in runs if not r.calm]
    assert {(r.speed_mps, r.from_deg, r.seed) for r in windy} == {
        (v, d, s) for v in (0.75, 1.5) for d in (0.0, 90.0, 180.0) for s in (1, 2)}
    assert all(r.turbulence == "dryden" for r in windy)
    assert windy[0].run_id == "v0.75-from000-s1" and calm[0].run_id == "calm-s1"
    no_calm = expand_runs(load_sweep(_write(tmp_path, _doc(wind={"speeds_mps": [1.0], "from_deg": [270],
                                                                  "calm": False, "turbulence": "none"}))), sc)
    assert [(r.run_id, r.turbulence) for r in no_calm] == [("v1-from270-s1", "none"), ("v1-from270-s2", "none")]


def test_formation_altitude_is_the_lead_rows_dh_plus_the_origins_height_above_ground(tmp_path) -> None:
    assert formation_altitude_agl_m(load_scenario(FIG7)) == 40.0
    assert formation_altitude_agl_m(load_scenario(FIG8)) == 30.0
    doc = yaml.safe_load(FIG8.read_text())
    doc["origin"]["agl_m"] = 12.5
    assert formation_altitude_agl_m(load_scenario(_write(tmp_path, doc, "high.yaml"))) == 42.5


@pytest.mark.parametrize("wind", [
    WindConfig(law="mil", z0_category="C"),
    WindConfig(law="mil", z0_category="other"),
    WindConfig(law="mil", z0_m=0.3),
    WindConfig(turbulence="paper"),            # the paper's printed eq. 14 (its default law)
])
@pytest.mark.parametrize("h_agl_m", [3.0, 30.0, 52.5, 400.0])  # 400 m: above both laws' clamp
def test_speed_at_formation_altitude_round_trips_through_the_shear_law(wind, h_agl_m) -> None:
    w20 = w20_for_speed(wind, 1.5, h_agl_m)
    sw = ShearWind(w20, 0.0, z0_m=wind.z0_m, category=wind.z0_category, law=wind.shear_law)
    assert sw.speed_mps(h_agl_m) == pytest.approx(1.5, rel=1e-12)
    assert speed_at(wind, w20, h_agl_m) == pytest.approx(1.5, rel=1e-12)


def test_a_runs_scenario_copy_flies_its_seed_and_the_wind_asked_at_formation_altitude(tmp_path) -> None:
    doc = yaml.safe_load(FIG8.read_text())
    doc["origin"]["agl_m"] = 12.5                 # shear height = 12.5 m + h_up
    src = _write(tmp_path, doc, "fig8_high.yaml")
    sc = load_scenario(src)
    spec = load_sweep(_write(tmp_path, {"scenario": str(src), "seeds": [11], "wind": {"speeds_mps": [1.5],
                                                                                      "from_deg": [135]}}))
    calm, run = expand_runs(spec, sc)
    copy = write_run_scenario(sc, run, tmp_path / "runs" / run.run_id / "scenario.yaml")
    assert copy.seed == 11 and copy.wind.seed == 11 and copy.name == f"{sc.name}-{run.run_id}"
    w = copy.wind
    assert (w.shear_law, w.z0_category, w.turbulence, w.from_deg) == ("mil", "C", "dryden", 135.0)
    # The Dryden intensity follows the run's own mean wind (the scenario's turbulence_W20_mps dropped).
    assert w.turbulence_W20_mps is None and w.dryden_W20_mps == w.W20_mps == run.W20_mps
    assert w.origin_agl_m == 12.5
    # The simulator's mean wind at the lead's formation altitude (h_up 30 m): 1.5 m/s, from 135 deg.
    field = ShearWind(w.W20_mps, w.from_deg, z0_m=w.z0_m, category=w.z0_category, law=w.shear_law,
                      origin_agl_m=w.origin_agl_m)
    v = field.wind_ned(np.array([0.0, 0.0, -30.0]), 0.0)
    assert np.linalg.norm(v) == pytest.approx(1.5, rel=1e-12)
    assert math.degrees(math.atan2(-v[1], -v[0])) % 360.0 == pytest.approx(135.0)
    assert [a.model for a in copy.airships] == [a.model for a in sc.airships]
    assert all(Path(m["model"]).is_absolute() for m in yaml.safe_load(
        (tmp_path / "runs" / run.run_id / "scenario.yaml").read_text())["airships"])
    calm_copy = write_run_scenario(sc, calm, tmp_path / "calm.yaml")
    assert (calm_copy.wind.W20_mps, calm_copy.wind.turbulence) == (0.0, "none")


def test_the_law_the_turbulence_mode_chose_is_kept_explicitly(tmp_path) -> None:
    doc = yaml.safe_load(FIG7.read_text())
    doc["wind"] = {"W20_mps": 1.0, "turbulence": "paper"}    # law unset: paper_eq14 by default
    src = _write(tmp_path, doc, "paper_mode.yaml")
    sc = load_scenario(src)
    spec = load_sweep(_write(tmp_path, {"scenario": str(src), "seeds": [1], "wind": {"speeds_mps": [1.0],
                                                                                     "from_deg": [0], "calm": False}}))
    (run,) = expand_runs(spec, sc)
    copy = write_run_scenario(sc, run, tmp_path / "copy.yaml")
    assert copy.wind.shear_law == "paper_eq14" and copy.wind.turbulence == "dryden"
    assert speed_at(copy.wind, copy.wind.W20_mps, 40.0) == pytest.approx(1.0, rel=1e-12)


def test_a_scenario_with_fixed_router_endpoints_is_refused_naming_the_key(tmp_path) -> None:
    doc = yaml.safe_load(FIG7.read_text())
    doc["bus"] = {"router_listen": ["tcp/127.0.0.1:7447"]}
    src = _write(tmp_path, doc, "fixed.yaml")
    sweep = _write(tmp_path, {"scenario": str(src), "seeds": [1], "wind": {}})
    with pytest.raises(SweepError, match=r"s\.yaml: scenario: .*fixed\.yaml: bus\.router_listen is set"):
        plan_sweep(load_sweep(sweep), tmp_path / "out")


def test_the_shipped_sweeps_fly_85_runs_of_their_paper_scenario() -> None:
    files = sorted((REPO / "configs" / "sweeps").glob("paper_*.yaml"))
    assert [f.stem for f in files] == ["paper_fig6", "paper_fig7", "paper_fig8"]
    for f in files:
        spec = load_sweep(f)
        sc = load_scenario(spec.scenario)
        assert sc.name == f.stem and spec.seeds == [1, 2, 3, 4, 5]
        runs = expand_runs(spec, sc)
        assert len(runs) == 85 and sum(r.calm for r in runs) == 5
        assert {r.speed_mps for r in runs} == {0.0, 0.75, 1.5}
        assert {r.from_deg for r in runs if not r.calm} == {45.0 * k for k in range(8)}


@pytest.mark.parametrize("argv, says", [
    (["nowhere.yaml"], "nowhere.yaml: cannot read file"),
    ([str(REPO / "configs" / "sweeps" / "paper_fig7.yaml"), "--jobs", "0"], "--jobs must be >= 1"),
    ([str(REPO / "configs" / "sweeps" / "paper_fig7.yaml"), "--seeds", "3", "3"], "--seeds: seeds[1]"),
    ([str(REPO / "configs" / "sweeps" / "paper_fig7.yaml"), "--jobs", "400", "--port-offset", "60000"],
     "--jobs 400 --port-offset 60000"),
])
def test_bad_arguments_exit_2_before_anything_flies(tmp_path, capsys, argv, says) -> None:
    from airship_swarm.cli import main

    assert main(["sweep", *argv, "--out", str(tmp_path / "out")]) == 2
    assert says in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("name, runs", [("v5_square", 51), ("line_zigzag", 27)])
def test_the_shipped_turning_sweeps_fly_their_scenarios_in_wind_from_everywhere(name, runs) -> None:
    spec = load_sweep(REPO / "configs" / "sweeps" / f"{name}.yaml")
    sc = load_scenario(spec.scenario)
    assert sc.name == name and spec.seeds == [1, 2, 3]
    planned = expand_runs(spec, sc)
    assert len(planned) == runs and sum(r.calm for r in planned) == 3
    assert {r.from_deg for r in planned if not r.calm} == {45.0 * k for k in range(8)}
