"""Mean-wind shear: MIL-F-8785C in SI form, the paper's printed eq. (14), and the direction convention."""

import math

import numpy as np
import pytest

from airship_sitl.environment.shear import CalmAir, ShearWind, shear_speed_mps


def test_mil_law_returns_W20_at_20_ft_for_both_categories() -> None:
    for cat in ("C", "other"):
        wind = ShearWind(5.0, 0.0, category=cat)
        assert wind.speed_mps(6.096) == pytest.approx(5.0, rel=1e-12)


# airship_model.md section 3.1 table, W = 5 m/s (two decimals as printed there).
NOTE_TABLE = [
    # h_m, MIL Cat C, MIL other, paper z0=0.0045, paper z0=0.18
    (3.0, 4.28, 3.46, 3.87, 2.99),
    (6.1, 5.00, 5.00, 4.29, 3.74),
    (20.0, 6.21, 7.58, 5.00, 5.00),
    (50.0, 7.15, 9.57, 5.55, 5.97),
    (100.0, 7.86, 11.08, 5.96, 6.71),
    (300.0, 8.98, 13.46, 6.61, 7.87),
]


@pytest.mark.parametrize("h, mil_c, mil_o, pap_c, pap_o", NOTE_TABLE)
def test_speeds_match_the_note_table(h, mil_c, mil_o, pap_c, pap_o) -> None:
    assert ShearWind(5.0, 0, category="C").speed_mps(h) == pytest.approx(mil_c, abs=0.006)
    assert ShearWind(5.0, 0, category="other").speed_mps(h) == pytest.approx(mil_o, abs=0.006)
    assert ShearWind(5.0, 0, category="C", law="paper_eq14").speed_mps(h) == pytest.approx(
        pap_c, abs=0.006
    )
    assert ShearWind(5.0, 0, category="other", law="paper_eq14").speed_mps(h) == pytest.approx(
        pap_o, abs=0.006
    )


def test_paper_mode_is_the_printed_formula() -> None:
    # eq. (14): u_w = W6 ln(z/z0) / ln(20/z0), z0 = 0.0045 m (Cat. C), 1 <= z <= 300 m.
    wind = ShearWind(7.0, 0.0, category="C", law="paper_eq14")
    for z in (1.0, 2.5, 6.0, 20.0, 77.0, 300.0):
        assert wind.speed_mps(z) == pytest.approx(
            7.0 * math.log(z / 0.0045) / math.log(20 / 0.0045), rel=1e-12
        )
    assert wind.speed_mps(20.0) == pytest.approx(7.0)
    # At the stated measurement height of 6 m it gives only ~0.86 W6 (the unit mix-up).
    assert wind.speed_mps(6.0) / 7.0 == pytest.approx(0.858, abs=0.002)


def test_height_is_clamped_to_the_validity_range() -> None:
    wind = ShearWind(5.0, 0.0)
    assert wind.speed_mps(0.1) == wind.speed_mps(0.9144)
    assert wind.speed_mps(-20.0) == wind.speed_mps(0.9144)
    assert wind.speed_mps(2000.0) == wind.speed_mps(304.8)
    assert wind.speed_mps(304.8) > wind.speed_mps(200.0)
    paper = ShearWind(5.0, 0.0, law="paper_eq14")
    assert paper.speed_mps(0.5) == paper.speed_mps(1.0)
    assert paper.speed_mps(500.0) == paper.speed_mps(300.0)


def test_vectorised_law_agrees_with_the_field() -> None:
    h = np.array([0.5, 3.0, 6.096, 50.0, 400.0])
    wind = ShearWind(4.0, 0.0, category="other")
    u = shear_speed_mps(h, 4.0, wind.z0_m, "mil")
    assert np.allclose(u, [wind.speed_mps(x) for x in h], rtol=1e-14)


def test_wind_from_north_blows_south_and_from_east_blows_west() -> None:
    p = np.array([0.0, 0.0, -50.0])
    north = ShearWind(5.0, 0.0).wind_ned(p, 0.0)
    assert north[0] == pytest.approx(-7.15, abs=0.01)
    assert north[1] == pytest.approx(0.0, abs=1e-12) and north[2] == 0.0
    east = ShearWind(5.0, 90.0).wind_ned(p, 0.0)
    assert east[1] == pytest.approx(-7.15, abs=0.01) and abs(east[0]) < 1e-12
    sw = ShearWind(5.0, 225.0).wind_ned(p, 0.0)  # from south-west: toward north-east
    assert sw[0] > 0 and sw[1] > 0 and sw[0] == pytest.approx(sw[1])


def test_height_above_ground_includes_the_origin_height() -> None:
    # Origin 40 m above ground, airship 10 m above the origin: the wind of h = 50 m AGL.
    wind = ShearWind(5.0, 0.0, origin_agl_m=40.0)
    assert np.linalg.norm(wind.wind_ned(np.array([3.0, -8.0, -10.0]), 12.0)) == pytest.approx(
        ShearWind(5.0, 0.0).speed_mps(50.0), rel=1e-12
    )


def test_calm_air_and_bad_parameters() -> None:
    assert np.array_equal(CalmAir().wind_ned(np.array([1.0, 2.0, -3.0]), 5.0), np.zeros(3))
    with pytest.raises(ValueError, match="W20_mps"):
        ShearWind(-1.0, 0.0)
    with pytest.raises(ValueError, match="z0_m"):
        ShearWind(5.0, 0.0, z0_m=2.0)
