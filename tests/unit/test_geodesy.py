"""The scalar WGS-84 conversions agree with pymap3d, the reference implementation."""

from __future__ import annotations

import numpy as np
import pymap3d
import pytest

from airship_common.geodesy import NedFrame

RNG = np.random.default_rng(11)


@pytest.mark.parametrize("lat0, lon0, alt0", [(41.4525, -8.2910, 200.0), (47.397742, 8.545594, 488.0),
                                              (-33.9, 151.2, 0.0), (69.0, -150.0, 1200.0)])
def test_ned_geodetic_round_trip_matches_pymap3d(lat0, lon0, alt0) -> None:
    f = NedFrame(lat0, lon0, alt0)
    for _ in range(50):
        n, e, d = RNG.uniform(-5000, 5000), RNG.uniform(-5000, 5000), RNG.uniform(-1000, 50)
        lat, lon, alt = f.to_geodetic(n, e, d)
        rl, ro, ra = pymap3d.ned2geodetic(n, e, d, lat0, lon0, alt0)
        assert (lat, lon) == pytest.approx((float(rl), float(ro)), abs=1e-9)
        assert alt == pytest.approx(float(ra), abs=1e-3)
        assert f.to_ned(lat, lon, alt) == pytest.approx((n, e, d), abs=1e-6)
        rn, re, rd = pymap3d.geodetic2ned(lat, lon, alt, lat0, lon0, alt0)
        assert f.to_ned(lat, lon, alt) == pytest.approx((float(rn), float(re), float(rd)), abs=1e-6)
