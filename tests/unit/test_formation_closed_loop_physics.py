"""Closed loop on the full 6-DOF physics: two airships, each an ``airship_sitl.airship.Airship``
(configs/airships/as800.yaml physics, low-level control and wind observer) in MIL-F-8785C wind
with Dryden turbulence, 1.5 m/s at the 40 m formation altitude (the upper wind of the project's
sweeps), each driven by its own ``FormationController`` called every 0.1 s of sim time like the
formation module. The lead follows a route as the lead's module does (airship_common.navigation:
the leg's vector field as its target course, lambda_path); the follower keeps a column, an oblique
on each side or a line on each side of it, its place laid out on the formation's course (the
route's track, as LeaderState.formation_course_rad carries it down the leader chain).

Flight (one per formation, shared by the tests of that formation):
- north from (0, 0): the follower starts at rest 20 % too far from its place;
- a fly-by turn right of R = 250 m (0.01 rad/s at 2.5 m/s, 90 deg) at (550, 0);
- east toward (550, 600): the leg's wind has a head component.

Errors: distance (l - l_d)/l_d and bearing wrap((chi_F - gamma) - dgamma_d), chi_F the formation's
course (the route's track at the lead, the frame the places are laid out in; the run report's
`bearing_reference: track`), gamma the bearing follower -> leader. Segments are cut where the lead enters and leaves the arc.
Settling time: from the segment's start to the last sample outside 5 % / 5 deg in it. Each test
asserts the settling time and that the errors stay within 5 % / 5 deg over the last HOLD_S of its
segment, and that the follower is on the side the sign convention says. Run with -s to see the
measured numbers.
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
from airship_common.navigation import PathGains, Route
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
ROUTE = Route(((0.0, 0.0), (550.0, 0.0), (550.0, 600.0)), (0.0, 250.0, 0.0))
T_END = 460.0
WIND = WindConfig(W20_mps=1.08, from_deg=60.0, turbulence="dryden", seed=7)  # 1.5 m/s at 40 m
DIST_TOL, BEAR_TOL_DEG = 0.05, 5.0

CASES = {"column": 0.0, "oblique left": -45.0, "oblique right": 45.0, "line left": -90.0,
         "line right": 90.0}


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@dataclass
class Flight:
    """Samples every 0.1 s: time (s), distance error (fraction of l_d), bearing error (deg), the
    follower's offset to the leader's right (m); when the lead flew the arc (s)."""

    t: np.ndarray
    dist_err: np.ndarray
    bear_err_deg: np.ndarray
    right_m: np.ndarray
    t_arc_in_s: float
    t_arc_out_s: float

    def segment(self, name: str) -> tuple[float, float]:
        """(start, end) (s) of a segment: straight, turning, after the turn."""
        return {"straight": (0.0, self.t_arc_in_s), "turning": (self.t_arc_in_s, self.t_arc_out_s),
                "after the turn": (self.t_arc_out_s, T_END)}[name]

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


def _own(a: Airship, wind: str) -> OwnState:
    """What the formation module knows of its vehicle: position, heading, yaw rate, forward
    speed, ground velocity, and by `wind` the vehicle's wind estimate and its airspeed
    ("vehicle": both, as from WIND_COV and VFR_HUD), the airspeed only ("airspeed": the module
    estimates the wind itself) or neither ("none")."""
    s = a.state
    return OwnState(tuple(s.p_ned_m), float(s.rpy_rad[2]), float(s.v_body_mps[0]), s.h_up_m,
                    tuple(s.v_ned_mps), s.airspeed_mps if wind != "none" else None,
                    a.wind_estimate_ne_mps if wind == "vehicle" else None)


def _ref(r) -> HeadingSpeedAltitude:
    return HeadingSpeedAltitude(r.psi_d_rad, r.u_d_mps, r.h_d_up_m, r.r_ff_radps, r.u_dot_ff_mps2,
                                r.h_dot_ff_mps)


def fly(
    dgamma_deg: float,
    wind_cfg: WindConfig = WIND,
    params: ControllerParams | None = None,
    wind: str = "vehicle",
) -> Flight:
    """Lead + one follower at dgamma_deg, l_d = 30 m, on the full physics in wind and turbulence.
    wind: what the OwnStates carry of the wind (_own). Errors are measured against the leader's
    track course: the formation's shape over ground in its own frame."""
    model = load_airship_model(MODEL)
    matrix = FormationMatrix.from_rows([
        {"id": 1, "leader": 0, "l_d_m": 5.0, "dgamma_d_deg": 0.0, "dh_m": 40.0},
        {"id": 2, "leader": 1, "l_d_m": L_D, "dgamma_d_deg": dgamma_deg, "dh_m": 0.0}])
    tau_max = np.ones(6)
    ships = []
    g = math.radians(dgamma_deg)
    starts = [(0.0, 0.0, -40.0), (-1.2 * L_D * math.cos(g), 1.2 * L_D * math.sin(g), -40.0)]
    for i, p0 in ((1, starts[0]), (2, starts[1])):
        field, dist = build_environment(wind_cfg, i, tau_max)
        ships.append(Airship(model, p0_ned_m=p0, wind=field, disturbance=dist))
    lead, fol = ships
    c_lead = FormationController.for_airship(matrix, 1, params)
    c_fol = FormationController.for_airship(matrix, 2, params)
    n = int(round(T_END / DT_MODULE))
    t = np.arange(n) * DT_MODULE
    p_rel, chi = np.empty((n, 2)), np.empty(n)
    on_arc = np.zeros(n, dtype=bool)
    gains, leg = PathGains(), 1
    for k in range(n):
        o_lead, o_fol = _own(lead, wind), _own(fol, wind)
        p = o_lead.p_ned_m
        if leg == 1 and ROUTE.passed(1, p):
            leg = 2
        v_g = math.hypot(o_lead.v_ned_mps[0], o_lead.v_ned_mps[1])
        cmd = ROUTE.command(leg, p, v_g, gains)
        on_arc[k] = cmd.chi_dot_radps != 0.0
        target = Target((*ROUTE.points_ne[leg], -40.0), final=False, course_rad=cmd.chi_rad,
                        course_rate_radps=cmd.chi_dot_radps)
        r_lead = c_lead.step(DT_MODULE, o_lead, target)
        s = lead.state
        leader = LeaderState(tuple(s.p_ned_m), float(s.rpy_rad[2]), tuple(s.v_ned_mps), s.h_up_m,
                             float(s.omega_body_radps[2]), cmd.path_course_rad, cmd.chi_dot_radps)
        r_fol = c_fol.step(DT_MODULE, o_fol, leader)
        p_rel[k] = (p[0] - o_fol.p_ned_m[0], p[1] - o_fol.p_ned_m[1])
        chi[k] = cmd.path_course_rad
        ref_lead, ref_fol = _ref(r_lead), _ref(r_fol)
        for _ in range(PHYSICS_PER_STEP):
            lead.step(ref_lead)
            fol.step(ref_fol)
    dn, de = p_rel[:, 0], p_rel[:, 1]
    gamma = np.arctan2(de, dn)
    dist_err = (np.hypot(dn, de) - L_D) / L_D
    bear_err = np.degrees(np.angle(np.exp(1j * ((chi - gamma) - g))))
    right = -dn * -np.sin(chi) - de * np.cos(chi)
    arc = np.flatnonzero(on_arc)
    return Flight(t, dist_err, bear_err, right, float(t[arc[0]]), float(t[arc[-1]]))



