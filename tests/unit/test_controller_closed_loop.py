"""Closed loop on a kinematic unicycle (heading, speed and altitude follow the references through
first-order lags at the AS800 model's control bandwidths, with its yaw-rate, speed and climb
limits, integrated here): followers converge to their formation place (distance within 5 % of
l_d, bearing within 5 deg) on the side the sign convention says, with the leader flying straight
and turning; the lead stops short of its target and flies around an obstacle."""

import math
import random
from dataclasses import dataclass

import pytest

from autopilot.controller import (
    FormationController,
    FormationReferences,
    LeaderState,
    Obstacle,
    OwnState,
    Target,
)
from autopilot.dynamics.heading import wrap
from autopilot.formation import FormationRow

DT = 0.2  # call rate 5 Hz; the controller sub-steps at its own dt_s = 0.1 s
# configs/airships/as800.yaml: bandwidths heading 0.3, speed 0.2, altitude 0.15 rad/s; limits
TAU_PSI, TAU_U, TAU_H = 1.0 / 0.3, 1.0 / 0.2, 1.0 / 0.15
YAW_RATE_MAX, U_MAX, CLIMB_MAX = math.radians(6.0), 4.0, 1.5
V_LEAD = 2.5  # the scenarios' cruise speed
OMEGA_TURN = 0.004  # rad/s: a 625 m radius turn at 2.5 m/s


@dataclass
class Unicycle:
    """Point airship: heading, forward speed and altitude track the references with first-order
    lags plus the feed-forward rates. As the vehicle's low-level control does, the forward speed
    tracked is the ground velocity along the heading (u is the airspeed that gives it in the
    wind); with report_velocity it reports its ground velocity and airspeed, as a MAVLink vehicle
    does (GLOBAL_POSITION_INT, VFR_HUD)."""

    n: float
    e: float
    psi: float
    u: float
    h: float
    wind_ne: tuple[float, float] = (0.0, 0.0)
    report_velocity: bool = False

    def v_ned(self) -> tuple[float, float, float]:
        return (
            self.u * math.cos(self.psi) + self.wind_ne[0],
            self.u * math.sin(self.psi) + self.wind_ne[1],
            0.0,
        )

    def _wind_along(self) -> float:
        return self.wind_ne[0] * math.cos(self.psi) + self.wind_ne[1] * math.sin(self.psi)

    def own(self) -> OwnState:
        return OwnState(
            (self.n, self.e, -self.h),
            self.psi,
            self.u + self._wind_along(),
            self.h,
            self.v_ned() if self.report_velocity else None,
            self.u if self.report_velocity else None,
        )

    def follow(self, ref: FormationReferences, dt: float) -> None:
        r = ref.r_ff_radps + wrap(ref.psi_d_rad - self.psi) / TAU_PSI
        self.psi = wrap(self.psi + dt * max(-YAW_RATE_MAX, min(YAW_RATE_MAX, r)))
        u_air = min(max(ref.u_d_mps, 0.0), U_MAX) - self._wind_along()
        self.u += dt * (min(max(u_air, 0.0), U_MAX) - self.u) / TAU_U
        h_dot = ref.h_dot_ff_mps + (ref.h_d_up_m - self.h) / TAU_H
        self.h += dt * max(-CLIMB_MAX, min(CLIMB_MAX, h_dot))
        self.n += dt * (self.u * math.cos(self.psi) + self.wind_ne[0])
        self.e += dt * (self.u * math.sin(self.psi) + self.wind_ne[1])


@dataclass
class ScriptedLeader:
    """Leader flying at constant speed and turn rate."""

    n: float
    e: float
    psi: float
    v: float
    omega: float
    h: float = 100.0
    wind_ne: tuple[float, float] = (0.0, 0.0)
    report_rate: bool = True

    def state(self) -> LeaderState:
        return LeaderState(
            (self.n, self.e, -self.h),
            self.psi,
            (
                self.v * math.cos(self.psi) + self.wind_ne[0],
                self.v * math.sin(self.psi) + self.wind_ne[1],
                0.0,
            ),
            self.h,
            self.omega if self.report_rate else None,
        )

    def advance(self, dt: float) -> None:
        self.psi = wrap(self.psi + dt * self.omega)
        self.n += dt * (self.v * math.cos(self.psi) + self.wind_ne[0])
        self.e += dt * (self.v * math.sin(self.psi) + self.wind_ne[1])


