"""Closed-loop step responses of the low-level controller on the full 6-DOF model.

Flight-card style: trim at the initial reference, step one reference at t = 0, then check the
documented bounds (docs/control.md): peak overshoot, and the error held inside a band over a
window after the settling time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from airship_sitl.airship import Airship
from airship_sitl.control.references import HeadingSpeedAltitude, PositionTarget, VelocityTarget


class UniformWind:
    def __init__(self, v_ned_mps) -> None:
        self.v = np.asarray(v_ned_mps, dtype=float)

    def wind_ned(self, p_ned_m, t_s):
        return self.v


@dataclass(frozen=True)
class StepCard:
    channel: str          # "psi" | "u" | "h"
    step: float           # rad | m/s | m
    overshoot_max: float  # same unit as step
    settle_s: float
    band: float
    window_s: float


def _measure(s, channel: str) -> float:
    if channel == "psi":
        return float(s.rpy_rad[2])
    if channel == "u":
        return float(s.v_body_mps[0])
    return s.h_up_m


def fly_step(model, card: StepCard, u0: float, wind=None, disturbance=None, trim_s=60.0):
    ship = Airship(model, p0_ned_m=(0.0, 0.0, -50.0), wind=wind, disturbance=disturbance, dt_s=0.02)
    base = HeadingSpeedAltitude(psi_rad=0.0, u_mps=u0, h_up_m=50.0)
    for _ in range(int(trim_s / 0.02)):
        ship.step(base)
    target = {"psi": 0.0, "u": u0, "h": 50.0}
    target[card.channel] += card.step
    ref = HeadingSpeedAltitude(psi_rad=target["psi"], u_mps=target["u"], h_up_m=target["h"])
    t, y = [], []
    T = card.settle_s + card.window_s
    for k in range(int(T / 0.02)):
        s = ship.step(ref)
        t.append((k + 1) * 0.02)
        y.append(_measure(s, card.channel))
    t, y = np.array(t), np.array(y)
    err = y - target[card.channel]
    if card.channel == "psi":
        err = (err + math.pi) % (2 * math.pi) - math.pi
    overshoot = float(np.max(np.sign(card.step) * err))
    held = err[t >= card.settle_s]
    return overshoot, float(np.max(np.abs(held)))


CARDS = {
    "as800": (2.0, [
        StepCard("psi", math.radians(90), math.radians(2.0), 60.0, math.radians(1.0), 30.0),
        StepCard("u", 1.0, 0.10, 30.0, 0.05, 30.0),
        StepCard("h", 10.0, 1.0, 80.0, 0.3, 30.0),
    ]),
    "indoor": (0.5, [
        StepCard("psi", math.radians(90), math.radians(2.0), 30.0, math.radians(1.0), 20.0),
        StepCard("u", 0.3, 0.03, 20.0, 0.02, 20.0),
        StepCard("h", 1.0, 0.1, 30.0, 0.03, 20.0),
    ]),
}


@pytest.mark.parametrize("name", ["as800", "indoor"])
@pytest.mark.parametrize("idx", [0, 1, 2], ids=["heading", "speed", "altitude"])
def test_step_response_calm_air(name, idx, request) -> None:
    model = request.getfixturevalue(name)
    u0, cards = CARDS[name]
    card = cards[idx]
    overshoot, held = fly_step(model, card, u0)
    assert overshoot <= card.overshoot_max
    assert held <= card.band


@pytest.mark.parametrize("idx", [0, 1, 2], ids=["heading", "speed", "altitude"])
def test_step_response_in_steady_crosswind(as800, idx) -> None:
    """A 3 m/s wind from the east: the integrators and the wind-relative feed-forward hold it."""
    u0, cards = CARDS["as800"]
    card = cards[idx]
    overshoot, held = fly_step(as800, card, u0, wind=UniformWind([0.0, -3.0, 0.0]), trim_s=120.0)
    assert overshoot <= 2.0 * card.overshoot_max
    assert held <= 2.0 * card.band


@pytest.mark.parametrize("name, target", [("as800", (200.0, 150.0, -60.0)), ("as800", (-50.0, 10.0, -50.0)),
                                          ("indoor", (10.0, 8.0, -51.0))])
def test_position_target_is_reached_and_held(name, target, request) -> None:
    """Approach at the drag-limited stopping speed, then hold within twice the acceptance radius
    (behind the start point included: the hull pivots before it accelerates)."""
    model = request.getfixturevalue(name)
    r_acc = model.cfg.control.limits.accept_radius_m
    ship = Airship(model, p0_ned_m=(0.0, 0.0, -50.0), dt_s=0.02)
    ref = PositionTarget(p_ned_m=target)
    dist = []
    for k in range(int(400 / 0.02)):
        s = ship.step(ref)
        dist.append(math.dist(s.p_ned_m, ref.p_ned_m))
    dist = np.array(dist)
    arrived = int(np.argmax(dist < r_acc))
    assert dist[arrived] < r_acc and arrived * 0.02 < 250.0
    assert np.max(dist[arrived:]) < 2.0 * r_acc


def test_velocity_target_is_tracked(as800) -> None:
    ship = Airship(as800, p0_ned_m=(0.0, 0.0, -50.0), dt_s=0.02)
    v_ref = (2.0, 2.0, -0.5)
    for _ in range(int(90 / 0.02)):
        s = ship.step(VelocityTarget(v_ned_mps=v_ref))
    assert np.allclose(s.v_ned_mps, v_ref, atol=0.1)
