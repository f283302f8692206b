"""Mission files: write-then-read gives the same items in YAML, .plan and WPL 110; the
formation-switch command survives every format; local waypoints convert to lat/lon and back."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from pymavlink import mavwp
from pymavlink.dialects.v20 import common as mav

from airship_common.mavlink_ids import MAV_CMD_FORMATION_SWITCH
from ground_station.mission_files import (
    GeoPoint,
    Mission,
    MissionItem,
    read_mission,
    read_plan,
    read_wpl,
    read_yaml_mission,
    write_mission,
    write_plan,
    write_wpl,
    write_yaml_mission,
)

ORIGIN = GeoPoint(lat_deg=41.4525, lon_deg=-8.2910, alt_m=200.0)


def _mission() -> Mission:
    return Mission(
        home=GeoPoint(lat_deg=41.45251234567, lon_deg=-8.29099876543, alt_m=240.5),
        items=(
            MissionItem.change_speed(2.5),
            MissionItem.waypoint_local(ORIGIN, 300.0, 0.0, 40.0, acceptance_radius_m=10.0),
            MissionItem.formation_switch(1),
            MissionItem.waypoint_local(
                ORIGIN, 600.0, -25.5, 50.0, acceptance_radius_m=8.0, hold_s=3.0
            ),
            MissionItem.formation_switch(3),
            MissionItem.waypoint(-33.8688197, 151.2092955, 12.25, acceptance_radius_m=5.0),
            # A raw item outside the YAML shorthands: loiter time in the relative-altitude frame.
            MissionItem.from_file_values(
                3,
                mav.MAV_CMD_NAV_LOITER_TIME,
                [30.0, 0.0, 15.0, math.nan, 41.46, -8.28, 35.0],
                False,
            ),
        ),
    )


@pytest.mark.parametrize("suffix", [".yaml", ".plan", ".txt", ".waypoints"])
def test_write_then_read_gives_the_same_mission(tmp_path: Path, suffix: str) -> None:
    m = _mission()
    path = tmp_path / f"m{suffix}"
    write_mission(path, m, formation_names=["line", "column", "v", "oblique"])
    back = read_mission(path)
    assert back == m
    assert back.items[2].command == MAV_CMD_FORMATION_SWITCH
    assert back.formation_switches() == [(2, 1), (4, 3)]


def test_nan_params_compare_equal_but_values_do_not() -> None:
    a = MissionItem.waypoint(41.0, -8.0, 100.0, 10.0)
    assert math.isnan(a.param4)
    assert a == MissionItem.waypoint(41.0, -8.0, 100.0, 10.0)
    assert a != MissionItem.waypoint(41.0, -8.0, 100.0, 11.0)
    assert a != MissionItem.waypoint(41.0000001, -8.0, 100.0, 10.0)  # one degE7 apart


def test_local_waypoint_converts_to_latlon_and_back() -> None:
    it = MissionItem.waypoint_local(ORIGIN, 1200.0, -350.0, 40.0, 10.0)
    # 1200 m north is ~0.0108 deg of latitude at 41.45 N.
    assert it.lat_deg == pytest.approx(41.4525 + 1200.0 / 111_080.0, abs=2e-5)
    n, e, u = it.local_neu(ORIGIN)
    # degE7 quantisation is ~1.1 cm in latitude and ~0.8 cm in longitude here.
    assert n == pytest.approx(1200.0, abs=0.02)
    assert e == pytest.approx(-350.0, abs=0.02)
    assert u == pytest.approx(40.0, abs=1e-3)


def test_mavlink_message_round_trip() -> None:
    for it in _mission().items:
        msg = it.to_mavlink(seq=4, target_system=1, target_component=1)
        # Pack and parse as a receiver would, so float32 params and int32 x/y are on the wire.
        link = mav.MAVLink(None, srcSystem=255, srcComponent=190)
        parsed = link.parse_char(msg.pack(link))
        assert parsed.get_type() == "MISSION_ITEM_INT"
        assert parsed.seq == 4
        back = MissionItem.from_mavlink(parsed)
        assert (back.frame, back.command, back.x, back.y) == (it.frame, it.command, it.x, it.y)
        assert back.z == pytest.approx(it.z, rel=1e-6)
        for k in ("param1", "param2", "param3", "param4"):
            v, w = getattr(it, k), getattr(back, k)
            assert (math.isnan(v) and math.isnan(w)) or w == pytest.approx(v, rel=1e-6)


def test_wpl_file_is_what_mavproxy_loads(tmp_path: Path) -> None:
    """MAVProxy's `wp load` uses pymavlink's MAVWPLoader: it must read our file to the same
    numbers, with our home as its seq 0."""
    m = _mission()
    path = tmp_path / "m.txt"
    write_wpl(path, m)
    loader = mavwp.MAVWPLoader()
    assert loader.load(str(path)) == len(m.items) + 1
    home = loader.wp(0)
    assert (home.command, home.frame) == (mav.MAV_CMD_NAV_WAYPOINT, 0)
    assert home.x == pytest.approx(m.home.lat_deg, abs=1e-9)
    for seq, it in enumerate(m.items, start=1):
        w = loader.wp(seq)
        assert (w.seq, w.frame, w.command, bool(w.autocontinue)) == (
            seq,
            it.frame,
            it.command,
            it.autocontinue,
        )
        assert MissionItem.from_mavlink(w) == it


def test_wpl_reads_a_file_saved_by_mavwploader(tmp_path: Path) -> None:
    """MAVProxy's `wp save` writes %f (6 decimals); reading it keeps the points to ~0.1 m."""
    m = _mission()
    ours = tmp_path / "ours.txt"
    write_wpl(ours, m)
    loader = mavwp.MAVWPLoader()
    loader.load(str(ours))
    saved = tmp_path / "saved.txt"
    loader.save(str(saved))
    back = read_wpl(saved)
    assert [i.command for i in back.items] == [i.command for i in m.items]
    assert back.items[2] == MissionItem.formation_switch(1)
    assert abs(back.items[1].x - m.items[1].x) <= 10 and abs(back.items[1].y - m.items[1].y) <= 10


