"""Per-airship formation controller: integrates the attractor dynamics (autopilot.dynamics) and
returns heading / speed / altitude references for the vehicle's low-level control.

No I/O: the caller (the MAVLink/Zenoh process) measures, calls ``step`` at its own rate with sim
time increments, and sends the references. The controller holds only its dynamical state: the
behavioural variables psi_d (rad), v (m/s) and h_d (m, up) of the paper's eq. 15.

Frames and units: local NED anchored at the scenario origin, positions p_ned_m = (north, east,
down) in m, yaw clockwise from north in rad, h_up_m = -down, speeds in m/s.

Per step:
- lead (its row has leader 0; pass a Target): d psi/dt = f_tar + sum f_obs (+ noise),
  dv/dt = g_obs + g_tar with V_tar stopping d_stop short of the target,
  dh/dt = -lambda_z (h - h_form);
- follower (pass its leader's LeaderState): d psi/dt = f_col | f_oblique (line = oblique at
  +-90 deg) + sum f_obs (+ noise), dv/dt = g_obs + g_form with v_d,form from eq. 18 corrected
  (column, oblique) or eq. 25 reconstructed (line), dh/dt = -lambda_z (h - (h_leader + dh)).
- Followers, beyond the paper (docs/attractor_dynamics.md section 4): the formation attractor is
  evaluated at the leader's bearing and distance anticipated ``anticipation_s`` ahead (damping;
  the column / oblique speed law at the anticipated distance as well),
  column and oblique bearings count ``bearing_gain`` times more, and in turns the attractor is
  turned by the heading offset of the formation place and moves at the leader's (filtered) yaw
  rate.
- Obstacles: whatever the caller passes (fixed obstacles and the other airships). The own leader
  is added as a repeller only when closer than ``leader_avoid_ratio`` * l_d or when it flies
  toward the follower (|psi_j - gamma| > 90 deg, the follower is ahead of it), so it does not push
  the follower off its formation place but a collision with it is still avoided.
- ``leader_or_target = None`` holds the current heading and speed (obstacles still repel): the
  lead without a target, a follower that has lost its leader.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from typing import Any, NamedTuple, Union

from autopilot.dynamics import altitude as alt
from autopilot.dynamics import heading as hd
from autopilot.dynamics import speed as sp
from autopilot.dynamics.timescales import DEFAULT_SEPARATION, DEFAULT_STEP_RATIO, check_timescales
from airship_common.navigation import ground_speed_band
from autopilot import ground_frame as gf
from autopilot.estimation import CourseTracker, WindEstimator
from autopilot.formation import FormationMatrix, FormationRow
from autopilot.states import (FormationReferences, LeaderState, Obstacle, OwnState,  # noqa: F401
                              ParameterError, Target)

STEER_FRAMES = ("course", "heading")
PLACE_REFERENCES = ("formation", "course", "heading")


@dataclass(frozen=True)
class ControllerParams:
    """Parameters of the attractor dynamics (note section 5; airship values are the note's
    suggestions, tuned so the time-scale rules hold with margin 2 and dt = 0.1 s). Speed, yaw-rate
    and climb limits default to the AS800 model (configs/airships/as800.yaml: u_max 4 m/s, 6 deg/s,
    1.5 m/s; scenarios cruise at 2.5 m/s). Rates in 1/s, times in s, distances in m, speeds in
    m/s, angles in rad.

    dt_s: largest integration step; longer ``step`` calls are split into sub-steps.
    lambda_tar: lead target attractor strength (tau_tar = 12.5 s).
    lambda_col, lambda_obl: column / oblique (and line) attractor strengths (tau = 4 s and 2 s;
        the oblique relaxes at lambda_obl/sqrt(2) = 0.35 1/s at l = l_d).
    mu_per_l_d: oblique distance scale mu = mu_per_l_d * l_d (eq. 22; the note's 0.1 l_d makes the
        line's distance loop v/(2 mu) = 0.42 1/s at 2.5 m/s, faster than the airship turns;
        0.25 l_d gives 0.17 1/s, half the oblique heading rate).
    beta1: lambda_obs,max, repeller strength at contact (tau_obs,min = 1 s; 2 x lambda_obl).
    beta2_m: decay length of repeller strength with clearance (IECON eq. 2).
    obstacle_range_m: d_max, repellers beyond this clearance are off.
    r_airship_m: own hull half-width, added to obstacle clearance and width (IECON eq. 3).
    obstacle_margin_m: extra safety margin added to r_airship_m for repellers; without it the
        target attractor opens gaps narrower than the airship (see tests and docs).
    noise_q_rad2ps: heading noise intensity Q (rad^2/s); per step the state moves sqrt(Q dt) xi.
    r_max_radps: limit on d psi_d/dt.
    heading_leash_rad: psi_d is kept within this angle of the measured heading, so the reference
        does not run away from an airship that turns slower than the dynamics.
    leader_avoid_ratio: the own leader repels when closer than this fraction of l_d (and whenever
        it flies toward the follower).
    c_v_obs, c_v_tar, c_v_form: path-speed relaxation rates of the obstacle, target and formation
        regimes (IECON eq. 9).
    sigma_v_mps: Gaussian window of the speed terms; None = plain linear relaxation (note 2.3).
    alpha_sharpness: c of alpha = atan(c U / U_scale)/pi.
    t2c_obs_s, t2c_tar_s: times to contact for V_obs = d/T2c and V_tar = (d - d_stop)/T2c.
    t2c_form_s: T2c of the follower speed law (eq. 18): 12 s, for the range loop to reject the
        lead's sideways weave in turbulence (20 s left paper_fig8 at 5.2 %; 12 s: 4.75 %).
    k_v: line-formation acceleration gain K_v (eq. 25); needs K_v <= v_max/v_cruise - 1.
    v_min_mps, v_max_mps: airship speed limits; v_cruise_mps: the lead's top speed, below v_max so
        followers can catch up.
    lambda_z: altitude attractor strength (eq. 16); h_dot_max_mps: limit on d h_d/dt.
    separation, step_ratio: minimum ratios of the time-scale rules (dynamics.timescales).
    anticipation_s: followers evaluate their formation attractor at the leader's bearing and
        distance anticipated this far ahead from the relative ground velocity (the formation turn
        taken out; heading.anticipated_geometry): the damping of the loop heading -> sideways
        motion -> distance/bearing -> heading, which the airship's heading lag leaves without
        phase margin. The column / oblique speed law (eq. 18) takes the anticipated distance too:
        its (l_a - l_d)/T2c then holds t_a/T2c of the range rate, the damping of the loop
        speed -> distance, which the airship's surge lag left ringing (paper_fig6: a column
        follower behind an oblique one swung +-3 % of l_d with a 50 s period and was still 5.7 %
        off when judging began; 4.6 % with it). 0 = the paper's measured gamma, l.
    leader_rate_tau_s: time constant (s) of the low-pass on LeaderState.r_radps (turbulence makes
        the leader's yaw rate jitter by ~0.003 rad/s); the filtered rate feeds the turn terms.
    bearing_gain: column / oblique followers steer by (1 + bearing_gain) times their bearing
        error (heading.stiffened_bearing); 0 = eq. 17/19-24 alone.
    bearing_ref_m: formation distance (m) beyond which the stiffening grows with l_d so the
        sideways loop keeps the rate (1 + bearing_gain) v / bearing_ref_m (heading.bearing_stiffness).
    approach_always_m, approach_ignore_mps, approach_full_mps: an obstacle with a measured closing
        speed (Obstacle.closing_mps) repels fully within approach_always_m (m) of clearance, and
        beyond it in proportion to how fast it approaches: not below approach_ignore_mps, fully
        above approach_full_mps (m/s) (heading.approach_weight); formation mates flying alongside
        do not push the follower off its place.
    place_sigma: width of heading.place_proximity (rad of bearing error, and fraction of l_d of
        distance error): the turn terms and bearing_gain act near the formation place only.
    wind_tau_s: time constant (s) of the low-pass on the wind estimate (OwnState.wind_ne_mps);
        the mean wind matters for the turn offset, gusts are left to the feedback.
    pass_side_gain: after a formation switch, until the follower first comes near its new place
        (place_proximity >= transit_done_proximity), each sensed obstacle nearer than the place
        has its repeller moved by up to pass_side_gain * (1 - place_proximity) times its width
        away from the place's side, for headings near the obstacle's direction
        (heading.place_side_repeller), so the follower passes the mates in its way on the side
        of its place whatever its heading at the switch; 0 = the paper's repellers throughout.
    pass_side_full_m: clearance (m) below which that shift fades out linearly toward contact,
        and the margin (m) by which an obstacle must be nearer than the place to be in the way
        (heading.pass_side_weight).
    transit_done_proximity: place_proximity at which a follower has arrived after a switch.
    steer: "course" (default): the behavioural variable psi of eq. 15 is the ground course chi
        and the references are turned into a heading and a forward speed with the wind triangle
        (autopilot.ground_frame, docs/attractor_dynamics.md section 4.3); "heading": the paper's
        heading, wind left to the feedback.
    place_reference: what a follower's formation place is laid out on: "formation" (default),
        the formation's course, the lead's track passed down the leader chain
        (LeaderState.formation_course_rad; the leader's ground course where it is not given), so
        the formation over ground has the shape of its matrix in a crosswind and a follower's
        place does not swing with its leader's corrections; "course", the leader's own ground
        course; "heading", the leader's heading as in the paper (in a crosswind the formation
        turns by the crab angle). With steer "heading" only "heading" applies.
    lambda_path: strength (1/s) of the lead's target attractor when a path follower gives it a
        course (Target.course_rad); its turns are planned by the path, not limited by lambda_tar.
    v_a_min_mps: with steer "course", the least airspeed (m/s) along the course: no reference
        asks an airship to drift with the wind slower than it flies through the air.
    v_reserve_mps: with steer "course", the lead keeps this much airspeed (m/s) below v_max_mps
        for its followers to catch up with: its ground speed is lowered where the wind would
        take it.
    leader_course_tau_s: time constant (s) of the follower's estimate of its leader's ground
        course (autopilot.estimation.CourseTracker).
    mate_always_m: for the lead, a formation mate (Obstacle.mate) repels fully only within this
        clearance (m), in place of approach_always_m: keeping its place is the follower's job,
        and mates abreast at 30 m pushed the lead off its leg.
    a_lead_max_mps2: the lead's speed reference rises at most this fast (m/s^2; not in the
        paper, whose c_v_tar lets it accelerate as fast as its thrust allows): followers that
        must turn onto the course before they can follow (setting out from station keeping in a
        crosswind, out of a corner) keep up with it.
    """

    dt_s: float = 0.1
    lambda_tar: float = 0.08
    lambda_col: float = 0.25
    lambda_obl: float = 0.5
    mu_per_l_d: float = 0.25
    beta1: float = 1.0
    beta2_m: float = 30.0
    obstacle_range_m: float = 100.0
    r_airship_m: float = 5.0
    obstacle_margin_m: float = 3.0
    noise_q_rad2ps: float = 1e-4
    r_max_radps: float = math.radians(6.0)
    heading_leash_rad: float = math.radians(45.0)
    leader_avoid_ratio: float = 0.5
    c_v_obs: float = 2.0
    c_v_tar: float = 0.4
    c_v_form: float = 1.0
    sigma_v_mps: float | None = None
    alpha_sharpness: float = 100.0
    t2c_obs_s: float = 10.0
    t2c_tar_s: float = 40.0
    t2c_form_s: float = 12.0
    k_v: float = 0.6
    v_min_mps: float = 0.0
    v_max_mps: float = 4.0
    v_cruise_mps: float = 2.5
    lambda_z: float = 0.1
    h_dot_max_mps: float = 1.5
    separation: float = DEFAULT_SEPARATION
    step_ratio: float = DEFAULT_STEP_RATIO
    anticipation_s: float = 4.0
    leader_rate_tau_s: float = 5.0
    bearing_gain: float = 1.0
    bearing_ref_m: float = 30.0
    approach_always_m: float = 20.0
    approach_ignore_mps: float = 0.2
    approach_full_mps: float = 0.6
    place_sigma: float = 0.35
    wind_tau_s: float = 10.0
    pass_side_gain: float = 1.0
    pass_side_full_m: float = 10.0
    transit_done_proximity: float = 0.5
    steer: str = "course"
    place_reference: str = "formation"
    lambda_path: float = 0.25
    v_a_min_mps: float = 0.5
    v_reserve_mps: float = 0.6
    leader_course_tau_s: float = 3.0
    mate_always_m: float = 10.0
    a_lead_max_mps2: float = 0.05

    def __post_init__(self) -> None:
        for name, allowed in (("steer", STEER_FRAMES), ("place_reference", PLACE_REFERENCES)):
            if getattr(self, name) not in allowed:
                raise ParameterError(name, f"{getattr(self, name)!r} is not one of {allowed}")
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in ("steer", "place_reference"):
                continue
            if f.name == "sigma_v_mps" and value is None:
                continue
            if (
                isinstance(value, bool)
                or not isinstance(value, (int, float))
                or not math.isfinite(value)
            ):
                raise ParameterError(f.name, f"{value!r} is not a finite number")
        positive = [
            f.name
            for f in fields(self)
            if f.name
            not in (
                "steer",
                "place_reference",
                "v_min_mps",
                "noise_q_rad2ps",
                "obstacle_margin_m",
                "k_v",
                "sigma_v_mps",
                "anticipation_s",
                "bearing_gain",
                "pass_side_gain",
            )
        ]
        for name in positive:
            if getattr(self, name) <= 0.0:
                raise ParameterError(name, f"{getattr(self, name)!r} must be > 0")
        for name in (
            "v_min_mps",
            "noise_q_rad2ps",
            "obstacle_margin_m",
            "k_v",
            "anticipation_s",
            "bearing_gain",
            "pass_side_gain",
        ):
            if getattr(self, name) < 0.0:
                raise ParameterError(name, f"{getattr(self, name)!r} must be >= 0")
        if self.sigma_v_mps is not None and self.sigma_v_mps <= 0.0:
            raise ParameterError("sigma_v_mps", f"{self.sigma_v_mps!r} must be > 0 or None")
        if not self.v_min_mps < self.v_cruise_mps <= self.v_max_mps:
            raise ParameterError(
                "v_cruise_mps",
                f"need v_min_mps < v_cruise_mps <= v_max_mps, got "
                f"{self.v_min_mps} < {self.v_cruise_mps} <= {self.v_max_mps}",
            )
        if self.v_cruise_mps * (1.0 + self.k_v) > self.v_max_mps * (1.0 + 1e-9):
            raise ParameterError(
                "k_v",
                f"line speed v_cruise (1 + K_v) = {self.v_cruise_mps * (1 + self.k_v):.6g} "
                f"exceeds v_max_mps = {self.v_max_mps} (need K_v <= v_max/v_cruise - 1)",
            )
        if self.approach_full_mps <= self.approach_ignore_mps:
            raise ParameterError(
                "approach_full_mps",
                f"{self.approach_full_mps} must exceed approach_ignore_mps = "
                f"{self.approach_ignore_mps}",
            )
        if self.transit_done_proximity >= 1.0:
            raise ParameterError(
                "transit_done_proximity", f"{self.transit_done_proximity} must be < 1"
            )
        if self.heading_leash_rad > math.pi:
            raise ParameterError("heading_leash_rad", f"{self.heading_leash_rad} > pi")
        check_timescales(
            dt_s=self.dt_s,
            lambda_obs=self.beta1,
            lambda_col=self.lambda_col,
            lambda_obl=self.lambda_obl,
            lambda_tar=self.lambda_tar,
            c_v_obs=self.c_v_obs,
            c_v_form=self.c_v_form,
            c_v_tar=self.c_v_tar,
            lambda_z=self.lambda_z,
            t2c_obs_s=self.t2c_obs_s,
            t2c_form_s=self.t2c_form_s,
            t2c_tar_s=self.t2c_tar_s,
            separation=self.separation,
            step_ratio=self.step_ratio,
        )

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> ControllerParams:
        """From a YAML mapping. Angles may be given in degrees with a ``_deg`` suffix instead of
        ``_rad`` (heading_leash_deg). Unknown keys raise ParameterError naming them; rule
        violations raise ParameterError or TimescaleError naming the parameter."""
        names = {f.name for f in fields(cls)}
        kwargs: dict[str, Any] = {}
        for key, value in values.items():
            if not isinstance(key, str):
                raise ParameterError(str(key), "parameter names are strings")
            if key.endswith("_deg") and key[:-4] + "_rad" in names:
                name = key[:-4] + "_rad"
                if name in values:
                    raise ParameterError(key, f"give either {key} or {name}")
                try:
                    kwargs[name] = math.radians(float(value))
                except (TypeError, ValueError):
                    raise ParameterError(key, f"{value!r} is not a number") from None
            elif key in names:
                kwargs[key] = value
            else:
                raise ParameterError(key, f"unknown parameter; known: {sorted(names)}")
        return cls(**kwargs)


@dataclass
class ControllerState:
    """The behavioural variables (eq. 15): psi_d_rad (rad), v_mps (m/s), h_d_up_m (m, up)."""

    psi_d_rad: float
    v_mps: float
    h_d_up_m: float


LeaderOrTarget = Union[LeaderState, Target, None]  # noqa: UP007 (runtime alias, Python 3.10 safe)


@dataclass
class FormationController:
    """Attractor-dynamics formation controller of one airship.

    ``row`` is this airship's formation-matrix row (lead: leader 0, l_d_m = stop distance, dh_m =
    formation altitude). The dynamical state starts from the first measured OwnState and
    survives ``set_row`` (formation switches are continuous)."""

    row: FormationRow
    params: ControllerParams = field(default_factory=ControllerParams)
    airship_id: int | None = None
    _state: ControllerState | None = field(default=None, init=False, repr=False)
    _r_j_radps: float | None = field(default=None, init=False, repr=False)
    _wind_ne_mps: tuple[float, float] | None = field(default=None, init=False, repr=False)
    _in_transit: bool = field(default=False, init=False, repr=False)
    _wind: WindEstimator = field(default_factory=WindEstimator, init=False, repr=False)
    _leader_course: CourseTracker = field(default_factory=CourseTracker, init=False, repr=False)
    footprint_m: tuple[float, float] = field(default=(0.0, 0.0), init=False)
    """The lead's formation's reach (m) to its left and right beyond the lead: obstacles are
    passed on the side that keeps the formation clear (heading.footprint_repeller); set by the
    caller from the formation flown (turn_plan.formation_offsets)."""
    _frame_wind_ne_mps: tuple[float, float] | None = field(default=None, init=False, repr=False)
    _v_lo_mps: float = field(default=0.0, init=False, repr=False)
    _v_hi_mps: float = field(default=math.inf, init=False, repr=False)

    def __post_init__(self) -> None:
        self.row.validate(self.airship_id if self.airship_id is not None else -1)
        self._wind = WindEstimator(self.params.wind_tau_s)
        self._leader_course = CourseTracker(self.params.leader_course_tau_s)
        self._v_lo_mps, self._v_hi_mps = self.params.v_min_mps, self.params.v_max_mps

    @classmethod
    def for_airship(
        cls, matrix: FormationMatrix, airship_id: int, params: ControllerParams | None = None
    ) -> FormationController:
        """Controller for airship_id with its row of the formation matrix."""
        return cls(matrix.row(airship_id), params or ControllerParams(), airship_id)

    @property
    def state(self) -> ControllerState | None:
        """A copy of the dynamical state (None before the first step)."""
        if self._state is None:
            return None
        return ControllerState(self._state.psi_d_rad, self._state.v_mps, self._state.h_d_up_m)

    def set_row(self, row: FormationRow) -> None:
        """Switch formation (new row); the dynamical state is kept. A follower whose row changes
        is in transit to its new place until it first comes near it (ControllerParams
        pass_side_gain)."""
        row.validate(self.airship_id if self.airship_id is not None else -1)
        if row != self.row:
            self._in_transit = not row.is_lead
        if row.leader_id != self.row.leader_id:
            self._leader_course.reset()   # another airship's course
        self.row = row

    @property
    def in_transit(self) -> bool:
        """True from a formation switch that changed this follower's row until it first came
        near its new place."""
        return self._in_transit

    def reset(self) -> None:
        """Forget the dynamical state; the next step starts from the measured state."""
        self._state = None
        self._r_j_radps = None
        self._wind_ne_mps = None
        self._in_transit = False
        self._wind.reset()
        self._leader_course.reset()

    @property
    def wind_ne_mps(self) -> tuple[float, float] | None:
        """The wind estimate in use (m/s, north/east): the vehicle's (OwnState.vehicle_wind_ne_mps), or
        the controller's own (autopilot.estimation, eq. 11); None before either came."""
        return self._wind_ne_mps

    def step(
        self,
        dt_s: float,
        own: OwnState,
        leader_or_target: LeaderOrTarget,
        obstacles: Sequence[Obstacle] = (),
        noise: float = 0.0,
    ) -> FormationReferences:
        """Advance the dynamics by dt_s (s, sim time) and return the references.

        own: measured own state. leader_or_target: a Target for the lead, the leader's LeaderState
        for a follower, or None (hold heading and speed). obstacles: fixed obstacles and the other
        airships. noise: a standard-normal sample for the heading's stochastic force (0 for a
        deterministic step)."""
        if (
            isinstance(dt_s, bool)
            or not isinstance(dt_s, (int, float))
            or not math.isfinite(dt_s)
            or dt_s <= 0.0
        ):
            raise ParameterError("dt_s", f"{dt_s!r} must be a finite number > 0")
        if self.row.is_lead and isinstance(leader_or_target, LeaderState):
            raise TypeError("the lead airship is given a LeaderState; it needs a Target (or None)")
        if not self.row.is_lead and isinstance(leader_or_target, Target):
            raise TypeError(
                "a follower is given a Target; it needs its leader's LeaderState (or None)"
            )
        p = self.params
        self._wind_ne_mps = self._wind.update(dt_s, own.v_ned_mps or (0.0, 0.0, 0.0), own.psi_rad,
                                              own.airspeed_mps if own.v_ned_mps else None)
        if own.vehicle_wind_ne_mps is not None:
            self._wind_ne_mps = own.vehicle_wind_ne_mps   # the vehicle knows its wind better
        if p.steer == "heading" or own.v_ned_mps is None:
            self._v_lo_mps, self._v_hi_mps = p.v_min_mps, p.v_max_mps
            self._frame_wind_ne_mps = self._wind_ne_mps
            return self._step_dynamics(dt_s, own, leader_or_target, obstacles, noise)
        self._frame_wind_ne_mps = None   # over ground the wind is not in the formation terms
        return self._step_over_ground(dt_s, own, leader_or_target, obstacles, noise)

    def _step_over_ground(
        self,
        dt_s: float,
        own: OwnState,
        leader_or_target: LeaderOrTarget,
        obstacles: Sequence[Obstacle],
        noise: float,
    ) -> FormationReferences:
        """steer = "course": the dynamics in course space, references through the wind triangle
        (autopilot.ground_frame)."""
        p = self.params
        w = self._wind_ne_mps
        chi_state = None if self._state is None else self._state.psi_d_rad
        if chi_state is None:
            # Starting slow (from station keeping, heading into the wind): the course to start
            # from is the path's or the formation's, not the heading, which in a tailwind points
            # the opposite way and would turn the course state through 180 deg of drift.
            if isinstance(leader_or_target, Target):
                chi_state = leader_or_target.course_rad
            elif isinstance(leader_or_target, LeaderState):
                chi_state = leader_or_target.formation_course_rad
        own_g = gf.ground_own(own, chi_state)
        obstacles_g = gf.fixed_obstacles(own, obstacles)
        target = leader_or_target
        if (isinstance(target, LeaderState) and p.place_reference == "formation"
                and target.formation_course_rad is not None):
            self._leader_course.reset()
            target = gf.ground_leader(target, target.formation_course_rad,
                                      target.formation_rate_radps if target.r_radps is not None else None)
        elif isinstance(target, LeaderState) and p.place_reference != "heading":
            leader = target
            chi_j = self._leader_course.update(dt_s, leader.v_ned_mps[:2], leader.psi_rad)
            target = gf.ground_leader(leader, chi_j, None if leader.r_radps is None
                                      else self._leader_course.rate_radps)
        chi_band = own_g.psi_rad if chi_state is None else chi_state
        v_a_max = p.v_max_mps - (p.v_reserve_mps if self.row.is_lead else 0.0)
        w_n, w_e = (0.0, 0.0) if w is None else w
        self._v_lo_mps, self._v_hi_mps = ground_speed_band(chi_band, w_n, w_e, p.v_a_min_mps,
                                                           v_a_max)
        # Ground speeds: what the airspeed band makes good along the course, and no more than
        # v_max over ground either (the vehicle's forward-speed limit, tailwind or not).
        self._v_lo_mps = min(max(self._v_lo_mps, p.v_min_mps), p.v_max_mps)
        self._v_hi_mps = min(self._v_hi_mps, p.v_max_mps)
        # The leash is on the heading, after the triangle: a course the wind swings (a slow
        # airship blown off) is no sign that the hull turns slower than the dynamics.
        ref = self._step_dynamics(dt_s, own_g, target, obstacles_g, noise, leash=False)
        return gf.air_references(ref, w, p.v_a_min_mps, p.v_max_mps, p.v_max_mps, p.r_max_radps,
                                 own.psi_rad, p.heading_leash_rad)

    def _step_dynamics(
        self,
        dt_s: float,
        own: OwnState,
        leader_or_target: LeaderOrTarget,
        obstacles: Sequence[Obstacle],
        noise: float,
        leash: bool = True,
    ) -> FormationReferences:
        """One step of the attractor dynamics in the frame own and leader_or_target are given
        in (heading, or course space), speeds clipped to [_v_lo_mps, _v_hi_mps]; leash: keep
        the state within heading_leash_rad of own.psi_rad."""
        p = self.params
        v_lo, v_hi = self._v_lo_mps, self._v_hi_mps
        if self._state is None:
            self._state = ControllerState(own.psi_rad, sp.clip_speed(own.u_mps, v_lo, v_hi),
                                          own.h_up_m)
        s = self._state
        if isinstance(leader_or_target, LeaderState) and leader_or_target.r_radps is not None:
            r_meas = leader_or_target.r_radps
            if self._r_j_radps is None:
                self._r_j_radps = r_meas
            else:
                a = -math.expm1(-dt_s / p.leader_rate_tau_s)
                self._r_j_radps += a * (r_meas - self._r_j_radps)
        else:
            self._r_j_radps = None

        repellers, sides = self._repellers(
            own, leader_or_target, obstacles, self._transit(own, leader_or_target)
        )
        d_obs = min((r.d_m for r in repellers), default=math.inf)

        n_sub = max(1, math.ceil(dt_s / p.dt_s - 1e-9))
        h = dt_s / n_sub
        r_ff = v_dot = h_dot = 0.0
        for _ in range(n_sub):
            goal = self._goal(own, leader_or_target, s)
            reps = _placed(repellers, sides, s.psi_d_rad)
            r_ff = goal.heading_rate + hd.f_obs_sum(s.psi_d_rad, reps)
            r_ff = max(-p.r_max_radps, min(p.r_max_radps, r_ff))
            alpha = sp.speed_switch(
                hd.obstacle_potential(s.psi_d_rad, reps),
                hd.obstacle_potential_scale(reps),
                p.alpha_sharpness,
            )
            v_obs = (
                sp.obstacle_speed(d_obs, p.t2c_obs_s, goal.speed_mps)
                if repellers
                else goal.speed_mps
            )
            v_dot = sp.speed_rate(
                s.v_mps, v_obs, goal.speed_mps, alpha, p.c_v_obs, goal.c_v, p.sigma_v_mps
            )
            if self.row.is_lead:
                v_dot = min(v_dot, p.a_lead_max_mps2)
            h_dot = max(
                -p.h_dot_max_mps,
                min(
                    p.h_dot_max_mps,
                    alt.lead_altitude_rate(s.h_d_up_m, goal.h_goal_up_m, p.lambda_z),
                ),
            )
            s.psi_d_rad = hd.wrap(s.psi_d_rad + h * r_ff)
            s.v_mps = sp.clip_speed(s.v_mps + h * v_dot, goal.aligned * v_lo, v_hi)
            s.h_d_up_m += h * h_dot
        if noise != 0.0 and p.noise_q_rad2ps > 0.0:
            s.psi_d_rad = hd.wrap(
                s.psi_d_rad + hd.noise_increment(float(noise), p.noise_q_rad2ps, dt_s)
            )
        lead_angle = hd.wrap(s.psi_d_rad - own.psi_rad)
        if leash and abs(lead_angle) > p.heading_leash_rad:
            s.psi_d_rad = hd.wrap(own.psi_rad + math.copysign(p.heading_leash_rad, lead_angle))
        return FormationReferences(
            psi_d_rad=s.psi_d_rad,
            u_d_mps=s.v_mps,
            h_d_up_m=s.h_d_up_m,
            r_ff_radps=r_ff,
            h_dot_ff_mps=h_dot,
            u_dot_ff_mps2=v_dot,
        )

    # -- internals ------------------------------------------------------------------------------

    def _transit(
        self, own: OwnState, leader_or_target: LeaderOrTarget
    ) -> tuple[float, tuple[float, float]] | None:
        """(1 - place_proximity, the place's NED north/east) while the follower is in transit
        after a formation switch and has not yet come near its new place; None otherwise (and
        the transit ends when the follower is near its place)."""
        p, row = self.params, self.row
        if not self._in_transit or p.pass_side_gain <= 0.0:
            return None
        if not isinstance(leader_or_target, LeaderState):
            return None
        leader = leader_or_target
        near = hd.place_proximity(
            hd.bearing(own.p_ned_m, leader.p_ned_m),
            hd.horizontal_distance(own.p_ned_m, leader.p_ned_m),
            leader.psi_rad,
            row.l_d_m,
            row.dgamma_d_rad,
            p.place_sigma,
        )
        if near >= p.transit_done_proximity:
            self._in_transit = False
            return None
        place = hd.formation_place(leader.p_ned_m, leader.psi_rad, row.l_d_m, row.dgamma_d_rad)
        return p.pass_side_gain * (1.0 - near), place

    def _repellers(
        self,
        own: OwnState,
        leader_or_target: LeaderOrTarget,
        obstacles: Sequence[Obstacle],
        transit: tuple[float, tuple[float, float]] | None = None,
    ) -> tuple[list[hd.Repeller], list[tuple[float, float] | None]]:
        """The repellers of the obstacles and (if it comes at the follower or is too close) the
        own leader, and per repeller its pass side (psi_place rad, weight) for
        heading.place_side_repeller, or None: only the sensed obstacles get one, in transit."""
        p = self.params
        r_eff = p.r_airship_m + p.obstacle_margin_m
        reps = []
        sides: list[tuple[float, float] | None] = []
        if transit is not None:
            place = (transit[1][0], transit[1][1], 0.0)
            psi_place = hd.bearing(own.p_ned_m, place)
            d_place = hd.horizontal_distance(own.p_ned_m, place)
        ext_l, ext_r = self.footprint_m if self.row.is_lead else (0.0, 0.0)
        for obstacle in obstacles:
            psi_obs, d_c = obstacle.direction_and_distance(own)
            rep = hd.obstacle_repeller(
                psi_obs, d_c, obstacle.radius_m, r_eff, p.beta1, p.beta2_m, p.obstacle_range_m
            )
            if (ext_l > 0.0 or ext_r > 0.0) and not obstacle.mate:
                k = hd.static_ahead_weight(obstacle.closing_mps, own, psi_obs)
                if k > 0.0:
                    rep = hd.footprint_repeller(psi_obs, d_c, obstacle.radius_m, r_eff, k * ext_l,
                                                k * ext_r, p.beta1, p.beta2_m, p.obstacle_range_m)
            side = None
            if transit is not None:
                w_side = hd.pass_side_weight(transit[0], rep.d_m, d_c, d_place, p.pass_side_full_m)
                side = (psi_place, w_side) if w_side > 0.0 else None
            w = hd.approach_weight(
                obstacle.closing_mps,
                rep.d_m,
                p.mate_always_m if obstacle.mate else p.approach_always_m,
                p.approach_ignore_mps,
                p.approach_full_mps,
            )
            if rep.lambda_obs * w > 0.0:
                reps.append(rep._replace(lambda_obs=rep.lambda_obs * w))
                sides.append(side)
        if isinstance(leader_or_target, LeaderState):
            l = hd.horizontal_distance(own.p_ned_m, leader_or_target.p_ned_m)
            gamma = hd.bearing(own.p_ned_m, leader_or_target.p_ned_m)
            # In formation the leader flies away from its follower (|psi_j - gamma| <= 90 deg);
            # a leader coming at the follower, or one too close, is an obstacle.
            approaching = (
                math.cos(leader_or_target.psi_rad - gamma) < 0.0
                and leader_or_target.speed_mps > 0.0
            )
            if approaching or l < p.leader_avoid_ratio * self.row.l_d_m:
                rep = hd.obstacle_repeller(
                    gamma, l, p.r_airship_m, r_eff, p.beta1, p.beta2_m, p.obstacle_range_m
                )
                if rep.lambda_obs > 0.0:
                    reps.append(rep)
                    sides.append(None)
        return reps, sides

    def _goal(self, own: OwnState, leader_or_target: LeaderOrTarget, s: ControllerState) -> _Goal:
        p, row = self.params, self.row
        if isinstance(leader_or_target, Target):
            target = leader_or_target
            d_tar = hd.horizontal_distance(own.p_ned_m, target.p_ned_m)
            v_top = (
                p.v_cruise_mps
                if target.speed_mps is None
                else min(p.v_cruise_mps, target.speed_mps)
            )
            v_top = min(v_top, self._v_hi_mps)
            v_tar = sp.target_speed(d_tar, row.l_d_m, p.t2c_tar_s, v_top) if target.final else v_top
            if target.course_rad is None:
                psi_tar = hd.bearing(own.p_ned_m, target.p_ned_m)
                rate = hd.f_tar(s.psi_d_rad, psi_tar, p.lambda_tar)
            else:
                # A path follower's course: the fixed point moves along the path at its rate.
                rate = hd.f_tar(s.psi_d_rad, target.course_rad, p.lambda_path)
                rate += target.course_rate_radps
                # Turn first, then go: far off the path's course the speed goal drops (an
                # airship setting out across the wind would otherwise fly off sideways).
                aligned = sp.alignment_factor(s.psi_d_rad - target.course_rad)
                return _Goal(rate, aligned * v_tar, p.c_v_tar, row.dh_m, aligned)
            return _Goal(rate, v_tar, p.c_v_tar, row.dh_m)
        if isinstance(leader_or_target, LeaderState):
            leader = leader_or_target
            gamma = hd.bearing(own.p_ned_m, leader.p_ned_m)
            l = hd.horizontal_distance(own.p_ned_m, leader.p_ned_m)
            v_own = own.v_ned_mps or (
                own.u_mps * math.cos(own.psi_rad),
                own.u_mps * math.sin(own.psi_rad),
                0.0,
            )
            # The turn terms and the stiffening assume the follower is near its place (a rigid
            # formation); far from it (after a switch, behind a manoeuvring leader) they fade out.
            near = hd.place_proximity(
                gamma, l, leader.psi_rad, row.l_d_m, row.dgamma_d_rad, p.place_sigma
            )
            r_j = near * (0.0 if self._r_j_radps is None else self._r_j_radps)
            gamma_a, l_a = hd.anticipated_geometry(
                own.p_ned_m, leader.p_ned_m, v_own, leader.v_ned_mps, p.anticipation_s, r_j
            )
            delta = 0.0
            if row.kind != "line":
                delta = hd.place_heading_offset(
                    leader.psi_rad,
                    leader.v_ned_mps,
                    r_j,
                    row.l_d_m,
                    row.dgamma_d_rad,
                    self._frame_wind_ne_mps,
                )
                k_gamma = hd.bearing_stiffness(p.bearing_gain, row.l_d_m, p.bearing_ref_m)
                gamma_a = hd.stiffened_bearing(
                    gamma_a, leader.psi_rad, row.dgamma_d_rad, near * k_gamma
                )
            gamma_a += delta
            rate = hd.f_formation(
                s.psi_d_rad,
                gamma_a,
                l_a,
                row.l_d_m,
                row.dgamma_d_rad,
                p.lambda_col,
                p.lambda_obl,
                p.mu_per_l_d * row.l_d_m,
            ) + r_j  # the formation place turns with the leader: its attractor moves at r_j
            v_n, v_e = leader.v_ned_mps[0], leader.v_ned_mps[1]
            w_n, w_e = own.drift_ne_mps()
            if row.kind == "line":
                # Along-track ground speeds on the leader's axis (the formation is fixed to its heading).
                c, s_ = math.cos(leader.psi_rad), math.sin(leader.psi_rad)
                v_form = sp.line_speed(v_n * c + v_e * s_, gamma, leader.psi_rad, p.k_v) - (
                    w_n * c + w_e * s_
                )
                if leader.r_radps is not None:
                    v_form += sp.turn_speed_feedforward(r_j, row.l_d_m, row.dgamma_d_rad)
            else:
                course_j = math.atan2(v_e, v_n) if leader.speed_mps > 0.0 else leader.psi_rad
                v_form = sp.follower_speed(
                    leader.speed_mps,
                    l_a,
                    row.l_d_m,
                    gamma,
                    course_j,
                    row.dgamma_d_rad + delta,
                    p.t2c_form_s,
                    w_n * math.cos(gamma) + w_e * math.sin(gamma),
                )
            if p.steer == "course":
                # Turn first, then go: the speed laws assume the course at its attractor.
                if row.dgamma_d_rad == 0.0:
                    psi_star = gamma_a
                else:
                    psi_star = hd.oblique_attractor(gamma_a, l_a, row.l_d_m, row.dgamma_d_rad,
                                                    p.mu_per_l_d * row.l_d_m)
                if row.kind != "line":
                    # A leader behind: wait on the formation's course at the least speed.
                    w_b = hd.leader_behind_weight(gamma - leader.psi_rad, row.dgamma_d_rad)
                    if w_b > 0.0:
                        rate = (1.0 - w_b) * rate + w_b * (
                            hd.f_tar(s.psi_d_rad, leader.psi_rad, p.lambda_col) + r_j)
                        v_form = (1.0 - w_b) * v_form + w_b * self._v_lo_mps
                        psi_star = hd.wrap(psi_star + w_b * hd.wrap(leader.psi_rad - psi_star))
                aligned = sp.alignment_factor(s.psi_d_rad - psi_star)
            else:
                aligned = 1.0
            v_form = sp.clip_speed(aligned * v_form, aligned * self._v_lo_mps, self._v_hi_mps)
            return _Goal(
                rate, v_form, p.c_v_form, alt.follower_altitude_attractor(leader.h_up_m, row.dh_m),
                aligned,
            )
        c_v = p.c_v_tar if row.is_lead else p.c_v_form
        return _Goal(0.0, s.v_mps, c_v, s.h_d_up_m)


