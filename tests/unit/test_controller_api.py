"""FormationController contract: parameter validation (from YAML mappings, time-scale rules),
sub-stepping, formation switches keeping the state, input checks, the heading leash."""

import math

import pytest

from autopilot import presets
from autopilot.controller import (
    ControllerParams,
    FormationController,
    LeaderState,
    Obstacle,
    OwnState,
    ParameterError,
    Target,
)
from autopilot.dynamics.timescales import RULE_OBSTACLE_OVER_FORMATION, RULE_STEP, TimescaleError
from autopilot.formation import FormationError, FormationRow

OWN = OwnState((0.0, 0.0, -100.0), 0.2, 3.0, 100.0)
LEADER = LeaderState((40.0, -10.0, -105.0), 0.1, (4.0, 0.4, 0.0), 105.0)


def test_defaults_satisfy_the_time_scale_rules_and_from_dict_reads_degrees() -> None:
    p = ControllerParams.from_dict(
        {"heading_leash_deg": 30.0, "lambda_tar": 0.05, "sigma_v_mps": 20.0}
    )
    assert p.heading_leash_rad == pytest.approx(math.radians(30.0))
    assert p.lambda_tar == 0.05 and p.sigma_v_mps == 20.0
    assert ControllerParams.from_dict({}) == ControllerParams()


def test_from_dict_names_the_bad_key() -> None:
    with pytest.raises(ParameterError, match="lambda_target"):
        ControllerParams.from_dict({"lambda_target": 0.1})
    with pytest.raises(ParameterError, match="beta2_m"):
        ControllerParams.from_dict({"beta2_m": "far"})
    with pytest.raises(ParameterError, match="k_v"):
        ControllerParams.from_dict({"k_v": 1.5})
    with pytest.raises(ParameterError, match="v_cruise_mps"):
        ControllerParams.from_dict({"v_cruise_mps": 9.0})


def test_time_scale_violations_are_rejected_with_the_parameter_named() -> None:
    with pytest.raises(TimescaleError) as info:
        ControllerParams.from_dict({"beta1": 0.3})
    assert info.value.parameter == "lambda_obs" and info.value.rule == RULE_OBSTACLE_OVER_FORMATION
    with pytest.raises(TimescaleError) as info:
        ControllerParams(dt_s=0.5)
    assert info.value.parameter == "dt_s" and info.value.rule == RULE_STEP


def test_a_long_step_is_split_into_substeps_of_at_most_dt() -> None:
    row = FormationRow(1, 30.0, math.radians(45.0), 5.0)
    once, many = FormationController(row), FormationController(row)
    a = once.step(1.0, OWN, LEADER)
    for _ in range(10):
        b = many.step(0.1, OWN, LEADER)
    assert a.psi_d_rad == pytest.approx(b.psi_d_rad, abs=1e-12)
    assert a.u_d_mps == pytest.approx(b.u_d_mps, abs=1e-12)
    assert a.h_d_up_m == pytest.approx(b.h_d_up_m, abs=1e-12)


def test_references_move_toward_the_attractors_and_feed_forward_is_their_rate() -> None:
    ctl = FormationController(FormationRow(1, 30.0, 0.0, 5.0))
    ref = ctl.step(0.1, OWN, LEADER)
    gamma = math.atan2(-10.0, 40.0)
    assert ref.r_ff_radps < 0.0 and gamma < ref.psi_d_rad < OWN.psi_rad  # turning toward the leader
    assert ref.h_dot_ff_mps > 0.0 and ref.h_d_up_m > OWN.h_up_m  # climbing toward 105 + 5
    assert ref.u_d_mps > OWN.u_mps  # too far and slower than the leader


def test_formation_switch_keeps_the_dynamical_state() -> None:
    ctl = FormationController(FormationRow(1, 30.0, 0.0, 0.0))
    ctl.step(0.1, OWN, LEADER)
    before = ctl.state
    ctl.set_row(FormationRow(1, 30.0, math.radians(90.0), 0.0))
    assert ctl.state == before
    after = ctl.step(0.1, OWN, LEADER)
    assert abs(after.psi_d_rad - before.psi_d_rad) < 0.2 * 0.1 + 1e-12  # bounded by r_max * dt
    with pytest.raises(FormationError):
        ctl.set_row(FormationRow(1, -3.0, 0.0, 0.0))


