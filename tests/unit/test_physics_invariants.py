"""The 6-DOF model against physics it must obey (airship_model.md section 8 checklist)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from airship_sitl.airship import Airship
from airship_sitl.physics import dynamics as dyn
from airship_sitl.physics.gnc import euler2q


class UniformWind:
    """A steady, uniform wind field (m/s, NED): the simplest WindField."""

    def __init__(self, v_ned_mps) -> None:
        self.v = np.asarray(v_ned_mps, dtype=float)

    def wind_ned(self, p_ned_m, t_s):
        return self.v


def _conservative(model):
    """The same airship with every dissipative term removed (D = 0)."""
    P = model.P.copy()
    P[dyn.P_XUU] = P[dyn.P_CDC] = P[dyn.P_FINQ] = 0.0
    return dataclasses.replace(model, P=P, D_L=np.zeros(6))


def _run_open_loop(model, x0, T_s, dt=0.02, u_cmd=None, vw=None):
    x = x0.copy()
    u = np.zeros(4) if u_cmd is None else np.asarray(u_cmd, float)
    vw = np.zeros(3) if vw is None else np.asarray(vw, float)
    args = (model.P, model.M_RB, model.M_A, model.Minv, model.D_L, model.strip_x_m, model.strip_Ddx_m2)
    traj = [x.copy()]
    for _ in range(int(round(T_s / dt))):
        x = dyn.rk4_step(x, u, vw, np.zeros(6), dt, *args)
        traj.append(x.copy())
    return np.array(traj)


@pytest.mark.parametrize("name", ["as800", "indoor"])
def test_energy_is_conserved_without_damping_and_forces(name, request) -> None:
    model = _conservative(request.getfixturevalue(name))
    x0 = np.zeros(dyn.NX)
    x0[0:3] = [0.0, 0.0, -30.0]
    x0[3:7] = euler2q(0.15, -0.1, 0.7)
    x0[7:13] = [1.5, 0.3, -0.1, 0.05, -0.03, 0.04]
    traj = _run_open_loop(model, x0, 100.0)
    E = np.array([dyn.energy(x, model.P, model.M) for x in traj])
    scale = abs(E[0]) + 0.5 * x0[7:13] @ model.M @ x0[7:13]
    drift = np.max(np.abs(E - E[0])) / scale
    assert drift < 1e-6
    # Not trivially conserved: kinetic and potential energy really exchange.
    kin = [0.5 * x[7:13] @ model.M @ x[7:13] for x in traj]
    assert np.ptp(kin) > 1e-3 * kin[0]


@pytest.mark.parametrize("name", ["as800", "indoor"])
def test_neutral_buoyancy_holds_still(name, request) -> None:
    model = request.getfixturevalue(name)
    x0 = np.zeros(dyn.NX)
    x0[0:3] = [5.0, -3.0, -20.0]
    x0[3:7] = euler2q(0.0, 0.0, 1.0)
    traj = _run_open_loop(model, x0, 60.0)
    assert np.max(np.abs(traj[:, 0:3] - x0[0:3])) < 1e-9
    assert np.max(np.abs(traj[:, 7:13])) < 1e-9


def _zero_crossing_period(signal, dt):
    s = signal - np.mean(signal[len(signal) // 2:])
    idx = np.where((s[:-1] < 0) & (s[1:] >= 0))[0]
    t = (idx + (-s[idx] / (s[idx + 1] - s[idx]))) * dt
    return float(np.mean(np.diff(t)))


@pytest.mark.parametrize("name", ["as800", "indoor"])
@pytest.mark.parametrize("axis", ["roll", "pitch"])
def test_pendulum_periods_match_analytic(name, axis, request) -> None:
    """Free swing with the CG below the CB: T = 2 pi sqrt(M_ii / (W z_G)) within 10 %."""
    model = request.getfixturevalue(name)
    x0 = np.zeros(dyn.NX)
    x0[0:3] = [0.0, 0.0, -20.0]
    angle = math.radians(3.0)
    x0[3:7] = euler2q(angle, 0.0, 0.0) if axis == "roll" else euler2q(0.0, angle, 0.0)
    T_expected = model.period_roll_s if axis == "roll" else model.period_pitch_s
    dt = 0.01
    traj = _run_open_loop(model, x0, 6.0 * T_expected, dt=dt)
    from airship_sitl.physics.gnc import q2euler

    ang = np.array([q2euler(x[3:7])[0 if axis == "roll" else 1] for x in traj])
    T_sim = _zero_crossing_period(ang, dt)
    assert T_sim == pytest.approx(T_expected, rel=0.10)
    # The swing is damped, not growing.
    assert np.max(np.abs(ang[-int(T_expected / dt):])) < angle


@pytest.mark.parametrize("name, T_each", [("as800", 8.0), ("indoor", 0.03)])
def test_steady_straight_line_speed_balances_thrust_and_drag(name, T_each, request) -> None:
    """Forward thrust 2 T at mu = 0 settles where it equals the axial drag X_uu u^2 + D_L11 u."""
    model = request.getfixturevalue(name)
    x0 = np.zeros(dyn.NX)
    x0[0:3] = [0.0, 0.0, -30.0]
    x0[3:7] = [1.0, 0.0, 0.0, 0.0]
    m11 = model.M[0, 0]
    X_uu = model.P[dyn.P_XUU]
    d = model.D_L[0]
    u_ss = brentq(lambda u: X_uu * u * u + d * u - 2.0 * T_each, 0.0, 50.0)
    tau_u = m11 / (2.0 * X_uu * u_ss + d)
    traj = _run_open_loop(model, x0, 12.0 * tau_u, dt=0.05, u_cmd=[T_each, T_each, 0.0, 0.0])
    from airship_sitl.physics.gnc import Rquat

    x = traj[-1]
    v_ned = Rquat(x[3:7]) @ x[7:10]
    u_body = x[7]
    # The thrust line below the CB pitches the ship slightly; compare the body-axis speed.
    assert u_body == pytest.approx(u_ss, rel=0.03)
    assert np.linalg.norm(v_ned) == pytest.approx(u_ss, rel=0.05)


@pytest.mark.parametrize("name", ["as800", "indoor"])
def test_without_thrust_the_airship_drifts_with_the_wind(name, request) -> None:
    model = request.getfixturevalue(name)
    wind = np.array([-2.0, 3.0, 0.0])
    ship = Airship(model, p0_ned_m=(0.0, 0.0, -40.0), yaw0_rad=0.3, wind=UniformWind(wind), dt_s=0.05)
    for _ in range(int(400 / 0.05)):
        s = ship.step_open_loop(np.zeros(4))
    assert np.allclose(s.v_ned_mps, wind, atol=0.02 * np.linalg.norm(wind))
    assert s.airspeed_mps < 0.05


def test_open_loop_is_deterministic(as800) -> None:
    x0 = np.zeros(dyn.NX)
    x0[3:7] = euler2q(0.1, 0.0, 0.0)
    x0[7] = 2.0
    a = _run_open_loop(as800, x0, 20.0, u_cmd=[10.0, 6.0, 0.3, 1.0], vw=[1.0, 0.5, 0.0])
    b = _run_open_loop(as800, x0, 20.0, u_cmd=[10.0, 6.0, 0.3, 1.0], vw=[1.0, 0.5, 0.0])
    assert np.array_equal(a, b)
