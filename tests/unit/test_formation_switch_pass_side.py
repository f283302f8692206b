"""A formation switch with a mate in the way: the follower passes it on the side of its new place
(heading.formation_place, pass_side_weight, place_side_repeller; ControllerParams.pass_side_gain;
docs/attractor_dynamics.md section 4.2).

The case is paper_fig7's column -> V switch: airship 3, 60 m behind the lead and 30 m behind
airship 2, gets the place 45 deg behind-left of the lead while airship 2 moves to 45 deg
behind-right. Airship 2, its leader until then (whose sensor sectors were left out), becomes a
repeller dead ahead, on airship 3's new oblique attractor. With turbulence seed 3 airship 3 headed
6.8 deg at the switch and passed airship 2 on the right, the wrong side, for good.
"""

import math
import random
from dataclasses import dataclass

import pytest

from autopilot.controller import (
    ControllerParams,
    FormationController,
    LeaderState,
    Obstacle,
    ParameterError,
    Target,
)
from autopilot.dynamics import heading as hd
from autopilot.formation import FormationRow
from autopilot.proximity import ContactTracker
from tests.unit.test_controller_closed_loop import Unicycle

DEG = math.pi / 180.0
R_HULL = 5.0  # the sensor sees another airship as a cylinder of its hull half-width
SECTOR_HALF = 2.5 * DEG  # 72 sectors of 5 deg (airship_sitl.fc.sensors)


# --- pure functions ------------------------------------------------------------------------------


def test_the_formation_place_is_on_the_side_the_sign_convention_says() -> None:
    n, e = hd.formation_place((100.0, 50.0, -40.0), 0.0, 30.0, 45.0 * DEG)
    assert n == pytest.approx(100.0 - 30.0 / math.sqrt(2.0))
    assert e == pytest.approx(50.0 + 30.0 / math.sqrt(2.0))  # dgamma > 0: right of the leader
    n, e = hd.formation_place((0.0, 0.0, 0.0), 90.0 * DEG, 30.0, 0.0)
    assert (n, e) == pytest.approx((0.0, -30.0))  # column behind a leader flying east
    # seen from its place the follower has its leader at gamma = psi_j - dgamma_d, l_d away
    psi_j, dg = 20.0 * DEG, -45.0 * DEG
    place = hd.formation_place((10.0, -5.0, 0.0), psi_j, 30.0, dg) + (0.0,)
    assert hd.bearing(place, (10.0, -5.0)) == pytest.approx(psi_j - dg)
    assert hd.horizontal_distance(place, (10.0, -5.0)) == pytest.approx(30.0)


@pytest.mark.parametrize("x_deg", [-80.0, -40.0, -10.0, 5.0, 25.0, 60.0])
def test_the_repeller_moves_away_from_the_places_side_by_at_most_its_width(x_deg: float) -> None:
    psi_obs, sigma = 10.0 * DEG, 20.0 * DEG
    psi_place = psi_obs + x_deg * DEG
    moved = hd.place_side_repeller(psi_obs, psi_obs, sigma, psi_place, 1.0)
    shift = hd.wrap(moved - psi_obs)
    x = x_deg * DEG
    assert math.copysign(1.0, shift) == -math.copysign(1.0, x)  # away from the place's side
    assert abs(shift) == pytest.approx(math.cos(x) * min(abs(x), sigma))
    assert abs(shift) <= sigma
    # the repeller, erected there, turns a heading straight at the obstacle toward the place
    push = hd.f_obs(psi_obs, moved, 0.5, sigma)
    assert math.copysign(1.0, push) == math.copysign(1.0, x)
    # half the weight, half the shift
    half = hd.wrap(hd.place_side_repeller(psi_obs, psi_obs, sigma, psi_place, 0.5) - psi_obs)
    assert half == pytest.approx(0.5 * shift)


