"""The Zenoh lease as a scenario setting: `bus.lease_ms` validated with file and key in the error,
handed by the launcher to its router and (AIRSHIP_ZENOH_LEASE_MS) to every child, whose sessions
take it as their default."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from airship_common.zenoh_config import LEASE_ENV, client_config, default_lease_ms, router_config
from airship_swarm.launcher import Swarm, SwarmOptions
from airship_swarm.scenario import ScenarioError, load_scenario

FIG7 = Path(__file__).resolve().parents[2] / "configs" / "scenarios" / "paper_fig7.yaml"


def _with_bus(tmp_path: Path, bus) -> Path:
    d = yaml.safe_load(FIG7.read_text())
    if bus is not None:
        d["bus"] = bus
    p = tmp_path / "sc.yaml"
    p.write_text(yaml.safe_dump(d))
    return p


def test_scenario_lease_defaults_to_2000_ms_and_takes_the_bus_key(tmp_path) -> None:
    assert load_scenario(FIG7).lease_ms == 2000
    assert load_scenario(_with_bus(tmp_path, {"lease_ms": 20000})).lease_ms == 20000


@pytest.mark.parametrize("bad", [50, 120_000, "long"])
def test_a_bad_lease_names_the_file_and_the_key(tmp_path, bad) -> None:
    p = _with_bus(tmp_path, {"lease_ms": bad})
    with pytest.raises(ScenarioError) as e:
        load_scenario(p)
    assert str(p) in str(e.value) and "bus.lease_ms" in str(e.value)


def test_sessions_take_the_lease_from_the_environment(monkeypatch) -> None:
    monkeypatch.delenv(LEASE_ENV, raising=False)
    assert default_lease_ms() == 2000
    monkeypatch.setenv(LEASE_ENV, "15000")
    assert client_config("tcp/127.0.0.1:7447").get_json("transport/link/tx/lease") == "15000"
    assert router_config("tcp/127.0.0.1:7447").get_json("transport/link/tx/lease") == "15000"
    assert router_config("tcp/127.0.0.1:7447", lease_ms=3000).get_json("transport/link/tx/lease") == "3000"
    monkeypatch.setenv(LEASE_ENV, "10")
    with pytest.raises(ValueError, match=LEASE_ENV):
        client_config("tcp/127.0.0.1:7447")


def test_the_launcher_hands_the_scenario_lease_to_its_children(tmp_path) -> None:
    sc = load_scenario(_with_bus(tmp_path, {"lease_ms": 25000}))
    env = Swarm(sc, SwarmOptions(run_dir=tmp_path)).child_env()
    assert env[LEASE_ENV] == "25000" and env["MAVLINK20"] == "1"
    assert Swarm(load_scenario(FIG7), SwarmOptions(run_dir=tmp_path)).child_env()[LEASE_ENV] == "2000"
