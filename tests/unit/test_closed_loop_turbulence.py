"""Closed loop in wind and Dryden turbulence, and determinism of a seeded flight.

Flight card: trim 100 s at (psi 0, u 3 m/s, h 50 m) in a 1.5 m/s (W20) wind from 060 with
Dryden turbulence; step to (psi 90 deg, h 60 m); after 100 s of settling, hold the errors
inside the documented turbulence bands (docs/control.md) for 100 s.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from airship_sitl.airship import Airship
from airship_sitl.control.references import HeadingSpeedAltitude
from airship_sitl.environment.config import WindConfig, build_environment

BAND_PSI_DEG, BAND_U_MPS, BAND_H_M = 5.0, 0.7, 2.0


def _fly(model, seed: int, T_s: float = 300.0, W20: float = 1.5):
    cfg = WindConfig(W20_mps=W20, from_deg=60.0, turbulence="dryden", seed=seed)
    wind, dist = build_environment(cfg, 1, model.tau_max)
    ship = Airship(model, p0_ned_m=(0.0, 0.0, -50.0), wind=wind, disturbance=dist, dt_s=0.02)
    out = []
    for k in range(int(T_s / 0.02)):
        t = k * 0.02
        stepped = t >= 100.0
        ref = HeadingSpeedAltitude(psi_rad=math.radians(90.0) if stepped else 0.0, u_mps=3.0,
                                   h_up_m=60.0 if stepped else 50.0)
        s = ship.step(ref)
        out.append((s.t_s, *s.p_ned_m, *s.rpy_rad, s.v_body_mps[0], *s.wind_ned_mps))
    return np.array(out)


@pytest.fixture(scope="module")
def flight_seed3(as800):
    return _fly(as800, seed=3)


def test_step_response_holds_bands_in_wind_and_turbulence(flight_seed3) -> None:
    tr = flight_seed3
    w = tr[:, 0] >= 200.0
    e_psi = np.degrees((tr[w, 6] - math.radians(90.0) + math.pi) % (2 * math.pi) - math.pi)
    e_u = tr[w, 7] - 3.0
    e_h = -tr[w, 3] - 60.0
    assert np.max(np.abs(e_psi)) < BAND_PSI_DEG
    assert np.max(np.abs(e_u)) < BAND_U_MPS
    assert np.max(np.abs(e_h)) < BAND_H_M
    # The turbulence is really there: the wind the ship felt varied.
    assert np.std(tr[:, 9]) > 0.05 and np.std(tr[:, 10]) > 0.05


def test_same_seed_same_flight_different_seed_different(as800, flight_seed3) -> None:
    again = _fly(as800, seed=3)
    assert np.array_equal(again, flight_seed3)
    other = _fly(as800, seed=4, T_s=60.0)
    n = len(other)
    assert not np.allclose(other[:, 1:4], flight_seed3[:n, 1:4])
