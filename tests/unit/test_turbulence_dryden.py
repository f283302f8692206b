"""Dryden turbulence field: MIL-F-8785C parameters, channel statistics along paths through the
frozen field, Taylor advection, swarm correlation, and seed determinism across processes."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from airship_sitl.environment import DrydenWind, ShearWind, dryden_correlation, dryden_parameters
from airship_sitl.environment.dryden import N_LAYERS


def _autocorr(x: np.ndarray, lag: int) -> float:
    x = x - x.mean()
    return float(np.mean(x[:-lag] * x[lag:]) / np.var(x))


# airship_model.md section 3.2 SI table: h, sigma_u (= sigma_v), sigma_w for W20 = 5 m/s, L_u, L_w.
NOTE_TABLE = [
    (3.0, 0.98, 0.50, 23.0, 3.0),
    (10.0, 0.94, 0.50, 67.0, 10.0),
    (20.0, 0.90, 0.50, 116.0, 20.0),
    (50.0, 0.80, 0.50, 202.0, 50.0),
    (100.0, 0.69, 0.50, 263.0, 100.0),
    (300.0, 0.50, 0.50, 305.0, 300.0),
]


@pytest.mark.parametrize("h, s_u, s_w, L_u, L_w", NOTE_TABLE)
def test_mil_parameters_match_the_note(h, s_u, s_w, L_u, L_w) -> None:
    su, sv, sw, Lu, Lv, Lw = dryden_parameters(h, 5.0)
    assert su == sv and Lu == Lv
    assert su == pytest.approx(s_u, abs=0.006) and sw == pytest.approx(s_w, abs=1e-12)
    assert Lu == pytest.approx(L_u, abs=0.6)
    # L_w = h except at 3 m, which MIL-F-8785C raises to 10 ft = 3.048 m.
    assert Lw == pytest.approx(max(L_w, 3.048), abs=1e-9)
    # Light turbulence (W20 = 15 kt = 7.72 m/s): sigma_w = 0.772 m/s.
    assert dryden_parameters(h, 7.72)[2] == pytest.approx(0.772)


def _record_at_rest(seed: int, h: float, W20: float = 5.0, from_deg: float = 30.0):
    """Gust components u, v, w seen by an airship holding position at height h in the wind."""
    shear = ShearWind(W20, from_deg)
    field = DrydenWind(shear, seed)
    U = shear.speed_mps(h)
    su, sv, sw, Lu, Lv, Lw = dryden_parameters(h, W20)
    dt = Lw / U / 10.0
    n = int(1500.0 * Lu / U / dt)  # 1500 L_u / U of record
    p = np.array([0.0, 0.0, -h])
    g = field.wind_ned_many(np.tile(p, (n, 1)), np.arange(n) * dt) - shear.wind_ned(p, 0.0)
    u, v, w = g @ shear.e_along_ned, g @ shear.e_cross_ned, g[:, 2]
    return u, v, w, dt, U, (su, sv, sw), (Lu, Lv, Lw)


@pytest.mark.parametrize("seed, h", [(11, 44.77), (12, 60.0), (13, 150.0), (14, 8.0)])
def test_airship_at_rest_in_wind_sees_dryden_variances_and_correlations(seed, h) -> None:
    # 44.77 m is one of the field's layer heights; 8, 60 and 150 m lie between layers.
    # Tolerances: the spread over 20 seeds x these heights with 128 modes was at most 4 % in
    # sigma and 0.047 in a correlation (docs/environment.md, "Accuracy").
    u, v, w, dt, U, sig, L = _record_at_rest(seed, h)
    assert u.std() == pytest.approx(sig[0], rel=0.04)
    assert v.std() == pytest.approx(sig[1], rel=0.04)
    assert w.std() == pytest.approx(sig[2], rel=0.04)
    for x, Lc, longitudinal in ((u, L[0], True), (v, L[1], False), (w, L[2], False)):
        for frac in (0.5, 1.0):
            lag = round(frac * Lc / U / dt)
            expected = float(dryden_correlation(lag * dt * U, Lc, longitudinal))
            assert _autocorr(x, lag) == pytest.approx(expected, abs=0.05), (frac, longitudinal)
    # u at lag L_u/V is e^-1; the lateral channels cross zero at 2 L/V.
    assert _autocorr(u, round(L[0] / U / dt)) == pytest.approx(np.exp(-1.0), abs=0.05)
    assert abs(_autocorr(v, round(2.0 * L[1] / U / dt))) < 0.05
    assert abs(_autocorr(w, round(2.0 * L[2] / U / dt))) < 0.05


def test_frozen_field_crossed_at_airspeed_follows_dryden_isotropy() -> None:
    # No mean wind (sigma and L given): the field is frozen. Flying east across the configured
    # north axes, the component along the path (v) is the longitudinal one and u, w are lateral.
    # Only the along-wind wave numbers are stratified, so across the wind a correlation has a
    # spread of about 0.5/sqrt(n_modes) (0.045 with the default 128 modes); 512 modes here, and
    # the tolerance covers the worst of 20 seeds (docs/environment.md, "Accuracy").
    field = DrydenWind(
        ShearWind(0.0, 0.0),
        3,
        sigma_mps=(1.0, 0.8, 0.5),
        length_scale_m=(100.0, 100.0, 30.0),
        n_modes=512,
    )
    p = np.array([5.0, -7.0, -40.0])
    assert np.array_equal(field.wind_ned(p, 0.0), field.wind_ned(p, 1.0e4))
    V, dt = 2.0, 3.0
    t = np.arange(50_000) * dt  # 3000 L_u of path
    P = np.stack([np.zeros_like(t), V * t, np.full_like(t, -40.0)], axis=1)
    g = field.wind_ned_many(P, t)
    assert np.std(g, axis=0) == pytest.approx([1.0, 0.8, 0.5], rel=0.04)
    lag_u, lag_w = round(100 / V / dt), round(30 / V / dt)
    xi_u, xi_w = lag_u * V * dt, lag_w * V * dt
    long_u = float(dryden_correlation(xi_u, 100.0, True))
    lat_u = float(dryden_correlation(xi_u, 100.0, False))
    lat_w = float(dryden_correlation(xi_w, 30.0, False))
    assert _autocorr(g[:, 1], lag_u) == pytest.approx(long_u, abs=0.1)  # longitudinal
    assert _autocorr(g[:, 0], lag_u) == pytest.approx(lat_u, abs=0.1)  # lateral
    assert _autocorr(g[:, 2], lag_w) == pytest.approx(lat_w, abs=0.1)  # lateral
    assert _autocorr(g[:, 1], lag_u) > _autocorr(g[:, 0], lag_u) + 0.08


def test_field_is_advected_with_the_mean_wind() -> None:
    # At a layer height the gust pattern moves rigidly with the mean wind (Taylor).
    shear = ShearWind(6.0, 250.0)
    field = DrydenWind(shear, 5)
    h = float(field.layer_h_m[7])
    p = np.array([30.0, -12.0, -h])
    U = shear.speed_mps(h)
    for tau in (0.7, 13.0, 400.0):
        assert np.allclose(
            field.wind_ned(p + U * tau * shear.e_along_ned, 20.0 + tau),
            field.wind_ned(p, 20.0),
            atol=1e-9,
        )
    assert not np.allclose(field.wind_ned(p, 30.0), field.wind_ned(p, 20.0), atol=1e-3)


def test_nearby_airships_see_correlated_gusts_distant_ones_do_not() -> None:
    shear = ShearWind(5.0, 0.0)
    field = DrydenWind(shear, 8)
    h = 50.0
    t = np.arange(20_000) * 2.0

    def u_at(east_m: float) -> np.ndarray:
        P = np.tile([0.0, east_m, -h], (t.size, 1))
        return field.wind_ned_many(P, t)[:, 0]

    ref, near, far = u_at(0.0), u_at(10.0), u_at(2000.0)  # L_u(50 m) = 202 m
    assert np.corrcoef(ref, near)[0, 1] > 0.9
    assert abs(np.corrcoef(ref, far)[0, 1]) < 0.15


def test_turbulence_axes_follow_the_configured_direction_without_mean_wind() -> None:
    # Only sigma_u: the gust lies along the configured wind axis (from east: along -east).
    field = DrydenWind(ShearWind(0.0, 90.0), 2, sigma_mps=(1.0, 0.0, 0.0))
    P = np.random.default_rng(0).uniform(-500, 500, (200, 3))
    P[:, 2] = -np.abs(P[:, 2]) - 5.0
    g = field.wind_ned_many(P, np.zeros(200))
    assert np.allclose(g[:, 0], 0.0, atol=1e-12) and np.allclose(g[:, 2], 0.0, atol=1e-12)
    assert g[:, 1].std() > 0.5
    # The scalar path agrees with the batch path.
    assert np.array_equal(field.wind_ned(P[3], 0.0), g[3])


def test_no_turbulence_when_W20_is_zero() -> None:
    field = DrydenWind(ShearWind(0.0, 0.0), 1)
    assert np.array_equal(field.wind_ned(np.array([1.0, 2.0, -30.0]), 3.0), np.zeros(3))


POINTS = [[0.0, 0.0, -50.0], [120.0, -35.0, -62.5], [-800.0, 410.0, -3.0]]
TIMES = [0.0, 17.25, 3600.0]


def _values(seed: int) -> list[list[float]]:
    field = DrydenWind(ShearWind(5.0, 30.0, origin_agl_m=2.0), seed)
    return [field.wind_ned(np.array(p), t).tolist() for p in POINTS for t in TIMES]


_CODE = (
    "import json, numpy as np;"
    "from airship_sitl.environment import DrydenWind, ShearWind;"
    "f = DrydenWind(ShearWind(5.0, 30.0, origin_agl_m=2.0), 42);"
    f"print(json.dumps([f.wind_ned(np.array(p), t).tolist() for p in {POINTS} for t in {TIMES}]))"
)


def _in_subprocess(**env: str) -> list[list[float]]:
    out = subprocess.run(
        [sys.executable, "-c", _CODE],
        capture_output=True,
        text=True,
        check=True,
        timeout=60,
        env={**os.environ, **env},
    )
    return json.loads(out.stdout)


def test_same_seed_same_field_in_separate_objects_and_another_process() -> None:
    a, b = _values(42), _values(42)
    assert a == b
    assert _in_subprocess() == a  # bit-identical, not just close


def test_field_does_not_depend_on_how_the_kernel_was_compiled() -> None:
    # The kernel forbids reassociation and FMA contraction, so even the plain-Python execution
    # (numba disabled) in another process gives the same bits as the compiled code here.
    assert _in_subprocess(NUMBA_DISABLE_JIT="1") == _values(42)


def test_different_seeds_give_different_fields() -> None:
    a, c = _values(42), _values(43)
    assert all(np.linalg.norm(np.subtract(x, y)) > 1e-3 for x, y in zip(a, c))


def test_layers_cover_the_low_altitude_range() -> None:
    field = DrydenWind(ShearWind(5.0, 0.0), 0)
    assert len(field.layer_h_m) == N_LAYERS
    assert field.layer_h_m[0] == pytest.approx(3.048) and field.layer_h_m[-1] == pytest.approx(
        304.8
    )
    # Each layer is advected with the mean wind of its own height (shear).
    assert np.all(np.diff(field.layer_U_mps) > 0)