def formation_errors(
    f: Unicycle, lead: ScriptedLeader, l_d: float, dgamma: float
) -> tuple[float, float, float]:
    """(relative distance error, bearing error in deg, position to the leader's right in m),
    the bearing and the side measured against the leader's ground course: the formation's
    shape over ground (its heading differs from it by the crab angle in a crosswind)."""
    dn, de = lead.n - f.n, lead.e - f.e
    l = math.hypot(dn, de)
    gamma = math.atan2(de, dn)
    v = lead.state().v_ned_mps
    chi = math.atan2(v[1], v[0])
    right = -dn * -math.sin(chi) + -de * math.cos(chi)
    return abs(l - l_d) / l_d, math.degrees(abs(wrap(gamma - chi + dgamma))), right


def fly_follower(
    dgamma_deg: float,
    omega: float,
    t_end: float = 190.0,
    t_settle: float = 150.0,
    l_d: float = 30.0,
    dh: float = 0.0,
    noise_seed: int | None = None,
    start: tuple[float, float, float] = (1.3, 20.0, 20.0),
    wind_ne: tuple[float, float] = (0.0, 0.0),
    report_velocity: bool = False,
    leader_rate: bool = True,
) -> dict[str, float]:
    """Fly one follower behind a scripted leader; start it at start[0] * l_d, start[1] deg off its
    place's bearing, heading start[2] deg off the leader's. Returns the worst errors after t_settle."""
    dg = math.radians(dgamma_deg)
    lead = ScriptedLeader(
        0.0, 0.0, math.radians(30.0), V_LEAD, omega, wind_ne=wind_ne, report_rate=leader_rate
    )
    place = lead.psi - dg + math.radians(start[1])
    f = Unicycle(
        -start[0] * l_d * math.cos(place),
        -start[0] * l_d * math.sin(place),
        lead.psi + math.radians(start[2]),
        V_LEAD,
        90.0,
        wind_ne,
        report_velocity,
    )
    ctl = FormationController(FormationRow(1, l_d, dg, dh), airship_id=2)
    rng = random.Random(noise_seed)
    worst = {
        "dist": 0.0,
        "bearing_deg": 0.0,
        "right_min": math.inf,
        "right_max": -math.inf,
        "dh_err": 0.0,
    }
    t = 0.0
    while t < t_end:
        noise = rng.gauss(0.0, 1.0) if noise_seed is not None else 0.0
        ref = ctl.step(DT, f.own(), lead.state(), (), noise)
        f.follow(ref, DT)
        lead.advance(DT)
        t += DT
        if t >= t_settle:
            dist, brg, right = formation_errors(f, lead, l_d, dg)
            worst["dist"] = max(worst["dist"], dist)
            worst["bearing_deg"] = max(worst["bearing_deg"], brg)
            worst["right_min"] = min(worst["right_min"], right)
            worst["right_max"] = max(worst["right_max"], right)
            worst["dh_err"] = max(worst["dh_err"], abs(f.h - (lead.h + dh)))
    return worst


CASES = [
    ("column", 0.0),
    ("oblique right", 45.0),
    ("oblique left", -45.0),
    ("line right", 90.0),
    ("line left", -90.0),
]


@pytest.mark.parametrize("omega", [0.0, OMEGA_TURN], ids=["straight", "turning"])
@pytest.mark.parametrize("name, dgamma_deg", CASES, ids=[c[0] for c in CASES])
def test_follower_converges_to_its_place(name: str, dgamma_deg: float, omega: float) -> None:
    worst = fly_follower(dgamma_deg, omega)
    assert worst["dist"] < 0.05, worst
    assert worst["bearing_deg"] < 5.0, worst
    # The side the formation documentation promises (NED: dgamma > 0 = right of the leader).
    if dgamma_deg > 0:
        assert worst["right_min"] > 0.5 * 30.0 * math.sin(math.radians(dgamma_deg))
    elif dgamma_deg < 0:
        assert worst["right_max"] < -0.5 * 30.0 * math.sin(math.radians(-dgamma_deg))
    else:
        assert abs(worst["right_min"]) < 3.0 and abs(worst["right_max"]) < 3.0


