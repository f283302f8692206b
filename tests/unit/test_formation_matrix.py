"""Formation matrix (eq. 26): construction from YAML-style rows and rejection of every broken rule,
with the error naming the row (airship id) and the rule."""

import math

import pytest

from autopilot import presets
from autopilot.formation import (
    RULE_ANGLE_RANGE,
    RULE_DISTANCE,
    RULE_FINITE,
    RULE_ID,
    RULE_KEYS,
    RULE_LEAD_ANGLE,
    RULE_LEADER_EXISTS,
    RULE_NO_CYCLES,
    RULE_ONE_LEAD,
    FormationError,
    FormationMatrix,
    FormationRow,
)


def fig6_rows() -> list[dict]:
    return [
        {"id": 1, "leader": 0, "l_d_m": 15.0, "dgamma_d_deg": 0.0, "dh_m": 120.0},
        {"id": 2, "leader": 1, "l_d_m": 30.0, "dgamma_d_deg": -45.0, "dh_m": 0.0},
        {"id": 3, "leader": 1, "l_d_m": 30.0, "dgamma_d_deg": 45.0, "dh_m": 0.0},
        {"id": 4, "leader": 2, "l_d_m": 30.0, "dgamma_d_deg": 0.0, "dh_m": 5.0},
        {"id": 5, "leader": 3, "l_d_m": 30.0, "dgamma_d_deg": 0.0, "dh_m": -5.0},
    ]


def test_yaml_rows_convert_degrees_and_keep_the_lead_overloads() -> None:
    m = FormationMatrix.from_rows(fig6_rows())
    assert m.lead_id == 1
    assert m.ids == (1, 2, 3, 4, 5)
    assert m[3].dgamma_d_rad == pytest.approx(math.pi / 4)
    assert m[1].d_stop_m == 15.0 and m[1].h_form_up_m == 120.0
    assert m[2].side == "left" and m[3].side == "right" and m[4].side == "behind"
    assert m[2].kind == "oblique" and m[4].kind == "column" and m[1].kind == "lead"
    assert m.followers_of(1) == (2, 3)
    assert m.chain_to_lead(5) == (5, 3, 1)
    assert FormationMatrix.from_rows(m.to_rows()) == m


def test_radian_construction_equals_degree_construction() -> None:
    m_rad = FormationMatrix.from_radians(
        {
            1: (0, 15.0, 0.0, 120.0),
            2: (1, 30.0, -math.pi / 4, 0.0),
            3: (1, 30.0, math.pi / 4, 0.0),
            4: (2, 30.0, 0.0, 5.0),
            5: (3, 30.0, 0.0, -5.0),
        }
    )
    assert m_rad == FormationMatrix.from_rows(fig6_rows())
    flat = FormationMatrix.from_rows([dict(r, dh_m=0.0) if r["id"] > 1 else r for r in fig6_rows()])
    assert flat == presets.paper_fig6(spacing_m=30.0, altitude_m=120.0, stop_distance_m=15.0)


def test_line_rows_are_exactly_ninety_degrees() -> None:
    m = FormationMatrix.from_rows(
        [
            {"id": 1, "leader": 0, "l_d_m": 0, "dgamma_d_deg": 0, "dh_m": 50},
            {"id": 7, "leader_id": 1, "l_d_m": 20, "dgamma_d_deg": -90, "dh_m": 0},
        ]
    )
    assert m[7].kind == "line" and m[7].side == "left"


def _expect(rows: list[dict], airship_id: int | None, rule: str) -> FormationError:
    with pytest.raises(FormationError) as info:
        FormationMatrix.from_rows(rows)
    err = info.value
    assert err.rule == rule
    assert err.airship_id == airship_id
    if airship_id is not None:
        assert f"airship {airship_id}" in str(err)
    assert rule in str(err)
    return err


def _with(rows: list[dict], airship_id: int, **changes) -> list[dict]:
    return [dict(r, **changes) if r["id"] == airship_id else r for r in rows]


def test_rejects_no_lead_and_two_leads() -> None:
    _expect(_with(fig6_rows(), 1, leader=2), None, RULE_ONE_LEAD)
    _expect(_with(fig6_rows(), 4, leader=0, l_d_m=5.0, dgamma_d_deg=0.0), 4, RULE_ONE_LEAD)


def test_rejects_missing_leader() -> None:
    _expect(_with(fig6_rows(), 5, leader=9), 5, RULE_LEADER_EXISTS)


def test_rejects_cycles_and_self_leader() -> None:
    rows = _with(_with(fig6_rows(), 4, leader=5), 5, leader=4)
    err = _expect(rows, 4, RULE_NO_CYCLES)
    assert "4 -> 5 -> 4" in str(err)
    _expect(_with(fig6_rows(), 3, leader=3), 3, RULE_NO_CYCLES)


def test_rejects_non_finite_values() -> None:
    _expect(_with(fig6_rows(), 2, l_d_m=float("nan")), 2, RULE_FINITE)
    _expect(_with(fig6_rows(), 3, dh_m=float("inf")), 3, RULE_FINITE)
    _expect(_with(fig6_rows(), 4, dgamma_d_deg="left"), 4, RULE_FINITE)


def test_rejects_non_positive_follower_distance_and_negative_stop_distance() -> None:
    _expect(_with(fig6_rows(), 2, l_d_m=0.0), 2, RULE_DISTANCE)
    _expect(_with(fig6_rows(), 5, l_d_m=-3.0), 5, RULE_DISTANCE)
    _expect(_with(fig6_rows(), 1, l_d_m=-1.0), 1, RULE_DISTANCE)


def test_rejects_lead_angle_and_out_of_range_angles() -> None:
    _expect(_with(fig6_rows(), 1, dgamma_d_deg=10.0), 1, RULE_LEAD_ANGLE)
    _expect(_with(fig6_rows(), 2, dgamma_d_deg=120.0), 2, RULE_ANGLE_RANGE)
    _expect(_with(fig6_rows(), 3, dgamma_d_deg=-80.0), 3, RULE_ANGLE_RANGE)


def test_rejects_bad_ids_and_keys() -> None:
    _expect(_with(fig6_rows(), 2, id=0), None, RULE_ID)
    _expect(_with(fig6_rows(), 2, id=True), None, RULE_ID)
    _expect(fig6_rows() + [dict(fig6_rows()[1])], 2, RULE_ID)
    _expect(_with(fig6_rows(), 3, distance=5.0), 3, RULE_KEYS)
    rows = fig6_rows()
    del rows[1]["dh_m"]
    _expect(rows, 2, RULE_KEYS)
    _expect(_with(fig6_rows(), 2, dgamma_d_rad=0.1), 2, RULE_KEYS)


def test_direct_construction_validates_rows() -> None:
    with pytest.raises(FormationError) as info:
        FormationMatrix({1: FormationRow(0, 0.0, 0.0, 100.0), 2: FormationRow(1, -5.0, 0.0, 0.0)})
    assert info.value.airship_id == 2 and info.value.rule == RULE_DISTANCE
