"""Mission files that cannot be used are rejected with a message naming the file, the line or
item, and the field."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from ground_station.mission_files import (
    ConfigFileError,
    GeoPoint,
    Mission,
    MissionItem,
    read_mission,
    read_plan,
    read_wpl,
    read_yaml_mission,
    write_plan,
)

HOME = "0\t1\t0\t16\t0\t0\t0\t0\t41.4525\t-8.291\t200\t1"


def _wpl(tmp_path: Path, *lines: str, header: str = "QGC WPL 110") -> Path:
    p = tmp_path / "bad.txt"
    p.write_text("\n".join((header,) + lines) + "\n")
    return p


def _fails(reader, path: Path, *needles: str) -> ConfigFileError:
    with pytest.raises(ConfigFileError) as ei:
        reader(path)
    msg = str(ei.value)
    assert msg.startswith(str(path) + ": "), msg
    for n in needles:
        assert n in msg, f"{n!r} not in {msg!r}"
    return ei.value


# --- WPL -----------------------------------------------------------------------------------------


def test_wpl_wrong_header(tmp_path: Path) -> None:
    _fails(read_wpl, _wpl(tmp_path, HOME, header="QGC WPL 100"), "QGC WPL 110", "(line 1)")


def test_wpl_bad_integer_names_line_and_field(tmp_path: Path) -> None:
    p = _wpl(tmp_path, HOME, "1\t0\t0\tsixteen\t0\t10\t0\t0\t41.46\t-8.29\t240\t1")
    _fails(read_wpl, p, "field command", "'sixteen'", "(line 3)")


def test_wpl_bad_number_names_line_and_field(tmp_path: Path) -> None:
    p = _wpl(
        tmp_path, HOME, "# a comment line is skipped", "1\t0\t0\t16\t0\t10\t0\t0\t41.46\tW8\t240\t1"
    )
    _fails(read_wpl, p, "field y/longitude", "'W8'", "(line 4)")


def test_wpl_wrong_column_count(tmp_path: Path) -> None:
    _fails(
        read_wpl,
        _wpl(tmp_path, HOME, "1\t0\t0\t16\t0\t10\t0\t0\t41.46\t-8.29\t240"),
        "expected 12 columns",
        "got 11",
        "(line 3)",
    )


def test_wpl_sequence_gap(tmp_path: Path) -> None:
    _fails(
        read_wpl,
        _wpl(tmp_path, HOME, "2\t0\t0\t16\t0\t10\t0\t0\t41.46\t-8.29\t240\t1"),
        "field seq",
        "expected 1",
        "(line 3)",
    )


def test_wpl_home_must_be_a_global_waypoint(tmp_path: Path) -> None:
    _fails(read_wpl, _wpl(tmp_path, "0\t1\t2\t31010\t1\t0\t0\t0\t0\t0\t0\t1"), "home", "(line 2)")


def test_wpl_latitude_out_of_range(tmp_path: Path) -> None:
    _fails(
        read_wpl,
        _wpl(tmp_path, HOME, "1\t0\t0\t16\t0\t10\t0\t0\t241.46\t-8.29\t240\t1"),
        "field x/latitude",
        "outside +-90 deg",
        "(line 3)",
    )


def test_wpl_unsupported_frame(tmp_path: Path) -> None:
    _fails(
        read_wpl,
        _wpl(tmp_path, HOME, "1\t0\t99\t16\t0\t10\t0\t0\t41.46\t-8.29\t240\t1"),
        "frame 99 is not supported",
        "(line 3)",
    )


# --- .plan ---------------------------------------------------------------------------------------


def _plan(tmp_path: Path, mutate) -> Path:
    p = tmp_path / "m.plan"
    write_plan(
        p,
        Mission(
            home=GeoPoint(lat_deg=41.45, lon_deg=-8.29, alt_m=200.0),
            items=(
                MissionItem.waypoint(41.46, -8.29, 240.0, 10.0),
                MissionItem.formation_switch(2),
            ),
        ),
    )
    doc = json.loads(p.read_text())
    mutate(doc)
    p.write_text(json.dumps(doc))
    return p


def test_plan_complex_item_is_rejected(tmp_path: Path) -> None:
    def add_survey(doc):
        doc["mission"]["items"].append(
            {"type": "ComplexItem", "complexItemType": "survey", "version": 5, "polygon": []}
        )

    _fails(
        read_plan,
        _plan(tmp_path, add_survey),
        "mission.items[2].type",
        "ComplexItem",
        "survey",
        "not supported",
    )


def test_plan_params_wrong_length(tmp_path: Path) -> None:
    def cut(doc):
        doc["mission"]["items"][1]["params"] = [2, 0, 0]

    _fails(read_plan, _plan(tmp_path, cut), "mission.items[1].params", "7")


def test_plan_command_wrong_type(tmp_path: Path) -> None:
    def bad(doc):
        doc["mission"]["items"][0]["command"] = "16"

    _fails(read_plan, _plan(tmp_path, bad), "mission.items[0].command", "integer")


def test_plan_missing_home(tmp_path: Path) -> None:
    def drop(doc):
        del doc["mission"]["plannedHomePosition"]

    _fails(read_plan, _plan(tmp_path, drop), "mission.plannedHomePosition")


def test_plan_wrong_file_type(tmp_path: Path) -> None:
    def other(doc):
        doc["fileType"] = "GeoFence"

    _fails(read_plan, _plan(tmp_path, other), "fileType", "Plan")


def test_plan_json_syntax_error_names_line(tmp_path: Path) -> None:
    p = tmp_path / "broken.plan"
    p.write_text('{\n  "fileType": "Plan",\n  "mission": {\n    "items": [,]\n  }\n}\n')
    _fails(read_plan, p, "line 4", "JSON syntax error")


# --- YAML ----------------------------------------------------------------------------------------


def _yaml(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "m.yaml"
    p.write_text(text)
    return p


BASE = "origin: {lat_deg: 41.45, lon_deg: -8.29, alt_m: 200}\nformations: [line, column]\n"


def test_yaml_unknown_formation_name(tmp_path: Path) -> None:
    p = _yaml(
        tmp_path,
        BASE + "items:\n  - waypoint: {north_m: 1, east_m: 2, h_up_m: 3}\n  - formation: wedge\n",
    )
    _fails(read_yaml_mission, p, "items[1].formation", "unknown formation 'wedge'", "(line 5)")


def test_yaml_item_with_two_kinds(tmp_path: Path) -> None:
    p = _yaml(
        tmp_path,
        BASE + "items:\n  - waypoint: {north_m: 1, east_m: 2, h_up_m: 3}\n    speed_mps: 2\n",
    )
    _fails(read_yaml_mission, p, "items[0]", "exactly one of", "waypoint, speed_mps")


def test_yaml_waypoint_half_a_position(tmp_path: Path) -> None:
    p = _yaml(tmp_path, BASE + "items:\n  - waypoint: {north_m: 1, h_up_m: 3}\n")
    _fails(read_yaml_mission, p, "items[0].waypoint.east_m", "go together", "(line 4)")


def test_yaml_local_waypoint_without_origin(tmp_path: Path) -> None:
    p = _yaml(
        tmp_path,
        "home: {lat_deg: 41.45, lon_deg: -8.29, alt_m: 200}\n"
        "items:\n  - waypoint: {north_m: 1, east_m: 2, h_up_m: 3}\n",
    )
    _fails(read_yaml_mission, p, "items[0].waypoint", "need an origin")


def test_yaml_unknown_key(tmp_path: Path) -> None:
    p = _yaml(tmp_path, BASE + "items:\n  - waypoint: {north_m: 1, east_m: 2, h_up_m: 3, yaw: 4}\n")
    _fails(read_yaml_mission, p, "items[0].waypoint.yaw", "Extra inputs are not permitted")


def test_yaml_syntax_error_names_line(tmp_path: Path) -> None:
    p = _yaml(tmp_path, BASE + "items:\n  - waypoint: {north_m: 1, east_m: 2\n  - speed_mps: 2\n")
    _fails(read_yaml_mission, p, "YAML syntax error", "line 5")


def test_yaml_raw_item_checked_at_load(tmp_path: Path) -> None:
    p = _yaml(
        tmp_path, BASE + "items:\n  - mavlink: {frame: 0, command: 16, x: 95.0, y: 0, z: 10}\n"
    )
    _fails(read_yaml_mission, p, "items[0].mavlink.x", "outside +-90 deg", "(line 4)")


def test_dispatch_picks_the_reader_by_suffix(tmp_path: Path) -> None:
    p = tmp_path / "not_wpl.waypoints"
    p.write_text("hello\n")
    _fails(read_mission, p, "QGC WPL 110")
