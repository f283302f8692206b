"""Closed loop on the full 6-DOF physics (issue 4, "Must show"): two airships, each an
``airship_sitl.airship.Airship`` (configs/airships/as800.yaml physics and low-level control) in
MIL-F-8785C wind with Dryden turbulence, each driven by its own ``FormationController`` called
every 0.1 s of sim time like the formation module. The lead flies to targets at the scenarios'
2.5 m/s; the follower keeps a column, an oblique on each side or a line on each side of it.

Flight (one per formation, shared by the tests of that formation):
- 0-120 s: the lead flies straight north; the follower starts at rest 20 % too far from its place.
- 120-277 s: the lead turns right at 0.01 rad/s (its target bearing rotates), 90 deg in all.
- 277-330 s: straight east again (the leg into the wind's head component).

Errors: distance (l - l_d)/l_d and bearing wrap((psi_L - gamma) - dgamma_d), gamma the NED bearing
follower -> leader. Settling time: from the segment's start to the last sample outside 5 % / 5 deg
in that segment. Each test asserts the settling time and that the errors stay within 5 % / 5 deg
over the last HOLD_S of its segment, and that the follower is on the side the sign convention says.
Run with -s to see the measured numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from airship_sitl.airship import Airship
from airship_sitl.control.references import HeadingSpeedAltitude
from airship_sitl.environment.config import WindConfig, build_environment
from airship_sitl.physics.params import load_airship_model
from autopilot.controller import (
    ControllerParams,
    FormationController,
    LeaderState,
    OwnState,
    Target,
)
from autopilot.formation import FormationMatrix

MODEL = "configs/airships/as800.yaml"
L_D = 30.0
DT_MODULE = 0.1  # the formation module's step
PHYSICS_PER_STEP = 5  # 0.02 s physics steps, as airship-sitl runs by default
T_TURN, OMEGA_TURN, TURN = 120.0, 0.01, math.radians(90.0)
T_END = 330.0
T_TURN_END = T_TURN + TURN / OMEGA_TURN
WIND = WindConfig(W20_mps=1.5, from_deg=60.0, turbulence="dryden", seed=7)
DIST_TOL, BEAR_TOL_DEG = 0.05, 5.0

CASES = {"column": 0.0, "oblique left": -45.0, "oblique right": 45.0, "line left": -90.0,
         "line right": 90.0}


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@dataclass
class Flight:
    """Samples every 0.1 s: time (s), distance error (fraction of l_d), bearing error (deg), the
    follower's offset to the leader's right (m)."""

    t: np.ndarray
    dist_err: np.ndarray
    bear_err_deg: np.ndarray
    right_m: np.ndarray

    def settling_time(self, t0: float, t1: float) -> float:
        """Time (s) from t0 until the errors stay within 5 % / 5 deg up to t1."""
        seg = (self.t >= t0) & (self.t < t1)
        out = (np.abs(self.dist_err) > DIST_TOL) | (np.abs(self.bear_err_deg) > BEAR_TOL_DEG)
        bad = seg & out
        idx = np.flatnonzero(bad)
        return 0.0 if idx.size == 0 else float(self.t[idx[-1]] + DT_MODULE - t0)

    def worst(self, t0: float, t1: float) -> tuple[float, float]:
        """Largest |distance error| (fraction) and |bearing error| (deg) in [t0, t1)."""
        w = (self.t >= t0) & (self.t < t1)
        return float(np.abs(self.dist_err[w]).max()), float(np.abs(self.bear_err_deg[w]).max())


def _own(a: Airship, airspeed: bool) -> OwnState:
    s = a.state
    return OwnState(tuple(s.p_ned_m), float(s.rpy_rad[2]), float(s.v_body_mps[0]), s.h_up_m,
                    tuple(s.v_ned_mps), s.airspeed_mps if airspeed else None)


def _ref(r) -> HeadingSpeedAltitude:
    return HeadingSpeedAltitude(r.psi_d_rad, r.u_d_mps, r.h_d_up_m, r.r_ff_radps, r.u_dot_ff_mps2,
                                r.h_dot_ff_mps)


def fly(
    dgamma_deg: float,
    wind_cfg: WindConfig = WIND,
    params: ControllerParams | None = None,
    airspeed: bool = True,
) -> Flight:
    """Lead + one follower at dgamma_deg, l_d = 30 m, on the full physics in wind and turbulence.
    airspeed: the OwnStates carry airspeed_mps (a wind estimate; autopilot/module.py does not pass
    it yet)."""
    model = load_airship_model(MODEL)
    matrix = FormationMatrix.from_rows([
        {"id": 1, "leader": 0, "l_d_m": 5.0, "dgamma_d_deg": 0.0, "dh_m": 40.0},
        {"id": 2, "leader": 1, "l_d_m": L_D, "dgamma_d_deg": dgamma_deg, "dh_m": 0.0}])
    tau_max = np.ones(6)
    ships = []
    g = math.radians(dgamma_deg)
    starts = [(0.0, 0.0, -40.0), (-1.2 * L_D * math.cos(g), 1.2 * L_D * math.sin(g), -40.0)]
    for i, p0 in ((1, starts[0]), (2, starts[1])):
        wind, dist = build_environment(wind_cfg, i, tau_max)
        ships.append(Airship(model, p0_ned_m=p0, wind=wind, disturbance=dist))
    lead, fol = ships
    c_lead = FormationController.for_airship(matrix, 1, params)
    c_fol = FormationController.for_airship(matrix, 2, params)
    n = int(round(T_END / DT_MODULE))
    t = np.arange(n) * DT_MODULE
    dist_err, bear_err, right = np.empty(n), np.empty(n), np.empty(n)
    for k in range(n):
        tk = t[k]
        o_lead, o_fol = _own(lead, airspeed), _own(fol, airspeed)
        chi = min(TURN, max(0.0, OMEGA_TURN * (tk - T_TURN)))
        p = o_lead.p_ned_m
        target = Target((p[0] + 1000.0 * math.cos(chi), p[1] + 1000.0 * math.sin(chi), -40.0),
                        final=False)
        r_lead = c_lead.step(DT_MODULE, o_lead, target)
        s = lead.state
        leader = LeaderState(tuple(s.p_ned_m), float(s.rpy_rad[2]), tuple(s.v_ned_mps), s.h_up_m,
                             float(s.omega_body_radps[2]))
        r_fol = c_fol.step(DT_MODULE, o_fol, leader)
        dn, de = p[0] - o_fol.p_ned_m[0], p[1] - o_fol.p_ned_m[1]
        gamma = math.atan2(de, dn)
        dist_err[k] = (math.hypot(dn, de) - L_D) / L_D
        bear_err[k] = math.degrees(_wrap((o_lead.psi_rad - gamma) - g))
        right[k] = -dn * -math.sin(o_lead.psi_rad) - de * math.cos(o_lead.psi_rad)
        ref_lead, ref_fol = _ref(r_lead), _ref(r_fol)
        for _ in range(PHYSICS_PER_STEP):
            lead.step(ref_lead)
            fol.step(ref_fol)
    return Flight(t, dist_err, bear_err, right)



HOLD_S = 30.0
SEGMENTS = {  # name: (start, end, settling-time bound) in s
    "straight": (0.0, T_TURN, 60.0),
    "turning": (T_TURN, T_TURN_END, 60.0),
    "after the turn": (T_TURN_END, T_END, 40.0),
}


@pytest.fixture(scope="module", params=list(CASES), ids=list(CASES))
def flight(request) -> tuple[str, Flight]:
    return request.param, fly(CASES[request.param])


@pytest.mark.slow
@pytest.mark.parametrize("segment", list(SEGMENTS))
def test_follower_settles_and_holds_its_place(flight: tuple[str, Flight], segment: str) -> None:
    name, f = flight
    t0, t1, t_settle_max = SEGMENTS[segment]
    t_settle = f.settling_time(t0, t1)
    d, b = f.worst(t1 - HOLD_S, t1)
    print(f"\n{name:14s} {segment:15s} settling {t_settle:5.1f} s, last {HOLD_S:.0f} s: "
          f"|distance error| <= {100 * d:.2f} %, |bearing error| <= {b:.2f} deg")
    assert t_settle <= t_settle_max, f"{name}, {segment}: settled only after {t_settle:.1f} s"
    assert d <= DIST_TOL, f"{name}, {segment}: distance error {100 * d:.2f} % of l_d"
    assert b <= BEAR_TOL_DEG, f"{name}, {segment}: bearing error {b:.2f} deg"


@pytest.mark.slow
def test_follower_flies_on_the_side_its_dgamma_says(flight: tuple[str, Flight]) -> None:
    name, f = flight
    g = math.radians(CASES[name])
    held = f.t >= SEGMENTS["straight"][2]
    right = f.right_m[held]
    expected = L_D * math.sin(g)
    # The side, not the precision (test_follower_settles_and_holds_its_place): 15 % of l_d; the
    # column strays 3.5 m sideways in the turn in turbulence since it matches its leader's drift.
    assert np.all(np.abs(right - expected) <= 0.15 * L_D), (
        f"{name}: offset to the leader's right {right.min():.1f}..{right.max():.1f} m, "
        f"expected {expected:.1f} m")


@pytest.mark.slow
def test_without_a_wind_estimate_the_column_still_holds_its_place_in_the_turn() -> None:
    """What autopilot/module.py passes today (no airspeed_mps): the turn in wind is biased by the
    follower's different drift, but stays within bounds at 0.01 rad/s."""
    f = fly(CASES["column"], airspeed=False)
    t0, t1, t_settle_max = SEGMENTS["turning"]
    d, b = f.worst(t1 - HOLD_S, t1)
    print(f"\ncolumn without airspeed, turning: settling {f.settling_time(t0, t1):.1f} s, "
          f"last {HOLD_S:.0f} s: {100 * d:.2f} %, {b:.2f} deg")
    assert f.settling_time(t0, t1) <= t_settle_max
    assert d <= DIST_TOL and b <= BEAR_TOL_DEG
