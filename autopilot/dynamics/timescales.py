"""Time-scale rules that make the superposed attractor dynamics work (note 2.2, 3.3, 3.4, 3.6).

A fixed point x* of dx/dt = F(x) is an attractor when dF/dx(x*) < 0; its relaxation time is
tau = 1/|dF/dx(x*)|. The rules, as checks with a hard minimum ratio ``separation``:

1. obstacle faster than formation faster than target (heading):
   lambda_obs,max >= separation * max(lambda_col, lambda_obl)  (the strongest formation pull must
   lose against a close obstacle), and min(lambda_col, lambda_obl/sqrt 2) >= separation *
   lambda_tar (followers must keep up with the lead's turns; lambda_obl/sqrt 2 is the oblique
   attractor's rate at l = l_d, note 3.4).
2. speed relaxes faster than heading: c_v,obs >= separation * lambda_obs,max,
   c_v,form >= separation * max(lambda_col, lambda_obl), c_v,tar >= separation * lambda_tar.
3. time to contact longer than the heading relaxation time (IECON'98, note 2.2 and 3.3):
   T2c,obs >= separation / lambda_obs,max, T2c,form >= separation / lambda_form,slowest,
   T2c,tar >= separation / lambda_tar.
4. integration step well under the fastest relaxation time: dt <= tau_min / step_ratio
   (course rule of thumb 5 dt <= tau, note 2.2), over every rate above and lambda_z.

The note recommends ratios of about 5 (and 10-100 in the course code); ``separation`` = 2 is the
point below which the superposition visibly stops working, so it is the default hard limit.
"""

from __future__ import annotations

import math

DEFAULT_SEPARATION: float = 2.0
DEFAULT_STEP_RATIO: float = 5.0
_REL_TOL = 1e-9


class TimescaleError(ValueError):
    """A parameter breaks a time-scale rule; ``parameter`` and ``rule`` name them."""

    def __init__(self, parameter: str, rule: str, detail: str) -> None:
        self.parameter = parameter
        self.rule = rule
        super().__init__(f"{parameter}: {detail} (rule: {rule})")


RULE_POSITIVE = "rates, times and the step are finite and > 0"
RULE_OBSTACLE_OVER_FORMATION = "obstacle faster than formation (lambda_obs >> lambda_form)"
RULE_FORMATION_OVER_TARGET = "formation faster than target (lambda_form >> lambda_tar)"
RULE_SPEED_OVER_HEADING = "speed relaxes faster than heading (c_v >> lambda)"
RULE_T2C_OVER_HEADING = "time to contact longer than heading relaxation (T2c >> 1/lambda)"
RULE_STEP = "integration step well under the fastest relaxation time (dt <= tau_min / step_ratio)"


def relaxation_time(rate_per_s: float) -> float:
    """tau = 1 / |dF/dx| at the fixed point (s)."""
    return 1.0 / abs(rate_per_s)


def _at_least(parameter: str, value: float, bound: float, rule: str, what: str) -> None:
    if value < bound * (1.0 - _REL_TOL):
        raise TimescaleError(
            parameter, rule, f"{parameter} = {value:.6g} must be >= {bound:.6g} ({what})"
        )


def check_timescales(
    *,
    dt_s: float,
    lambda_obs: float,
    lambda_col: float,
    lambda_obl: float,
    lambda_tar: float,
    c_v_obs: float,
    c_v_form: float,
    c_v_tar: float,
    lambda_z: float,
    t2c_obs_s: float,
    t2c_form_s: float,
    t2c_tar_s: float,
    separation: float = DEFAULT_SEPARATION,
    step_ratio: float = DEFAULT_STEP_RATIO,
) -> None:
    """Raise TimescaleError naming the first parameter that breaks a rule (module docstring).
    Rates in 1/s, times in s. lambda_obs is beta1 = lambda_obs,max."""
    values = {
        "dt_s": dt_s,
        "lambda_obs": lambda_obs,
        "lambda_col": lambda_col,
        "lambda_obl": lambda_obl,
        "lambda_tar": lambda_tar,
        "c_v_obs": c_v_obs,
        "c_v_form": c_v_form,
        "c_v_tar": c_v_tar,
        "lambda_z": lambda_z,
        "t2c_obs_s": t2c_obs_s,
        "t2c_form_s": t2c_form_s,
        "t2c_tar_s": t2c_tar_s,
    }
    for name, value in values.items():
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
            raise TimescaleError(
                name, RULE_POSITIVE, f"{name} = {value!r} is not a finite number > 0"
            )

    form_fast = max(lambda_col, lambda_obl)
    form_slow = min(lambda_col, lambda_obl / math.sqrt(2.0))
    form_fast_name = "lambda_col" if lambda_col >= lambda_obl else "lambda_obl"

    _at_least(
        "lambda_obs",
        lambda_obs,
        separation * form_fast,
        RULE_OBSTACLE_OVER_FORMATION,
        f"{separation:g} x {form_fast_name} = {form_fast:.6g}",
    )
    slow_name = "lambda_col" if lambda_col <= lambda_obl / math.sqrt(2.0) else "lambda_obl"
    _at_least(
        slow_name,
        form_slow,
        separation * lambda_tar,
        RULE_FORMATION_OVER_TARGET,
        f"slowest formation rate {form_slow:.6g} vs {separation:g} x lambda_tar = {lambda_tar:.6g}",
    )

    _at_least(
        "c_v_obs",
        c_v_obs,
        separation * lambda_obs,
        RULE_SPEED_OVER_HEADING,
        f"{separation:g} x lambda_obs",
    )
    _at_least(
        "c_v_form",
        c_v_form,
        separation * form_fast,
        RULE_SPEED_OVER_HEADING,
        f"{separation:g} x {form_fast_name}",
    )
    _at_least(
        "c_v_tar",
        c_v_tar,
        separation * lambda_tar,
        RULE_SPEED_OVER_HEADING,
        f"{separation:g} x lambda_tar",
    )

    _at_least(
        "t2c_obs_s",
        t2c_obs_s,
        separation / lambda_obs,
        RULE_T2C_OVER_HEADING,
        f"{separation:g} x 1/lambda_obs",
    )
    _at_least(
        "t2c_form_s",
        t2c_form_s,
        separation / form_slow,
        RULE_T2C_OVER_HEADING,
        f"{separation:g} x slowest formation relaxation time {1.0 / form_slow:.6g} s",
    )
    _at_least(
        "t2c_tar_s",
        t2c_tar_s,
        separation / lambda_tar,
        RULE_T2C_OVER_HEADING,
        f"{separation:g} x 1/lambda_tar",
    )

    rates = {k: v for k, v in values.items() if not k.startswith(("dt", "t2c"))}
    fastest = max(rates, key=lambda k: rates[k])
    tau_min = relaxation_time(rates[fastest])
    if dt_s > tau_min / step_ratio * (1.0 + _REL_TOL):
        raise TimescaleError(
            "dt_s",
            RULE_STEP,
            f"dt_s = {dt_s:.6g} s must be <= {tau_min / step_ratio:.6g} s "
            f"(tau of {fastest} = {tau_min:.6g} s / {step_ratio:g})",
        )