def _placed(
    repellers: list[hd.Repeller], sides: list[tuple[float, float] | None], psi: float
) -> list[hd.Repeller]:
    """The repellers at heading psi, each with a pass side erected where
    heading.place_side_repeller puts it (it depends on the heading)."""
    if not any(sides):
        return repellers
    return [
        r
        if side is None
        else r._replace(psi_obs=hd.place_side_repeller(psi, r.psi_obs, r.sigma, *side))
        for r, side in zip(repellers, sides)
    ]


class _Goal(NamedTuple):
    """Formation/target part of the dynamics at the current state: heading rate (rad/s), goal
    speed (m/s) with its relaxation rate (1/s), altitude attractor (m, up): the formation altitude
    for the lead (note 2.5), leader + dh for a follower (eq. 16 corrected), the current reference
    when holding. Its dynamics -lambda_z (h - h_goal) is lead_altitude_rate / follower_altitude_rate.
    aligned: speed.alignment_factor of the course state against the course the speed law
    assumes; below 1 the speed band's lower edge is lowered with it (toward 0: over ground an
    airship can always stop, heading into the wind, while its course turns) and the wind
    triangle lets it face the wind."""

    heading_rate: float
    speed_mps: float
    c_v: float
    h_goal_up_m: float
    aligned: float = 1.0
