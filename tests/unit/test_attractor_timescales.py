"""Time-scale rules: valid parameter sets pass; each broken rule raises naming parameter and rule."""

import pytest

from autopilot.dynamics import timescales as ts

GOOD = {
    "dt_s": 0.1,
    "lambda_obs": 0.5,
    "lambda_col": 0.25,
    "lambda_obl": 0.25,
    "lambda_tar": 0.08,
    "c_v_obs": 2.0,
    "c_v_form": 1.0,
    "c_v_tar": 0.4,
    "lambda_z": 0.1,
    "t2c_obs_s": 10.0,
    "t2c_form_s": 20.0,
    "t2c_tar_s": 40.0,
}


def test_the_default_set_passes() -> None:
    ts.check_timescales(**GOOD)


@pytest.mark.parametrize(
    "change, parameter, rule",
    [
        ({"lambda_obs": 0.4}, "lambda_obs", ts.RULE_OBSTACLE_OVER_FORMATION),
        ({"lambda_obl": 0.2}, "lambda_obl", ts.RULE_FORMATION_OVER_TARGET),
        ({"lambda_tar": 0.2}, "lambda_obl", ts.RULE_FORMATION_OVER_TARGET),
        ({"c_v_obs": 0.9}, "c_v_obs", ts.RULE_SPEED_OVER_HEADING),
        ({"c_v_form": 0.3}, "c_v_form", ts.RULE_SPEED_OVER_HEADING),
        ({"c_v_tar": 0.1}, "c_v_tar", ts.RULE_SPEED_OVER_HEADING),
        ({"t2c_obs_s": 2.0}, "t2c_obs_s", ts.RULE_T2C_OVER_HEADING),
        ({"t2c_form_s": 5.0}, "t2c_form_s", ts.RULE_T2C_OVER_HEADING),
        ({"t2c_tar_s": 10.0}, "t2c_tar_s", ts.RULE_T2C_OVER_HEADING),
        ({"dt_s": 0.2}, "dt_s", ts.RULE_STEP),
        ({"lambda_z": -0.1}, "lambda_z", ts.RULE_POSITIVE),
        ({"dt_s": float("nan")}, "dt_s", ts.RULE_POSITIVE),
    ],
)
def test_each_broken_rule_is_named(change: dict, parameter: str, rule: str) -> None:
    with pytest.raises(ts.TimescaleError) as info:
        ts.check_timescales(**{**GOOD, **change})
    assert info.value.parameter == parameter and info.value.rule == rule
    assert parameter in str(info.value) and rule in str(info.value)


def test_fastest_rate_sets_the_step_limit() -> None:
    with pytest.raises(ts.TimescaleError, match="c_v_obs"):
        ts.check_timescales(**{**GOOD, "c_v_obs": 4.0})
    ts.check_timescales(**{**GOOD, "c_v_obs": 4.0, "dt_s": 0.05})
