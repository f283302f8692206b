"""The compiled closed-loop step (control.lowlevel.compiled_update + RK4 in one call, as
Airship.step runs it) flies bit for bit the trajectory of the readable LowLevelController
followed by an open-loop step, for every reference type, mode switches, wind and turbulence."""

from __future__ import annotations

import math

import numpy as np
import pytest

from airship_sitl.airship import Airship
from airship_sitl.control.references import HeadingSpeedAltitude, Idle, PositionTarget, VelocityTarget
from airship_sitl.environment.config import WindConfig, build_environment
from airship_sitl.environment.paper_mode import NoDisturbance
from airship_sitl.environment.shear import CalmAir


def _python_step(a: Airship, ref) -> None:
    alloc = a.controller.update(ref, a.measure(), a.dt_s)
    a._saturated = alloc.saturated
    a.step_open_loop(np.asarray(alloc.u_cmd, dtype=float))


PLAN = [
    (HeadingSpeedAltitude(0.6, 3.0, 45.0), 300),
    (HeadingSpeedAltitude(-2.5, 4.5, 20.0, 0.01, 0.05, -0.2), 200),   # saturating turn + descent
    (VelocityTarget((1.5, -1.0, -0.3)), 200),
    (VelocityTarget((0.0, 0.0, 0.0), yaw_rad=1.0), 150),
    (VelocityTarget((0.0, 0.0, 0.1), yaw_rate_radps=0.05), 150),
    (VelocityTarget((0.01, 0.0, 0.0)), 100),
    (PositionTarget((120.0, -60.0, -35.0), None, 2.0), 600),
    (PositionTarget((121.0, -60.0, -35.0), 0.4, None), 400),          # on station, yaw held
    (Idle(), 50),
    (PositionTarget((0.0, 0.0, -30.0)), 300),
]


def _fly(a: Airship, compiled: bool) -> list[np.ndarray]:
    xs = []
    for ref, n in PLAN:
        for _ in range(n):
            if compiled:
                a.step(ref)
            else:
                _python_step(a, ref)
        xs.append(a.x.copy())
        xs.append(np.array([float(a.state.actuators.saturated)]))
    return xs


@pytest.mark.parametrize("wind", [None, "shear", "dryden"])
def test_compiled_step_flies_the_python_controllers_trajectory(as800, wind) -> None:
    def make() -> Airship:
        w = d = None
        if wind is not None:
            cfg = WindConfig(W20_mps=4.0, from_deg=250.0, turbulence="dryden" if wind == "dryden" else "none", seed=3)
            w, d = build_environment(cfg, 1, as800.tau_max)
        return Airship(as800, p0_ned_m=(0.0, 0.0, -30.0), yaw0_rad=0.2, wind=w, disturbance=d)

    ref_traj = _fly(make(), compiled=False)
    got = _fly(make(), compiled=True)
    for i, (r, g) in enumerate(zip(ref_traj, got)):
        assert np.array_equal(r, g), (i, np.max(np.abs(r - g)))
    assert math.isfinite(float(got[-2][0]))


class _CalledCalm(CalmAir):
    """CalmAir that the airship does not recognise as calm: its wind_ned is called every step."""


class _CalledNoDisturbance(NoDisturbance):
    """NoDisturbance that the airship does call every step."""


def test_calm_air_objects_take_the_fast_path_and_fly_as_when_called(as800) -> None:
    fast = Airship(as800, p0_ned_m=(0.0, 0.0, -30.0), yaw0_rad=0.2, wind=CalmAir(), disturbance=NoDisturbance())
    called = Airship(as800, p0_ned_m=(0.0, 0.0, -30.0), yaw0_rad=0.2, wind=_CalledCalm(),
                     disturbance=_CalledNoDisturbance())
    assert fast._calm and fast._no_disturbance and not called._calm and not called._no_disturbance
    for r, g in zip(_fly(called, compiled=False), _fly(fast, compiled=True)):
        assert np.array_equal(r, g)
