"""The obstacle sensor casting against all cylinders at once gives the ranges of casting against
each on its own, and other airships' positions handed over as a callable are read only when the
sensor looks."""

from __future__ import annotations

import math
import random

import numpy as np

from airship_sitl.fc.sensors import Cylinder, ObstacleSensor


def _one_by_one(s: ObstacleSensor, cyls: list[Cylinder], p, yaw: float) -> np.ndarray:
    """Reference: ray-cast each cylinder separately, sector by sector, in plain Python."""
    out = []
    for k in range(72):
        a = yaw + math.radians(5.0 * k)
        dn, de = math.cos(a), math.sin(a)
        best = math.inf
        for c in cyls:
            if not c.d_top_m <= p[2] <= c.d_bottom_m:
                continue
            on, oe = c.n_m - p[0], c.e_m - p[1]
            if on * on + oe * oe <= c.radius_m ** 2:
                best = min(best, s.min_range_m)
                continue
            b = dn * on + de * oe
            disc = b * b - (on * on + oe * oe - c.radius_m ** 2)
            if disc >= 0 and b > 0:
                best = min(best, b - math.sqrt(disc))
        out.append(best if best <= s.range_m else math.inf)
    return np.array(out)


def test_all_cylinders_at_once_match_one_by_one() -> None:
    rng = random.Random(3)
    for trial in range(30):
        world = [Cylinder(rng.uniform(-80, 80), rng.uniform(-80, 80), rng.uniform(1, 10),
                          rng.uniform(-60, -20), rng.uniform(-10, 0)) for _ in range(rng.randint(0, 4))]
        others = {i: (rng.uniform(-120, 120), rng.uniform(-120, 120), rng.uniform(-45, -35)) for i in range(2, 2 + rng.randint(0, 25))}
        if trial % 7 == 0:
            others[99] = (1.0, -2.0, -40.0)                       # we are inside this one
        s = ObstacleSensor(world, airship_radius_m=5.0)
        s.set_other_airships(others)
        p, yaw = (0.0, 0.0, -40.0), rng.uniform(-math.pi, math.pi)
        ref = _one_by_one(s, world + [Cylinder(v[0], v[1], 5.0, v[2] - 10, v[2] + 10) for v in others.values()], p, yaw)
        got = s.ranges_m(p, yaw)
        assert np.array_equal(np.isinf(got), np.isinf(ref))
        fin = np.isfinite(ref)
        assert np.allclose(got[fin], ref[fin], rtol=0, atol=1e-9)
        if trial % 7 == 0:
            assert got.max() == s.min_range_m


def test_positions_from_a_callable_are_read_only_when_the_sensor_looks() -> None:
    calls = []

    def positions():
        calls.append(1)
        return {2: (30.0, 0.0, -10.0)}

    s = ObstacleSensor()
    for _ in range(5):
        s.set_other_airships(positions)                           # every tick
    assert calls == []
    r = s.ranges_m((0.0, 0.0, -10.0), 0.0)
    assert calls == [1] and abs(r[0] - 25.0) < 1e-9               # nose sector: 30 m - 5 m radius
    s.ranges_m((0.0, 0.0, -10.0), 0.0)
    assert calls == [1]                                           # read once per hand-over
