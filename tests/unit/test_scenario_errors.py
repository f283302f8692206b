"""Malformed scenarios are rejected with a message naming the file, the key path and the line."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import pytest
import yaml

from airship_swarm.scenario import ScenarioError, load_scenario

AS800 = Path(__file__).resolve().parents[2] / "configs" / "airships" / "as800.yaml"

VALID: dict[str, Any] = {
    "name": "t",
    "seed": 1,
    "origin": {"lat_deg": 41.45, "lon_deg": -8.29, "alt_m": 200.0},
    "airships": [
        {
            "id": 1,
            "model": "ship.yaml",
            "start": {"north_m": 0, "east_m": 0, "h_up_m": 30, "yaw_deg": 0},
        },
        {
            "id": 2,
            "model": "ship.yaml",
            "start": {"north_m": -30, "east_m": 0, "h_up_m": 30, "yaw_deg": 0},
        },
        {
            "id": 3,
            "model": "ship.yaml",
            "start": {"north_m": -60, "east_m": 0, "h_up_m": 30, "yaw_deg": 0},
        },
    ],
    "formations": [
        {
            "name": "column",
            "rows": [
                {"id": 1, "leader": 0, "l_d_m": 5, "dgamma_d_deg": 0, "dh_m": 30},
                {"id": 2, "leader": 1, "l_d_m": 30, "dgamma_d_deg": 0, "dh_m": 0},
                {"id": 3, "leader": 2, "l_d_m": 30, "dgamma_d_deg": 0, "dh_m": 0},
            ],
        },
        {
            "name": "v",
            "rows": [
                {"id": 1, "leader": 0, "l_d_m": 5, "dgamma_d_deg": 0, "dh_m": 30},
                {"id": 2, "leader": 1, "l_d_m": 30, "dgamma_d_deg": 45, "dh_m": 0},
                {"id": 3, "leader": 1, "l_d_m": 30, "dgamma_d_deg": -45, "dh_m": 0},
            ],
        },
    ],
    "mission": {
        "cruise_speed_mps": 2.5,
        "items": [
            {"waypoint": {"north_m": 200, "east_m": 0, "h_up_m": 30}},
            {"formation": "v"},
            {"waypoint": {"north_m": 400, "east_m": 0, "h_up_m": 30}},
        ],
    },
    "success": {
        "distance_error_max_pct": 5,
        "bearing_error_max_deg": 5,
        "settle_time_s": 60,
        "min_separation_m": 15,
        "lead_target_radius_m": 10,
        "max_sim_duration_s": 300,
    },
}


@pytest.fixture()
def models(tmp_path: Path) -> Path:
    d = tmp_path / "airships"
    d.mkdir()
    (d / "ship.yaml").write_text(AS800.read_text())
    return d


def _write(tmp_path: Path, doc: dict[str, Any]) -> Path:
    p = tmp_path / "scenario.yaml"
    p.write_text(yaml.safe_dump(doc, sort_keys=False))
    return p


def _rejects(path: Path, models: Path, *needles: str) -> ScenarioError:
    with pytest.raises(ScenarioError) as ei:
        load_scenario(path, airships_dir=models)
    msg = str(ei.value)
    assert msg.startswith(f"{path}: "), msg
    for n in needles:
        assert n in msg, f"{n!r} not in {msg!r}"
    return ei.value


def _mutated(tmp_path: Path, change) -> Path:
    doc = copy.deepcopy(VALID)
    change(doc)
    return _write(tmp_path, doc)


def test_valid_base_loads(tmp_path: Path, models: Path) -> None:
    s = load_scenario(_write(tmp_path, VALID), airships_dir=models)
    assert s.airship_ids == (1, 2, 3)
    assert [it.param1 for it in s.mission_plan().items if it.command == 31010] == [1.0]


def test_unknown_key_nested(tmp_path: Path, models: Path) -> None:
    p = _mutated(tmp_path, lambda d: d["airships"][1]["start"].update(pitch_deg=3))
    err = _rejects(p, models, "airships[1].start.pitch_deg", "Extra inputs are not permitted")
    assert err.issues[0].line is not None


def test_unknown_key_top_level(tmp_path: Path, models: Path) -> None:
    _rejects(_mutated(tmp_path, lambda d: d.update(speedup=3)), models, ": speedup: Extra inputs")


def test_wrong_type_names_key_value_and_line(tmp_path: Path, models: Path) -> None:
    p = _mutated(tmp_path, lambda d: d["airships"][1]["start"].update(yaw_deg="north"))
    err = _rejects(p, models, "airships[1].start.yaw_deg", "valid number", "'north'")
    line = p.read_text().splitlines()[err.issues[0].line - 1]
    assert "yaw_deg" in line


def test_missing_airship_model_file(tmp_path: Path, models: Path) -> None:
    p = _mutated(tmp_path, lambda d: d["airships"][2].update(model="zeppelin.yaml"))
    _rejects(p, models, "airships[2].model", "airship model file not found", "zeppelin.yaml")


def test_absolute_model_path_is_accepted(tmp_path: Path, models: Path) -> None:
    other = tmp_path / "elsewhere" / "blimp.yaml"
    other.parent.mkdir()
    other.write_text(AS800.read_text())
    p = _mutated(tmp_path, lambda d: d["airships"][0].update(model=str(other)))
    s = load_scenario(p, airships_dir=models)
    assert s.airships[0].model == other.resolve()
    assert s.airships[1].model == (models / "ship.yaml").resolve()


def test_broken_airship_model_file(tmp_path: Path, models: Path) -> None:
    (models / "broken.yaml").write_text(AS800.read_text().replace("length_m: 10.5", "length_m: -1"))
    p = _mutated(tmp_path, lambda d: d["airships"][1].update(model="broken.yaml"))
    _rejects(p, models, "airships[1].model: invalid airship model", "broken.yaml: hull.length_m")


def test_mission_speed_above_the_lead_models_limit(tmp_path: Path, models: Path) -> None:
    p = _mutated(tmp_path, lambda d: d["mission"]["items"].insert(1, {"speed_mps": 6.0}))
    _rejects(p, models, "mission.items[1].speed_mps", "above the lead's u_max_mps = 4")


def test_formation_leader_missing(tmp_path: Path, models: Path) -> None:
    p = _mutated(tmp_path, lambda d: d["formations"][1]["rows"][2].update(leader=7))
    _rejects(p, models, "formations[1].rows[2].leader", "leader 7 has no row")


def test_formation_cycle(tmp_path: Path, models: Path) -> None:
    def cycle(d):
        d["formations"][0]["rows"][1]["leader"] = 3

    _rejects(_mutated(tmp_path, cycle), models, "formations[0].rows", "never reaches the lead")


def test_formation_eq26_range(tmp_path: Path, models: Path) -> None:
    p = _mutated(tmp_path, lambda d: d["formations"][1]["rows"][1].update(dgamma_d_deg=120))
    _rejects(p, models, "formations[1].rows[1]", "75 deg")


def test_formation_without_row_for_an_airship(tmp_path: Path, models: Path) -> None:
    p = _mutated(tmp_path, lambda d: d["formations"][1]["rows"].pop())
    _rejects(p, models, "formations[1].rows", "no row for airship(s) [3]")


def test_formation_row_for_unknown_airship(tmp_path: Path, models: Path) -> None:
    def extra(d):
        d["formations"][0]["rows"].append(
            {"id": 9, "leader": 3, "l_d_m": 30, "dgamma_d_deg": 0, "dh_m": 0}
        )

    _rejects(
        _mutated(tmp_path, extra),
        models,
        "formations[0].rows[3].id",
        "airship 9 is not in airships",
    )


def test_formations_with_different_leads(tmp_path: Path, models: Path) -> None:
    def swap(d):
        d["formations"][1]["rows"] = [
            {"id": 2, "leader": 0, "l_d_m": 5, "dgamma_d_deg": 0, "dh_m": 30},
            {"id": 1, "leader": 2, "l_d_m": 30, "dgamma_d_deg": 0, "dh_m": 0},
            {"id": 3, "leader": 1, "l_d_m": 30, "dgamma_d_deg": 0, "dh_m": 0},
        ]

    _rejects(_mutated(tmp_path, swap), models, "formations: all formations must have the same lead")


def test_switch_to_unknown_formation(tmp_path: Path, models: Path) -> None:
    p = _mutated(tmp_path, lambda d: d["mission"]["items"][1].update(formation="wedge"))
    err = _rejects(
        p, models, "mission.items[1].formation", "unknown formation 'wedge'", "column, v"
    )
    assert "wedge" in p.read_text().splitlines()[err.issues[0].line - 1]


def test_switch_index_past_the_set(tmp_path: Path, models: Path) -> None:
    p = _mutated(tmp_path, lambda d: d["mission"]["items"].__setitem__(1, {"formation_index": 2}))
    _rejects(p, models, "mission.items[1].formation_index", "past the last formation")


def test_duplicate_airship_ids(tmp_path: Path, models: Path) -> None:
    p = _mutated(tmp_path, lambda d: d["airships"][2].update(id=2))
    _rejects(p, models, "airships[2].id", "duplicate airship id 2")


def test_airship_id_outside_mavlink_range(tmp_path: Path, models: Path) -> None:
    p = _mutated(tmp_path, lambda d: d["airships"][0].update(id=255))
    _rejects(p, models, "airships[0].id", "less than or equal to 254")


def test_duplicate_formation_names(tmp_path: Path, models: Path) -> None:
    p = _mutated(tmp_path, lambda d: d["formations"][1].update(name="column"))
    _rejects(p, models, "formations[1].name", "duplicate formation name 'column'")


def test_yaml_syntax_error_has_line(tmp_path: Path, models: Path) -> None:
    p = tmp_path / "broken.yaml"
    text = _write(tmp_path, VALID).read_text().replace("seed: 1", "seed: [1")
    p.write_text(text)
    err = _rejects(p, models, "YAML syntax error", "line ")
    assert err.issues[0].key == ""


def test_duplicate_yaml_key(tmp_path: Path, models: Path) -> None:
    p = tmp_path / "dup.yaml"
    p.write_text(_write(tmp_path, VALID).read_text() + "seed: 2\n")
    _rejects(p, models, "seed: duplicate key (first given on line 2)")


def test_missing_section(tmp_path: Path, models: Path) -> None:
    _rejects(_mutated(tmp_path, lambda d: d.pop("success")), models, ": success: Field required")


def test_start_too_close(tmp_path: Path, models: Path) -> None:
    p = _mutated(tmp_path, lambda d: d["airships"][1]["start"].update(north_m=-10))
    _rejects(p, models, "airships[1].start", "10.0 m from airships[0]", "min_separation_m")


def test_waypoint_inside_obstacle(tmp_path: Path, models: Path) -> None:
    p = _mutated(
        tmp_path, lambda d: d.update(obstacles=[{"north_m": 395, "east_m": 0, "radius_m": 20}])
    )
    _rejects(p, models, "mission.items[2].waypoint", "inside obstacles[0]")


def test_lockstep_rates(tmp_path: Path, models: Path) -> None:
    p = _mutated(
        tmp_path, lambda d: d.update(simulation={"physics_dt_s": 0.03, "formation_rate_hz": 10})
    )
    _rejects(p, models, "simulation.formation_rate_hz", "whole number of physics steps")


def test_speedup_max_or_positive(tmp_path: Path, models: Path) -> None:
    ok = _mutated(tmp_path, lambda d: d.update(simulation={"default_speedup": "max"}))
    assert load_scenario(ok, airships_dir=models).simulation.default_speedup == "max"
    bad = _mutated(tmp_path, lambda d: d.update(simulation={"default_speedup": -2}))
    _rejects(bad, models, "simulation.default_speedup")


def test_bus_endpoints(tmp_path: Path, models: Path) -> None:
    ok = _mutated(
        tmp_path,
        lambda d: d.update(
            bus={"router_listen": ["tcp/0.0.0.0:7447"], "router_connect": ["tcp/10.0.0.2:7447"]}
        ),
    )
    assert load_scenario(ok, airships_dir=models).bus.router_connect == ["tcp/10.0.0.2:7447"]
    bad = _mutated(tmp_path, lambda d: d.update(bus={"router_connect": ["10.0.0.2:7447"]}))
    _rejects(bad, models, "bus.router_connect", "not a Zenoh endpoint")


def test_wind_is_the_environments_windconfig(tmp_path: Path, models: Path) -> None:
    p = _mutated(tmp_path, lambda d: d.update(wind={"W20_mps": 1.5, "turbulence": "dryden"}))
    s = load_scenario(p, airships_dir=models)
    assert (s.wind.W20_mps, s.wind.turbulence, s.wind.seed) == (1.5, "dryden", 1)
    bad = _mutated(tmp_path, lambda d: d.update(wind={"W20_mps": 1.5, "turbulence": "gusty"}))
    _rejects(bad, models, "wind.turbulence", "'none', 'dryden' or 'paper'")
    seeded = _mutated(tmp_path, lambda d: d.update(wind={"seed": 4}))
    _rejects(seeded, models, "wind.seed: set seed instead")


def test_unknown_initial_formation(tmp_path: Path, models: Path) -> None:
    p = _mutated(tmp_path, lambda d: d.update(initial_formation="line"))
    _rejects(p, models, "initial_formation", "unknown formation 'line'")


def test_several_problems_reported_together(tmp_path: Path, models: Path) -> None:
    def two(d):
        d["airships"][0]["start"]["yaw_deg"] = "x"
        d["success"]["min_separation_m"] = -1

    err = _rejects(
        _mutated(tmp_path, two), models, "airships[0].start.yaw_deg", "success.min_separation_m"
    )
    assert len(err.issues) == 2


def _hosts(*hosts: dict) -> dict:
    return {"hosts": list(hosts)}


BASE = {"name": "base", "airships": [1], "router_listen": ["tcp/0.0.0.0:7447"]}
FIELD = {"name": "field", "airships": [2, 3], "router_connect": ["tcp/10.0.0.1:7447"],
         "mavlink_to": "10.0.0.1"}


def test_bus_hosts_split_the_swarm_with_one_clock(tmp_path: Path, models: Path) -> None:
    s = load_scenario(_mutated(tmp_path, lambda d: d.update(bus=_hosts(BASE, FIELD))), airships_dir=models)
    assert s.host_names == ("base", "field")
    base, field = s.host_part("base"), s.host_part("field")
    assert (base.airship_ids, base.runs_clock, base.router_listen) == ((1,), True, ("tcp/0.0.0.0:7447",))
    assert (field.airship_ids, field.runs_clock, field.mavlink_to) == ((2, 3), False, "10.0.0.1")
    assert s.host_part(None).whole and s.host_part(None).airship_ids == (1, 2, 3)
    marked = load_scenario(_mutated(tmp_path, lambda d: d.update(bus=_hosts(BASE, {**FIELD, "clock": True}))),
                           airships_dir=models)
    assert (marked.host_part("base").runs_clock, marked.host_part("field").runs_clock) == (False, True)
    declined = load_scenario(_mutated(tmp_path, lambda d: d.update(bus=_hosts({**BASE, "clock": False}, FIELD))),
                             airships_dir=models)
    assert declined.clock_host == "field"
    with pytest.raises(KeyError, match="no host 'sea' in bus.hosts \\(hosts: base, field\\)"):
        s.host_part("sea")


@pytest.mark.parametrize("bus, needles", [
    (_hosts(BASE, {**FIELD, "airships": [2]}), ("bus.hosts", "no host runs airship(s) [3]")),
    (_hosts(BASE, {**FIELD, "airships": [2, 3, 1]}), ("bus.hosts[1].airships[2]", "also on hosts[0]")),
    (_hosts(BASE, {**FIELD, "airships": [2, 3, 7]}), ("bus.hosts[1].airships[2]", "airship 7 is not in airships")),
    (_hosts(BASE, {**FIELD, "name": "base"}), ("bus", "hosts[1].name: duplicate host name 'base'")),
    (_hosts({**BASE, "clock": True}, {**FIELD, "clock": True}), ("bus", "exactly one host runs the clock")),
    (_hosts({**BASE, "clock": False}, {**FIELD, "clock": False}), ("bus", "clock: false on every host")),
    (_hosts(BASE, {**FIELD, "mavlink_to": "gcs.local"}), ("bus.hosts[1].mavlink_to", "not an IP address")),
    (_hosts(BASE, {**FIELD, "router_connect": ["10.0.0.1:7447"]}), ("bus.hosts[1].router_connect", "not a Zenoh endpoint")),
    ({**_hosts(BASE, FIELD), "router_listen": ["tcp/0.0.0.0:7447"]}, ("bus", "give each host's endpoints in its entry")),
    ({**_hosts(BASE, FIELD), "formation_links": "direct"}, ("bus", "direct links are loopback peers")),
])
def test_bad_bus_hosts_name_the_key(tmp_path: Path, models: Path, bus: dict, needles: tuple[str, ...]) -> None:
    _rejects(_mutated(tmp_path, lambda d: d.update(bus=bus)), models, *needles)