@pytest.mark.parametrize("side", [-1.0, 1.0])
def test_a_heading_well_clear_of_the_obstacle_keeps_the_papers_repeller(side: float) -> None:
    """The shift fades with the heading's offset from the obstacle (a Gaussian of width sigma):
    a heading already clear on the side away from the place is not pushed further out than the
    paper's repeller pushes it, by more than a little."""
    psi_obs, sigma, lam = 40.0 * DEG, 20.0 * DEG, 0.6
    psi_place = psi_obs + side * 30.0 * DEG
    for k in (0.0, 0.5, 1.0, 2.0, 3.0):
        psi = psi_obs + side * k * sigma  # on the place's side
        moved = hd.place_side_repeller(psi, psi_obs, sigma, psi_place, 1.0)
        assert abs(hd.wrap(moved - psi_obs)) == pytest.approx(
            math.exp(-k * k / 2.0) * math.cos(30.0 * DEG) * sigma
        )
    worst = 0.0
    for i in range(1, 61):  # headings on the side away from the place, 0.1 .. 6 sigma
        psi = psi_obs - side * 0.1 * i * sigma
        moved = hd.place_side_repeller(psi, psi_obs, sigma, psi_place, 1.0)
        paper = hd.f_obs(psi, psi_obs, lam, sigma)
        now = hd.f_obs(psi, moved, lam, sigma)
        if math.copysign(1.0, now) == -side:  # pushed away from the place
            worst = max(worst, abs(now) - abs(paper))
    assert worst < 0.2 * lam * sigma * math.exp(-0.5)  # < a fifth of the repeller's peak
    far = psi_obs - side * 3.0 * sigma
    assert hd.wrap(hd.place_side_repeller(far, psi_obs, sigma, psi_place, 1.0) - psi_obs) == (
        pytest.approx(0.0, abs=0.02 * sigma)
    )


def test_without_weight_or_with_the_obstacle_not_in_the_way_the_repeller_is_the_papers() -> None:
    psi_obs, sigma = -30.0 * DEG, 15.0 * DEG
    same = pytest.approx(psi_obs, abs=1e-12)
    for psi in (psi_obs, psi_obs - 0.1, psi_obs + 0.2):
        assert hd.place_side_repeller(psi, psi_obs, sigma, psi_obs + 0.3, 0.0) == same
        assert hd.place_side_repeller(psi, psi_obs, sigma, psi_obs, 1.0) == same  # straight behind
        assert hd.place_side_repeller(psi, psi_obs, sigma, psi_obs + 100.0 * DEG, 1.0) == same
        assert hd.place_side_repeller(psi, psi_obs, sigma, psi_obs - 170.0 * DEG, 1.0) == same


def test_the_pass_side_weight_needs_a_transit_an_obstacle_before_the_place_and_clearance() -> None:
    full = 10.0
    assert hd.pass_side_weight(0.0, 30.0, 30.0, 60.0, full) == 0.0  # no switch under way
    assert hd.pass_side_weight(0.8, 30.0, 30.0, 60.0, full) == pytest.approx(0.8)
    assert hd.pass_side_weight(1.5, 30.0, 30.0, 60.0, full) == pytest.approx(1.0)
    # fades out toward contact: the plain repeller decides at close range
    assert hd.pass_side_weight(1.0, 5.0, 18.0, 60.0, full) == pytest.approx(0.5)
    assert hd.pass_side_weight(1.0, 0.0, 13.0, 60.0, full) == 0.0
    # an obstacle beyond the place is not in the way
    assert hd.pass_side_weight(1.0, 30.0, 65.0, 60.0, full) == 0.0
    assert hd.pass_side_weight(1.0, 30.0, 55.0, 60.0, full) == pytest.approx(0.5)


def _seed3_switch_repellers(params: ControllerParams) -> list[hd.Repeller]:
    """Airship 2 as the sensor shows it to airship 3 at the column -> V switch of paper_fig7 seed
    3: 30 m dead ahead (bearing 0.6 deg), three 5 deg sectors (their centre rays at 0, +-5 deg of
    the own heading 6.8 deg) on the hull, each a small round obstacle as autopilot.module makes it."""
    reps = []
    own_psi = 6.8 * DEG
    for k in (-2, -1, 0):
        rel = k * 5.0 * DEG
        ray = own_psi + rel
        # distance along the ray to a cylinder of R_HULL at (30 m, 0.6 deg)
        c = (30.0 * math.cos(0.6 * DEG), 30.0 * math.sin(0.6 * DEG))
        b = c[0] * math.cos(ray) + c[1] * math.sin(ray)
        disc = b * b - (c[0] ** 2 + c[1] ** 2 - R_HULL**2)
        if disc < 0.0:
            continue
        rng = b - math.sqrt(disc)
        r = rng * math.tan(SECTOR_HALF)
        reps.append(
            hd.obstacle_repeller(
                ray,
                rng + r,
                r,
                params.r_airship_m + params.obstacle_margin_m,
                params.beta1,
                params.beta2_m,
                params.obstacle_range_m,
            )
        )
    return reps