HOLD_S = 30.0
SETTLE_S = {"straight": 60.0, "after the turn": 40.0}   # settling bounds (s) of the legs
TURN_PEAK = (0.10, 10.0)    # the turn is a transient: its peak is bounded, not held to 5 % / 5 deg
OWN_ESTIMATE_BEAR_DEG = 7.0  # the bearing bound without the vehicle's wind estimate


@pytest.fixture(scope="module", params=list(CASES), ids=list(CASES))
def flight(request) -> tuple[str, Flight]:
    return request.param, fly(CASES[request.param])


@pytest.mark.slow
@pytest.mark.parametrize("segment", list(SETTLE_S))
def test_follower_settles_and_holds_its_place_on_the_legs(flight: tuple[str, Flight],
                                                          segment: str) -> None:
    name, f = flight
    t0, t1 = f.segment(segment)
    t_settle = f.settling_time(t0, t1)
    d, b = f.worst(t1 - HOLD_S, t1)
    print(f"\n{name:14s} {segment:15s} settling {t_settle:5.1f} s, last {HOLD_S:.0f} s: "
          f"|distance error| <= {100 * d:.2f} %, |bearing error| <= {b:.2f} deg")
    assert t_settle <= SETTLE_S[segment], f"{name}, {segment}: settled only after {t_settle:.1f} s"
    assert d <= DIST_TOL, f"{name}, {segment}: distance error {100 * d:.2f} % of l_d"
    assert b <= BEAR_TOL_DEG, f"{name}, {segment}: bearing error {b:.2f} deg"


@pytest.mark.slow
def test_follower_keeps_near_its_place_through_the_turn(flight: tuple[str, Flight]) -> None:
    name, f = flight
    t0, t1 = f.segment("turning")
    d, b = f.worst(t0, t1)
    print(f"\n{name:14s} turning         peak |distance error| {100 * d:.2f} %, "
          f"|bearing error| {b:.2f} deg")
    assert d <= TURN_PEAK[0] and b <= TURN_PEAK[1], f"{name}: {100 * d:.2f} % / {b:.2f} deg in the turn"


@pytest.mark.slow
def test_follower_flies_on_the_side_its_dgamma_says(flight: tuple[str, Flight]) -> None:
    name, f = flight
    g = math.radians(CASES[name])
    held = f.t >= SETTLE_S["straight"]
    right = f.right_m[held]
    expected = L_D * math.sin(g)
    # The side, not the precision (test_follower_settles_and_holds_its_place): 15 % of l_d; the
    # column strays 3.5 m sideways in the turn in turbulence since it matches its leader's drift.
    assert np.all(np.abs(right - expected) <= 0.15 * L_D), (
        f"{name}: offset to the leader's right {right.min():.1f}..{right.max():.1f} m, "
        f"expected {expected:.1f} m")


@pytest.mark.slow
def test_with_its_own_wind_estimate_the_column_holds_its_place() -> None:
    """A vehicle that sends no WIND_COV: the module estimates the wind from airspeed, ground
    velocity and heading (autopilot.estimation), slower and blind to sideslip, so the column is
    held less tightly than with the vehicle's estimate (measured: 2.2 deg on the first leg,
    5.1 deg after the turn, against 1.2 and 2.2 deg) but near its place."""
    f = fly(CASES["column"], wind="airspeed")
    for segment in SETTLE_S:
        t0, t1 = f.segment(segment)
        d, b = f.worst(t1 - HOLD_S, t1)
        print(f"\ncolumn, own wind estimate, {segment}: last {HOLD_S:.0f} s: {100 * d:.2f} %, {b:.2f} deg")
        assert d <= DIST_TOL and b <= OWN_ESTIMATE_BEAR_DEG
    d, b = f.worst(*f.segment("turning"))
    assert d <= TURN_PEAK[0] and b <= TURN_PEAK[1]