def test_plan_file_layout(tmp_path: Path) -> None:
    m = _mission()
    path = tmp_path / "m.plan"
    write_plan(path, m)
    doc = json.loads(path.read_text())
    assert doc["fileType"] == "Plan" and doc["mission"]["version"] == 2
    assert doc["mission"]["plannedHomePosition"] == [m.home.lat_deg, m.home.lon_deg, m.home.alt_m]
    items = doc["mission"]["items"]
    assert [i["type"] for i in items] == ["SimpleItem"] * len(m.items)
    switch = items[2]
    assert switch["command"] == MAV_CMD_FORMATION_SWITCH and switch["params"][0] == 1
    assert items[1]["params"][3] is None  # NaN yaw is JSON null, as QGroundControl writes it
    assert read_plan(path) == m


def test_yaml_mission_with_local_coordinates_and_names(tmp_path: Path) -> None:
    path = tmp_path / "m.yaml"
    path.write_text(
        "origin: {lat_deg: 41.4525, lon_deg: -8.2910, alt_m: 200.0}\n"
        "formations: [line, column]\n"
        "acceptance_radius_m: 12\n"
        "cruise_speed_mps: 3\n"
        "items:\n"
        "  - waypoint: {north_m: 300, east_m: 0, h_up_m: 40}\n"
        "  - formation: column\n"
        "  - speed_mps: 2\n"
        "  - waypoint: {lat_deg: 41.46, lon_deg: -8.29, alt_m: 250, acceptance_radius_m: 4}\n"
        "  - formation_index: 0\n"
    )
    m = read_yaml_mission(path)
    assert m.home == ORIGIN
    expected = (
        MissionItem.change_speed(3.0),
        MissionItem.waypoint_local(ORIGIN, 300.0, 0.0, 40.0, 12.0),
        MissionItem.formation_switch(1),
        MissionItem.change_speed(2.0),
        MissionItem.waypoint(41.46, -8.29, 250.0, 4.0),
        MissionItem.formation_switch(0),
    )
    assert m.items == expected
    out = tmp_path / "out.yaml"
    write_yaml_mission(out, m, ["line", "column"])
    assert "formation: column" in out.read_text()
    assert read_yaml_mission(out) == m