def _settle_heading(psi0: float, reps: list[hd.Repeller], psi_place: float | None) -> float:
    """Integrate the follower's heading dynamics (oblique attractor at 60 m, l_d 30 m, dgamma -45
    deg, leader straight ahead; plus the repellers, moved to the place's side if psi_place is
    given) from psi0 to its fixed point."""
    p = ControllerParams()
    psi = psi0
    for _ in range(2000):
        moved = reps
        if psi_place is not None:
            moved = [
                r._replace(psi_obs=hd.place_side_repeller(psi, r.psi_obs, r.sigma, psi_place, 1.0))
                for r in reps
            ]
        rate = hd.f_oblique(psi, 0.0, 60.0, 30.0, -45.0 * DEG, p.lambda_obl, 7.5)
        psi = hd.wrap(psi + p.dt_s * (rate + hd.f_obs_sum(psi, moved)))
    return psi


def test_at_the_seed3_switch_the_papers_repeller_leaves_the_side_to_the_heading_state() -> None:
    """The repeller dead ahead destroys the oblique attractor (about -1 deg) and leaves one
    attractor on each side; 6.8 deg, the heading at the switch, lies in the right-hand basin."""
    reps = _seed3_switch_repellers(ControllerParams())
    assert len(reps) >= 2
    assert hd.oblique_attractor(0.0, 60.0, 30.0, -45.0 * DEG, 7.5) == pytest.approx(
        -1.0 * DEG, abs=0.5 * DEG
    )
    assert _settle_heading(6.8 * DEG, reps, None) > 10.0 * DEG  # right: the wrong side
    assert _settle_heading(-4.0 * DEG, reps, None) < -10.0 * DEG


@pytest.mark.parametrize("psi0_deg", [-10.0, 0.0, 6.8, 12.0, 16.0])
def test_at_the_seed3_switch_the_moved_repeller_leads_every_heading_to_the_places_side(
    psi0_deg: float,
) -> None:
    reps = _seed3_switch_repellers(ControllerParams())
    psi_place = hd.bearing((-60.0, 0.5), hd.formation_place((0.0, 0.0), 0.0, 30.0, -45.0 * DEG))
    assert psi_place == pytest.approx(-28.6 * DEG, abs=1.0 * DEG)
    psi = _settle_heading(psi0_deg * DEG, reps, psi_place)
    assert psi < -10.0 * DEG  # left of airship 2 (0.6 deg) by more than its half-width at 30 m


# --- the controller's transit --------------------------------------------------------------------


def test_a_changed_row_starts_a_transit_that_ends_near_the_new_place() -> None:
    column = FormationRow(1, 30.0, 0.0, 0.0)
    ctl = FormationController(column, airship_id=3)
    assert not ctl.in_transit
    ctl.set_row(column)  # the same row again (a re-upload) is no switch
    assert not ctl.in_transit
    v = FormationRow(1, 30.0, -45.0 * DEG, 0.0)
    ctl.set_row(v)
    assert ctl.in_transit
    leader = LeaderState((0.0, 0.0, -40.0), 0.0, (2.5, 0.0, 0.0), 40.0, 0.0)
    far = Unicycle(-30.0, 0.0, 0.0, 2.5, 40.0).own()  # straight behind: 45 deg off its place
    ctl.step(0.1, far, leader)
    assert ctl.in_transit
    n, e = hd.formation_place(leader.p_ned_m, 0.0, 30.0, -45.0 * DEG)
    ctl.step(0.1, Unicycle(n - 1.0, e, 0.0, 2.5, 40.0).own(), leader)
    assert not ctl.in_transit
    ctl.set_row(column)
    assert ctl.in_transit
    ctl.reset()
    assert not ctl.in_transit
    lead = FormationController(FormationRow(0, 5.0, 0.0, 40.0), airship_id=1)
    lead.set_row(FormationRow(0, 10.0, 0.0, 40.0))
    assert not lead.in_transit


def test_pass_side_parameters_are_checked() -> None:
    with pytest.raises(ParameterError) as e:
        ControllerParams(pass_side_gain=-0.1)
    assert e.value.parameter == "pass_side_gain"
    with pytest.raises(ParameterError) as e:
        ControllerParams(pass_side_full_m=0.0)
    assert e.value.parameter == "pass_side_full_m"
    with pytest.raises(ParameterError) as e:
        ControllerParams(transit_done_proximity=1.0)
    assert e.value.parameter == "transit_done_proximity"
    ControllerParams(pass_side_gain=0.0)  # off: the paper's repellers


