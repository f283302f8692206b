"""The attractor dynamics over ground: the paper's equations with the ground course as the
behavioural variable, and the wind triangle between them and the vehicle.

The paper's dynamics steer the heading psi (eq. 15). In a wind an airship moves over ground along
its course chi, crabbed by the wind, and every formation quantity (the leader's bearing gamma,
the distance l, the place, the mission's legs, the obstacles) is a ground quantity. So with
ControllerParams.steer = "course" the controller runs the same dynamics in course space:

- the own airship enters as its ground course chi = atan2(v_g) and its ground speed |v_g|
  (`ground_own`); its drift off the course is then zero by construction, the wind is not a
  disturbance of the formation terms;
- its leader enters with its estimated ground course chi_j and course rate (estimation.
  CourseTracker) in place of its heading and yaw rate when places follow the course
  (place_reference "course"), so the formation keeps the shape of its matrix over ground;
- sensed obstacles, seen relative to the heading, are fixed in NED first (`fixed_obstacles`);
- the dynamics' course chi_d and ground speed v go out as the heading and forward speed that make
  them good in the estimated wind (`air_references`, airship_common.navigation.wind_triangle),
  with the feed-forward rates carried through the triangle.

docs/attractor_dynamics.md section 4.3 has the measured effect.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Optional

from airship_common.navigation import wind_triangle, wrap_pi
from autopilot.dynamics.speed import alignment_factor
from autopilot.states import FormationReferences, LeaderState, Obstacle, OwnState

SLOW_MPS = 0.5
"""Below this ground speed (m/s) an airship's course is not measured: the controller's own course
state stands in for it."""

FF_STEP_S = 0.1
"""Time step (s) over which the feed-forward rates are carried through the wind triangle."""


def measured_course(own: OwnState, chi_state: Optional[float]) -> float:
    """The own ground course (rad): atan2 of the ground velocity; below SLOW_MPS the course
    state chi_state (the heading before the first step)."""
    v = own.v_ned_mps
    if v is not None and math.hypot(v[0], v[1]) >= SLOW_MPS:
        return math.atan2(v[1], v[0])
    return own.psi_rad if chi_state is None else chi_state


def ground_own(own: OwnState, chi_state: Optional[float]) -> OwnState:
    """The own state in course space: heading -> ground course, forward speed -> ground speed
    (nav. 13). Without a ground velocity the state is returned as it is (no course is known)."""
    if own.v_ned_mps is None:
        return own
    v = own.v_ned_mps
    return OwnState(own.p_ned_m, measured_course(own, chi_state), math.hypot(v[0], v[1]),
                    own.h_up_m, v, None)


def fixed_obstacles(own: OwnState, obstacles: Sequence[Obstacle]) -> list[Obstacle]:
    """Obstacles with NED centres: sensed ones (bearing relative to the heading) are placed with
    the measured heading, so they stay where they are when the controller works in course space."""
    out = []
    for ob in obstacles:
        if ob.p_ned_m is not None:
            out.append(ob)
            continue
        psi_obs, d = ob.direction_and_distance(own)
        p = (own.p_ned_m[0] + d * math.cos(psi_obs), own.p_ned_m[1] + d * math.sin(psi_obs),
             own.p_ned_m[2])
        out.append(Obstacle(radius_m=ob.radius_m, p_ned_m=p, closing_mps=ob.closing_mps, mate=ob.mate))
    return out


def ground_leader(leader: LeaderState, chi_j_rad: float, chi_rate_radps: Optional[float]
                  ) -> LeaderState:
    """The leader in course space: its heading -> its estimated ground course chi_j_rad, its yaw
    rate -> the course rate (None stays None)."""
    return LeaderState(leader.p_ned_m, chi_j_rad, leader.v_ned_mps, leader.h_up_m, chi_rate_radps)


def air_references(ref: FormationReferences, w_ne_mps: Optional[tuple[float, float]],
                   v_a_min_mps: float, v_a_max_mps: float, u_max_mps: float,
                   r_max_radps: float, heading_rad: Optional[float] = None,
                   leash_rad: float = math.pi) -> FormationReferences:
    """Course-space references (psi_d_rad = the course chi_d, u_d_mps = the ground speed v) ->
    the heading and forward speed that make them good in the wind w_ne_mps (nav. 14), the forward
    speed (over ground, along the heading) within [0, u_max_mps]; the heading rate (within
    +-r_max_radps) and the
    forward acceleration fed forward are the course-space ones carried FF_STEP_S through the
    triangle. No wind estimate: the wind is taken as zero.

    With the measured heading_rad, a heading more than leash_rad from it is held at leash_rad
    (the hull turns at its own rate) and the forward speed is then the asked ground velocity's
    component along that held heading (0 if it points away), weighed by
    speed.alignment_factor of the measured heading against the triangle's (0 from 90 deg):
    the body-x speed of the triangle's heading, flown along a heading up to 180 deg off it,
    drove the hull sideways through the air at 2 m/s while it turned."""
    w_n, w_e = (0.0, 0.0) if w_ne_mps is None else w_ne_mps
    now = wind_triangle(ref.psi_d_rad, ref.u_d_mps, w_n, w_e, v_a_min_mps, v_a_max_mps)
    ahead = wind_triangle(ref.psi_d_rad + FF_STEP_S * ref.r_ff_radps,
                          ref.u_d_mps + FF_STEP_S * ref.u_dot_ff_mps2, w_n, w_e, v_a_min_mps,
                          v_a_max_mps)
    u, u_ahead = (min(max(v.u_mps, 0.0), u_max_mps) for v in (now, ahead))
    psi = now.psi_rad
    if heading_rad is not None:
        off = wrap_pi(psi - heading_rad)
        if abs(off) > leash_rad:
            psi = wrap_pi(heading_rad + math.copysign(leash_rad, off))
            g_n = now.v_a_mps * math.cos(now.psi_rad) + w_n
            g_e = now.v_a_mps * math.sin(now.psi_rad) + w_e
            u = min(max(g_n * math.cos(psi) + g_e * math.sin(psi), 0.0), u_max_mps)
            # Turn first, then go, for the hull: driven at speed while it swings round, its
            # turn circle grew to 30 m at 3.5 m/s (a follower setting out downwind of a
            # tailwind hold looped 45 m past its place).
            u *= alignment_factor(off)
            u_ahead = u
    return FormationReferences(
        psi_d_rad=psi,
        u_d_mps=u,
        h_d_up_m=ref.h_d_up_m,
        r_ff_radps=max(-r_max_radps, min(r_max_radps, wrap_pi(ahead.psi_rad - now.psi_rad) / FF_STEP_S)),
        h_dot_ff_mps=ref.h_dot_ff_mps,
        u_dot_ff_mps2=(u_ahead - u) / FF_STEP_S,
    )
