"""The paper's named formations: who follows whom, on which side, at which angle."""

import math

import pytest

from autopilot import presets


def test_column_chains_straight_behind() -> None:
    m = presets.column(4, spacing_m=25.0, altitude_m=80.0, stop_distance_m=10.0)
    assert [m[k].leader_id for k in m.ids] == [0, 1, 2, 3]
    assert all(m[k].kind == "column" and m[k].l_d_m == 25.0 for k in (2, 3, 4))
    assert m[1].d_stop_m == 10.0 and m[1].h_form_up_m == 80.0


def test_line_puts_even_ids_right_and_odd_ids_left_of_the_middle_lead() -> None:
    m = presets.line(5, spacing_m=20.0, altitude_m=50.0)
    assert [(m[k].leader_id, m[k].side, m[k].kind) for k in (2, 3, 4, 5)] == [
        (1, "right", "line"),
        (1, "left", "line"),
        (2, "right", "line"),
        (3, "left", "line"),
    ]


def test_v_and_oblique_angles_and_sides() -> None:
    v = presets.v_formation(3, spacing_m=30.0, altitude_m=50.0, angle_deg=30.0)
    assert v[2].dgamma_d_rad == pytest.approx(math.radians(30.0)) and v[2].side == "right"
    assert v[3].dgamma_d_rad == pytest.approx(-math.radians(30.0)) and v[3].side == "left"
    o = presets.oblique(3, spacing_m=30.0, altitude_m=50.0, side="left", dh_step_m=10.0)
    assert [o[k].leader_id for k in o.ids] == [0, 1, 2]
    assert all(o[k].side == "left" and o[k].dh_m == 10.0 for k in (2, 3))


def test_fig6_two_obliques_and_two_columns_behind_them() -> None:
    m = presets.preset("fig6", 5, 30.0, 100.0)
    assert (m[2].leader_id, m[2].side, m[2].kind) == (1, "left", "oblique")
    assert (m[3].leader_id, m[3].side, m[3].kind) == (1, "right", "oblique")
    assert (m[4].leader_id, m[4].kind) == (2, "column")
    assert (m[5].leader_id, m[5].kind) == (3, "column")


def test_unknown_preset_and_bad_arguments_are_refused() -> None:
    with pytest.raises(ValueError, match="unknown formation preset"):
        presets.preset("diamond", 4, 30.0, 100.0)
    with pytest.raises(ValueError, match="side"):
        presets.oblique(3, 30.0, 100.0, side="up")
    with pytest.raises(ValueError, match="n = 1"):
        presets.column(1, 30.0, 100.0)
