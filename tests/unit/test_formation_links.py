"""`bus.formation_links`: whether the launcher makes the formation modules Zenoh peers of each
other (``--peers N-1``) or clients of its router, and the error a bad value gives."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

import airship_swarm.scenario as scenario_mod
from airship_swarm.launcher import Swarm, SwarmOptions
from airship_swarm.scenario import ScenarioError, load_scenario

FIG7 = Path(__file__).resolve().parents[2] / "configs" / "scenarios" / "paper_fig7.yaml"


def _with_bus(tmp_path: Path, bus: dict) -> Path:
    d = yaml.safe_load(FIG7.read_text())
    d["bus"] = bus
    p = tmp_path / "sc.yaml"
    p.write_text(yaml.safe_dump(d))
    return p


def _module_argv(sc, tmp_path: Path) -> list[str]:
    sw = Swarm(sc, SwarmOptions(run_dir=tmp_path))
    return sw._autopilot_argv(sc.airships[0])


def _peers_arg(argv: list[str]) -> int | None:
    return int(argv[argv.index("--peers") + 1]) if "--peers" in argv else None


def test_a_small_swarm_links_its_modules_directly_by_default(tmp_path) -> None:
    sc = load_scenario(FIG7)
    assert sc.formation_links_direct
    assert _peers_arg(_module_argv(sc, tmp_path)) == len(sc.airships) - 1 == 2


def test_router_links_are_kept_on_request_and_beyond_the_mesh_size(tmp_path, monkeypatch) -> None:
    sc = load_scenario(_with_bus(tmp_path, {"formation_links": "router"}))
    assert not sc.formation_links_direct and _peers_arg(_module_argv(sc, tmp_path)) is None
    monkeypatch.setattr(scenario_mod, "MESH_MAX_AIRSHIPS", 2)
    big = load_scenario(FIG7)
    assert not big.formation_links_direct and _peers_arg(_module_argv(big, tmp_path)) is None
    forced = load_scenario(_with_bus(tmp_path, {"formation_links": "direct"}))
    assert forced.formation_links_direct and _peers_arg(_module_argv(forced, tmp_path)) == 2


def test_a_bad_formation_links_value_names_the_file_and_the_key(tmp_path) -> None:
    p = _with_bus(tmp_path, {"formation_links": "mesh"})
    with pytest.raises(ScenarioError) as e:
        load_scenario(p)
    assert str(p) in str(e.value) and "bus.formation_links" in str(e.value)