@pytest.mark.parametrize("turn", [OMEGA_TURN, -OMEGA_TURN], ids=["inside", "outside"])
def test_without_the_leaders_yaw_rate_the_line_lags_in_turns_as_eq25_predicts(turn: float) -> None:
    """eq. 25 alone: the follower needs r l_d more or less speed than the leader, which its
    |cos beta| heuristic only gives at a bearing lag asin(r l_d / (K_v v_j)) outside (K_v = 1
    inside)."""
    worst = fly_follower(90.0, turn, leader_rate=False)  # right follower: inside of a right turn
    k = 1.0 if turn > 0 else FormationController(FormationRow(1, 30.0, 0.0, 0.0)).params.k_v
    predicted = math.degrees(math.asin(abs(turn) * 30.0 / (k * V_LEAD)))
    assert worst["bearing_deg"] == pytest.approx(predicted, abs=0.5)
    with_rate = fly_follower(90.0, turn)
    assert with_rate["bearing_deg"] < 0.5 * predicted


@pytest.mark.parametrize("dgamma_deg", [10.0, -10.0])
def test_shallow_oblique_converges_from_too_far(dgamma_deg: float) -> None:
    """With the paper's fixed pi/4 swing this start settled 42 % off (oblique_swing)."""
    worst = fly_follower(dgamma_deg, 0.0, start=(1.3, 20.0, 20.0))
    assert worst["dist"] < 0.05 and worst["bearing_deg"] < 5.0, worst


def test_v_arms_hold_their_place_on_the_inside_and_the_outside_of_a_turn() -> None:
    for dg in (30.0, -30.0):  # leader turning right: the right arm is inside, the left outside
        worst = fly_follower(dg, OMEGA_TURN, start=(0.8, -15.0, -10.0))
        assert worst["dist"] < 0.05 and worst["bearing_deg"] < 5.0, (dg, worst)


@pytest.mark.parametrize("dgamma_deg", [0.0, 45.0, -90.0])
def test_in_wind_the_follower_keeps_its_place_when_it_reports_its_ground_velocity(
    dgamma_deg: float,
) -> None:
    worst = fly_follower(dgamma_deg, 0.0, wind_ne=(-1.0, 0.5), report_velocity=True)
    assert worst["dist"] < 0.05 and worst["bearing_deg"] < 5.0, worst


def test_in_wind_without_its_ground_velocity_the_follower_is_displaced() -> None:
    """Why OwnState.v_ned_mps matters: in a 1.1 m/s wind a follower that cannot tell its ground
    velocity (no course to steer, no drift to take out) ends outside the 5 % tolerance."""
    worst = fly_follower(0.0, 0.0, wind_ne=(-1.0, 0.5), report_velocity=False)
    assert worst["dist"] > 0.05


def test_follower_settles_dh_above_its_leader_with_noise_on() -> None:
    worst = fly_follower(45.0, 0.0, dh=10.0, noise_seed=7)
    assert worst["dh_err"] < 0.5
    assert worst["dist"] < 0.05 and worst["bearing_deg"] < 5.0


def test_lead_stops_short_of_its_target_at_the_rows_distance() -> None:
    lead = Unicycle(0.0, 0.0, 0.0, V_LEAD, 80.0)
    ctl = FormationController(FormationRow(0, 20.0, 0.0, 120.0), airship_id=1)
    target = Target((300.0, 400.0, -120.0))
    closest = math.inf
    for _ in range(int(400.0 / DT)):
        ref = ctl.step(DT, lead.own(), target, ())
        lead.follow(ref, DT)
        closest = min(closest, math.hypot(300.0 - lead.n, 400.0 - lead.e))
    final = math.hypot(300.0 - lead.n, 400.0 - lead.e)
    assert final == pytest.approx(20.0, rel=0.05)
    assert closest > 20.0 * 0.95
    assert lead.u < 0.1
    assert lead.h == pytest.approx(120.0, abs=0.5)