def test_in_transit_the_controller_erects_the_mates_repeller_on_the_far_side_of_the_place() -> None:
    params = ControllerParams()
    leader = LeaderState((0.0, 0.0, -40.0), 0.0, (2.5, 0.0, 0.0), 40.0, 0.0)
    own = Unicycle(-60.0, 0.5, 6.8 * DEG, 2.5, 40.0).own()
    mate = Obstacle.at((-30.0, 0.2, -40.0), R_HULL)
    ctl = FormationController(FormationRow(2, 30.0, 0.0, 0.0), params, 3)
    ctl.set_row(FormationRow(1, 30.0, -45.0 * DEG, 0.0))
    transit = ctl._transit(own, leader)
    assert transit is not None and transit[0] > 0.99
    plain, no_sides = ctl._repellers(own, leader, [mate])
    same, sides = ctl._repellers(own, leader, [mate], transit)
    assert len(plain) == len(same) == 1 and same == plain
    assert no_sides == [None] and sides[0] is not None
    psi_place, weight = sides[0]
    assert psi_place == pytest.approx(
        hd.bearing(own.p_ned_m, hd.formation_place((0.0, 0.0), 0.0, 30.0, -45.0 * DEG))
    )
    assert 0.5 < weight <= 1.0
    # the place is to the left: for a heading at the mate the repeller moves right, by most of
    # its width
    moved = hd.place_side_repeller(
        plain[0].psi_obs, plain[0].psi_obs, plain[0].sigma, psi_place, weight
    )
    assert hd.wrap(moved - plain[0].psi_obs) > 0.5 * plain[0].sigma
    off = FormationController(
        FormationRow(2, 30.0, 0.0, 0.0), ControllerParams(pass_side_gain=0.0), 3
    )
    off.set_row(FormationRow(1, 30.0, -45.0 * DEG, 0.0))
    assert off._transit(own, leader) is None


# --- closed loop: three kinematic airships through the column -> V switch ---------------------


@dataclass
class _Sector:
    bearing_rad: float
    distance_m: float
    half_width_rad: float


def _sense(own: Unicycle, others: list[Unicycle]) -> list[_Sector]:
    """72 sector rays against the other airships' hull cylinders (airship_sitl.fc.sensors)."""
    out = []
    for k in range(72):
        rel = k * 5.0 * DEG
        dn, de = math.cos(own.psi + rel), math.sin(own.psi + rel)
        best = math.inf
        for o in others:
            on, oe = o.n - own.n, o.e - own.e
            b = dn * on + de * oe
            disc = b * b - (on * on + oe * oe - R_HULL**2)
            if disc >= 0.0 and b > 0.0:
                best = min(best, b - math.sqrt(disc))
        if best <= 100.0:
            out.append(_Sector(hd.wrap(rel), best, SECTOR_HALF))
    return out


def _obstacles(
    tracker: ContactTracker,
    t: float,
    own: Unicycle,
    others: list[Unicycle],
    leader: Unicycle | None,
) -> list[Obstacle]:
    """The sectors as autopilot.module passes them: small round obstacles with the closing speed
    of their contact, the sectors on the own leader left out."""
    sectors = _sense(own, others)
    closing = {
        id(s): c.closing_mps
        for c in tracker.update(t, (own.n, own.e, -own.h), own.psi, sectors)
        for s in c.sectors
    }
    out = []
    for s in sectors:
        r = s.distance_m * math.tan(s.half_width_rad)
        if leader is not None:
            ang = own.psi + s.bearing_rad
            n = own.n + s.distance_m * math.cos(ang)
            e = own.e + s.distance_m * math.sin(ang)
            if math.hypot(n - leader.n, e - leader.e) < 2.0 * R_HULL + r:
                continue
        out.append(Obstacle.seen(s.bearing_rad, s.distance_m + r, r, closing.get(id(s))))
    return out


def _leader(u: Unicycle) -> LeaderState:
    return LeaderState((u.n, u.e, -u.h), u.psi, u.v_ned(), u.h, 0.0)


