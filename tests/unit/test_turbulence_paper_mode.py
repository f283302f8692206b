"""Paper-mode body disturbance: capped white noise + the eq. (14) wind's force, seeded per airship."""

import numpy as np
import pytest

from airship_sitl.environment import NoDisturbance, PaperModeDisturbance, ShearWind

TAU_MAX = np.array([60.0, 5.0, 60.0, 30.0, 113.2, 55.0])  # outdoor set, airship_model.md 3.3
P = np.array([0.0, 0.0, -50.0])


def _paper(seed=7, airship_id=1, **kw) -> PaperModeDisturbance:
    return PaperModeDisturbance(
        seed, airship_id, TAU_MAX, ShearWind(5.0, 0.0, law="paper_eq14"), **kw
    )


def _rot_z(psi: float) -> np.ndarray:
    c, s = np.cos(psi), np.sin(psi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def test_cap_at_a_quarter_of_tau_max_holds_on_every_axis() -> None:
    # Strong noise on all six axes and a strong wind: every axis must saturate, never exceed.
    d = _paper(noise_std_frac=(3.0,) * 6, wind_drag_Ns2pm2=(50.0, 50.0, 50.0))
    rng = np.random.default_rng(0)
    taus = np.array(
        [
            d.tau_body(0.05 * k, _rot_z(rng.uniform(-np.pi, np.pi)), rng.normal(0, 3, 3), P)
            for k in range(3000)
        ]
    )
    cap = TAU_MAX / 4
    assert np.all(np.abs(taus) <= cap + 1e-12)
    assert np.all(np.isclose(np.abs(taus).max(axis=0), cap))  # the cap is reached on each axis


def test_noise_statistics_and_hold() -> None:
    d = _paper(wind_drag_Ns2pm2=(0.0, 0.0, 0.0), noise_std_frac=(0.2, 0.2, 0.2, 0.1, 0.1, 0.1))
    n = np.array([d.noise(0.05 * k) for k in range(8000)])
    assert n.std(axis=0) == pytest.approx(np.array([0.2] * 3 + [0.1] * 3) * TAU_MAX / 4, rel=0.05)
    assert abs(np.corrcoef(n[:-1, 0], n[1:, 0])[0, 1]) < 0.05  # white from sample to sample
    # Held for the hold period (0.05 s): the same value at every RK4 stage of a step.
    assert np.array_equal(d.noise(1.00), d.noise(1.03)) and np.array_equal(
        d.noise(1.0), d.noise(1.049)
    )
    assert not np.array_equal(d.noise(1.00), d.noise(1.05))
    assert np.array_equal(d.noise(0.15), d.noise(3 * 0.05))  # t = n * hold is sample n


def test_noise_is_a_function_of_time_seeded_per_airship() -> None:
    a, b = _paper(airship_id=1), _paper(airship_id=1)
    ts = [0.0, 250.0, 0.4, 3000.05, 0.45]  # any call order, across blocks
    assert all(np.array_equal(a.noise(t), b.noise(t)) for t in ts)
    assert np.array_equal(a.noise(0.4), _paper(airship_id=1).noise(0.4))
    other_ship, other_seed = _paper(airship_id=2), _paper(seed=8)
    assert not np.allclose(a.noise(0.4), other_ship.noise(0.4))
    assert not np.allclose(a.noise(0.4), other_seed.noise(0.4))


def test_wind_force_pushes_a_hull_at_rest_downwind_with_eq14_speed() -> None:
    d = _paper(noise_std_frac=(0.0,) * 6, wind_drag_Ns2pm2=(0.2, 10.0, 10.0))
    u14 = 5.0 * np.log(50.0 / 0.0045) / np.log(20.0 / 0.0045)  # printed eq. 14 at z = 50 m
    # Nose north, wind from north: the hull is pushed backward (-X) by k_x u^2.
    f = d.wind_force(np.eye(3), np.zeros(3), P)
    assert f[0] == pytest.approx(-0.2 * u14**2) and np.allclose(f[1:], 0.0)
    # Nose east: starboard (+Y) points south, where the wind from north blows.
    f = d.wind_force(_rot_z(np.pi / 2), np.zeros(3), P)
    assert f[1] == pytest.approx(10.0 * u14**2) and abs(f[0]) < 1e-9
    # Drifting with the wind: no extra force beyond undoing the drag the physics applies.
    v_drift = _rot_z(np.pi / 2).T @ np.array([-u14, 0.0, 0.0])
    f = d.wind_force(_rot_z(np.pi / 2), v_drift, P)
    assert f[:3] == pytest.approx(np.array([0.2, 10.0, 10.0]) * np.abs(v_drift) * v_drift)


def test_paper_mode_needs_the_position_and_no_disturbance_is_zero() -> None:
    with pytest.raises(ValueError, match="p_ned_m"):
        _paper().tau_body(0.0, np.eye(3), np.zeros(3))
    assert np.array_equal(NoDisturbance().tau_body(1.0, np.eye(3), np.ones(3)), np.zeros(6))
    with pytest.raises(ValueError, match="tau_max"):
        PaperModeDisturbance(1, 1, np.ones(5), ShearWind(5.0, 0.0))
