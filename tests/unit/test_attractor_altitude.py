"""Altitude attractors: the lead at the formation altitude, a follower at leader + dh (dh > 0 =
above), stable; and the printed eq. 16 put the follower on the wrong side."""

import pytest

from autopilot.dynamics import altitude as alt


def _settle(rate, h0: float, dt: float = 0.1, steps: int = 1200) -> float:
    h = h0
    for _ in range(steps):
        h += dt * rate(h)
    return h


def test_follower_with_positive_dh_settles_above_its_leader() -> None:
    h_leader, dh, lam = 100.0, 10.0, 0.1
    rate = lambda h: alt.follower_altitude_rate(h, h_leader, dh, lam)
    assert rate(110.0) == 0.0
    assert (rate(110.0 + 1e-6) - rate(110.0 - 1e-6)) / 2e-6 == pytest.approx(-lam)
    assert _settle(rate, 100.0) == pytest.approx(110.0, abs=0.01)
    assert _settle(
        lambda h: alt.follower_altitude_rate(h, h_leader, -15.0, lam), 100.0
    ) == pytest.approx(85.0, abs=0.01)


def test_printed_eq16_with_z_as_altitude_settles_below() -> None:
    """z_dot = -lambda_z (z - z_leader + dh) read with z up has its attractor at z_leader - dh."""
    printed = lambda z: -0.1 * (z - 100.0 + 10.0)
    assert _settle(printed, 100.0) == pytest.approx(90.0, abs=0.01)


def test_lead_settles_at_the_formation_altitude() -> None:
    assert _settle(lambda h: alt.lead_altitude_rate(h, 120.0, 0.1), 60.0) == pytest.approx(
        120.0, abs=0.01
    )