@pytest.mark.parametrize("offset_e", [0.0, 6.0, -6.0])
def test_lead_flies_around_an_obstacle_in_its_path_and_reaches_the_target(offset_e: float) -> None:
    lead = Unicycle(0.0, 0.0, 0.0, V_LEAD, 100.0)
    ctl = FormationController(FormationRow(0, 10.0, 0.0, 100.0), airship_id=1)
    target = Target((500.0, 0.0, -100.0))
    rock = Obstacle.at((250.0, offset_e, 0.0), 20.0)
    min_gap = math.inf
    rng = random.Random(11)  # dead ahead the obstacle is a repeller: noise decides the side
    for _ in range(int(300.0 / DT)):
        ref = ctl.step(DT, lead.own(), target, [rock], rng.gauss(0.0, 1.0))
        lead.follow(ref, DT)
        min_gap = min(
            min_gap, math.hypot(250.0 - lead.n, offset_e - lead.e) - 20.0 - ctl.params.r_airship_m
        )
    assert min_gap > 0.0
    assert math.hypot(500.0 - lead.n, lead.e) < 15.0


def test_follower_leaves_its_formation_line_to_avoid_an_obstacle_and_returns() -> None:
    lead = ScriptedLeader(0.0, 0.0, 0.0, V_LEAD, 0.0)
    dg, l_d = math.radians(45.0), 30.0
    f = Unicycle(-l_d * math.cos(-dg), -l_d * math.sin(-dg), 0.0, V_LEAD, 100.0)
    ctl = FormationController(FormationRow(1, l_d, dg, 0.0), airship_id=2)
    rock = Obstacle.at((f.n + 300.0, f.e, 0.0), 15.0)  # straight on the follower's track
    min_gap = math.inf
    t = 0.0
    while t < 400.0:
        ref = ctl.step(DT, f.own(), lead.state(), [rock])
        f.follow(ref, DT)
        lead.advance(DT)
        t += DT
        min_gap = min(
            min_gap,
            math.hypot(rock.p_ned_m[0] - f.n, rock.p_ned_m[1] - f.e)
            - 15.0
            - ctl.params.r_airship_m,
        )
    assert min_gap > 0.0
    dist, brg, _ = formation_errors(f, lead, l_d, dg)
    assert dist < 0.05 and brg < 5.0


def test_lead_and_follower_meeting_head_on_avoid_each_other_then_form_the_column() -> None:
    """Each airship sees the other one: the lead gets the follower as an obstacle from its caller,
    the follower treats its oncoming leader as one by itself."""
    lead = Unicycle(0.0, 0.0, 0.0, V_LEAD, 100.0)
    f = Unicycle(60.0, 2.0, math.pi, V_LEAD, 100.0)  # ahead of the lead, flying at it
    lead_ctl = FormationController(FormationRow(0, 0.0, 0.0, 100.0), airship_id=1)
    ctl = FormationController(FormationRow(1, 30.0, 0.0, 0.0), airship_id=2)
    target = Target((5000.0, 0.0, -100.0))
    r_air = ctl.params.r_airship_m
    min_sep = math.inf
    rng = random.Random(5)
    for _ in range(int(300.0 / DT)):
        lead_ref = lead_ctl.step(
            DT, lead.own(), target, [Obstacle.at((f.n, f.e, -f.h), r_air)], rng.gauss(0.0, 1.0)
        )
        v_lead = (lead.u * math.cos(lead.psi), lead.u * math.sin(lead.psi), 0.0)
        ref = ctl.step(
            DT,
            f.own(),
            LeaderState((lead.n, lead.e, -lead.h), lead.psi, v_lead, lead.h),
            [],
            rng.gauss(0.0, 1.0),
        )
        lead.follow(lead_ref, DT)
        f.follow(ref, DT)
        min_sep = min(min_sep, math.hypot(lead.n - f.n, lead.e - f.e))
    assert min_sep > 2.0 * r_air
    l = math.hypot(lead.n - f.n, lead.e - f.e)
    assert l == pytest.approx(30.0, rel=0.05)
    assert math.degrees(abs(wrap(math.atan2(lead.e - f.e, lead.n - f.n) - lead.psi))) < 5.0