def test_lead_and_follower_inputs_are_checked() -> None:
    lead = FormationController.for_airship(presets.column(2, 30.0, 100.0), 1)
    follower = FormationController.for_airship(presets.column(2, 30.0, 100.0), 2)
    with pytest.raises(TypeError):
        lead.step(0.1, OWN, LEADER)
    with pytest.raises(TypeError):
        follower.step(0.1, OWN, Target((100.0, 0.0, -100.0)))
    with pytest.raises(ParameterError):
        follower.step(0.0, OWN, LEADER)
    with pytest.raises(ParameterError):
        OwnState((0.0, float("nan"), 0.0), 0.0, 0.0, 0.0)
    with pytest.raises(ParameterError):
        Obstacle(radius_m=5.0, p_ned_m=(1.0, 2.0, 0.0), bearing_rad=0.1, distance_m=5.0)
    with pytest.raises(ParameterError):
        Obstacle(radius_m=5.0, bearing_rad=0.1)


def test_a_sensed_obstacle_acts_like_the_same_obstacle_given_by_position() -> None:
    by_pos = Obstacle.at((30.0, 10.0, 0.0), 6.0)
    psi_obs = math.atan2(10.0, 30.0)
    seen = Obstacle.seen(psi_obs - OWN.psi_rad, math.hypot(30.0, 10.0), 6.0)
    target = Target((400.0, 0.0, -100.0))
    a = FormationController(FormationRow(0, 10.0, 0.0, 100.0)).step(0.5, OWN, target, [by_pos])
    b = FormationController(FormationRow(0, 10.0, 0.0, 100.0)).step(0.5, OWN, target, [seen])
    assert a.psi_d_rad == pytest.approx(b.psi_d_rad) and a.u_d_mps == pytest.approx(b.u_d_mps)
    clear = FormationController(FormationRow(0, 10.0, 0.0, 100.0)).step(0.5, OWN, target, [])
    assert a.psi_d_rad < clear.psi_d_rad  # the obstacle on the right pushes the heading left


def test_heading_reference_stays_on_a_leash_around_the_measured_heading() -> None:
    p = ControllerParams(heading_leash_rad=math.radians(20.0))
    ctl = FormationController(FormationRow(1, 30.0, 0.0, 0.0), p)
    behind = LeaderState((-40.0, 0.0, -100.0), math.pi, (-4.0, 0.0, 0.0), 100.0)
    for _ in range(200):
        ref = ctl.step(0.1, OWN, behind)  # the airship never turns: the reference must not run off
        assert (
            abs(math.remainder(ref.psi_d_rad - OWN.psi_rad, 2 * math.pi))
            <= math.radians(20.0) + 1e-9
        )


def test_none_holds_heading_speed_and_altitude() -> None:
    ctl = FormationController(FormationRow(1, 30.0, 0.0, 0.0))
    first = ctl.step(0.1, OWN, None)
    later = ctl.step(5.0, OWN, None)
    assert first.psi_d_rad == pytest.approx(OWN.psi_rad) and later.psi_d_rad == pytest.approx(
        OWN.psi_rad
    )
    assert later.u_d_mps == pytest.approx(OWN.u_mps) and later.h_d_up_m == pytest.approx(OWN.h_up_m)


def test_an_intermediate_waypoint_is_flown_at_cruise_and_a_speed_cap_is_obeyed() -> None:
    row = FormationRow(0, 20.0, 0.0, 100.0)
    near = (30.0, 0.0, -100.0)  # close: a final target would make the lead slow down
    final = FormationController(row)
    passing = FormationController(row)
    capped = FormationController(row)
    for _ in range(200):
        a = final.step(0.1, OWN, Target(near))
        b = passing.step(0.1, OWN, Target(near, final=False))
        c = capped.step(0.1, OWN, Target(near, final=False, speed_mps=2.5))
    assert a.u_d_mps < 1.0
    assert b.u_d_mps == pytest.approx(ControllerParams().v_cruise_mps, abs=0.01)
    assert c.u_d_mps == pytest.approx(2.5, abs=0.01)