def _fly_column_to_v(
    psi3_deg: float, params: ControllerParams, noise_seed: int | None = None
) -> dict:
    """Column (A2 30 m behind A1, A3 30 m behind A2) switched at t = 0 to the V of paper_fig7,
    A3 heading psi3_deg (its column weave at the switch); 100 s of flight at 10 Hz."""
    dt = 0.1
    a1 = Unicycle(0.0, 0.0, 0.0, 2.5, 40.0, report_velocity=True)
    a2 = Unicycle(-30.0, 0.2, 0.0, 2.5, 40.0, report_velocity=True)
    a3 = Unicycle(-60.0, 0.5, psi3_deg * DEG, 2.5, 40.0, report_velocity=True)
    c1 = FormationController(FormationRow(0, 5.0, 0.0, 40.0), params, 1)
    c2 = FormationController(FormationRow(1, 30.0, 0.0, 0.0), params, 2)
    c3 = FormationController(FormationRow(2, 30.0, 0.0, 0.0), params, 3)
    c2.step(dt, a2.own(), _leader(a1))
    c3.step(dt, a3.own(), _leader(a2))
    c2.set_row(FormationRow(1, 30.0, 45.0 * DEG, 0.0))
    c3.set_row(FormationRow(1, 30.0, -45.0 * DEG, 0.0))
    trackers = {1: ContactTracker(), 2: ContactTracker(), 3: ContactTracker()}
    rng = random.Random(noise_seed)
    t, d_min, e3_max = 0.0, math.inf, -math.inf
    while t < 100.0:

        def noise() -> float:
            return rng.gauss(0.0, 1.0) if noise_seed is not None else 0.0

        r1 = c1.step(
            dt,
            a1.own(),
            Target((2000.0, 0.0, -40.0), final=False),
            _obstacles(trackers[1], t, a1, [a2, a3], None),
            noise(),
        )
        r2 = c2.step(
            dt, a2.own(), _leader(a1), _obstacles(trackers[2], t, a2, [a1, a3], a1), noise()
        )
        r3 = c3.step(
            dt, a3.own(), _leader(a1), _obstacles(trackers[3], t, a3, [a1, a2], a1), noise()
        )
        for u, r in ((a1, r1), (a2, r2), (a3, r3)):
            u.follow(r, dt)
        t += dt
        d_min = min(
            d_min,
            math.hypot(a2.n - a3.n, a2.e - a3.e),
            math.hypot(a1.n - a3.n, a1.e - a3.e),
            math.hypot(a1.n - a2.n, a1.e - a2.e),
        )
        if a3.n < a2.n:  # still behind airship 2: how far right of the lead's track
            e3_max = max(e3_max, a3.e - a1.e)
    place3 = hd.formation_place((a1.n, a1.e), a1.psi, 30.0, -45.0 * DEG)
    place2 = hd.formation_place((a1.n, a1.e), a1.psi, 30.0, 45.0 * DEG)
    return {
        "err3_m": math.hypot(a3.n - place3[0], a3.e - place3[1]),
        "err2_m": math.hypot(a2.n - place2[0], a2.e - place2[1]),
        "e3_rel": a3.e - a1.e,
        "e3_max_behind_a2": e3_max,
        "d_min_m": d_min,
    }


def test_the_papers_repellers_reproduce_the_wrong_side_of_seed3() -> None:
    """Without the pass-side shift the kinematic swarm does what the SITL did: A3 passes A2 on the
    right and stays across the lead's track from its place, passing A2 close. (A2 itself is no
    longer pushed off its place: waiting for a leader behind keeps it on the formation course.)"""
    out = _fly_column_to_v(6.8, ControllerParams(pass_side_gain=0.0))
    assert out["e3_rel"] > 20.0  # right of the lead: the mirror of its place
    assert out["err3_m"] > 40.0
    assert out["d_min_m"] < 20.0


@pytest.mark.parametrize("psi3_deg", [-10.0, 0.0, 4.0, 6.8, 12.0, 16.0, 18.0])
def test_after_the_switch_a3_passes_a2_on_the_left_and_both_reach_their_places(
    psi3_deg: float,
) -> None:
    """Without the shift a heading 4 deg or more right of A2 takes the wrong side (the test
    above); with it every heading up to 18 deg right of A2 ends at the place, up to 16 deg
    without ever swinging out right behind A2. From 20 deg on A3 passes A2 on the right and
    stays there, 37 m right of the lead (test below)."""
    out = _fly_column_to_v(psi3_deg, ControllerParams())
    if psi3_deg <= 16.0:
        assert out["e3_max_behind_a2"] < 5.0
    assert out["e3_rel"] < -20.0
    assert out["err3_m"] < 1.5 and out["err2_m"] < 1.5  # 5 % of l_d
    assert out["d_min_m"] > 25.0  # well above the scenarios' 15 m safety distance


@pytest.mark.xfail(strict=True, reason="open: a column weave of 20 deg or more at the switch "
                   "leaves A3 on the mirror side of its place, 58 m off after 100 s")
def test_a_weave_of_20_deg_at_the_switch_still_ends_at_the_place() -> None:
    out = _fly_column_to_v(20.0, ControllerParams())
    assert out["e3_rel"] < -20.0 and out["err3_m"] < 1.5


def test_with_heading_noise_the_switch_still_ends_on_the_places_side() -> None:
    for seed in range(4):
        out = _fly_column_to_v(6.8, ControllerParams(), noise_seed=seed)
        assert out["e3_rel"] < -20.0 and out["err3_m"] < 1.5, (seed, out)
