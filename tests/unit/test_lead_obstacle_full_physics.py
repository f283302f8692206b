"""Flight card (in process, full 6-DOF physics): the lead reaches a target behind an obstacle
without touching it, in wind and Dryden turbulence (issue 4).

The lead's FormationController (attractor dynamics: target attractor, obstacle repeller) steps
every 0.1 s like the onboard module; the airship's low-level control tracks its references.
Clearance is measured from the hull's centre to the obstacle surface minus the hull's half
length, i.e. the hull itself never touches.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from airship_sitl.airship import Airship
from airship_sitl.control.references import HeadingSpeedAltitude
from airship_sitl.environment.config import WindConfig, build_environment
from autopilot.controller import FormationController, Obstacle, OwnState, Target
from autopilot.formation import FormationRow

HALF_HULL_M = 10.5 / 2.0


def _own(ship: Airship) -> OwnState:
    s = ship.state
    psi = float(s.rpy_rad[2])
    u = s.v_ned_mps[0] * math.cos(psi) + s.v_ned_mps[1] * math.sin(psi)
    return OwnState(tuple(s.p_ned_m), psi, u, s.h_up_m, tuple(s.v_ned_mps))


@pytest.mark.parametrize("east_m", [5.0, -5.0], ids=["obstacle-right", "obstacle-left"])
def test_lead_reaches_target_behind_obstacle_without_touching_it(as800, east_m) -> None:
    wind, dist = build_environment(WindConfig(W20_mps=1.0, from_deg=0.0, turbulence="dryden", seed=8),
                                   1, as800.tau_max)
    ship = Airship(as800, p0_ned_m=(0.0, 0.0, -30.0), wind=wind, disturbance=dist)
    lead = FormationController(FormationRow(0, 5.0, 0.0, 30.0), airship_id=1)
    obstacle_ne, radius = (250.0, east_m), 15.0
    target = Target((500.0, 0.0, -30.0), final=True)
    obstacle = Obstacle.at((obstacle_ne[0], obstacle_ne[1], -30.0), radius)
    clearance, d_target, east_at_obstacle = [], [], None
    for k in range(int(400 / 0.1)):
        r = lead.step(0.1, _own(ship), target, [obstacle])
        ref = HeadingSpeedAltitude(r.psi_d_rad, r.u_d_mps, r.h_d_up_m, r.r_ff_radps, r.u_dot_ff_mps2, r.h_dot_ff_mps)
        for _ in range(5):
            s = ship.step(ref)
        p = s.p_ned_m
        clearance.append(math.hypot(p[0] - obstacle_ne[0], p[1] - obstacle_ne[1]) - radius - HALF_HULL_M)
        d_target.append(math.hypot(p[0] - 500.0, p[1]))
        if east_at_obstacle is None and p[0] >= obstacle_ne[0]:
            east_at_obstacle = float(p[1])
    assert min(clearance) > 0.0, f"hull touched the obstacle: clearance {min(clearance):.1f} m"
    # Reaches its stop point (its row's 5 m short) within 5 m. Holding it afterwards is the
    # vehicle's Hold (autopilot.module sends it at the final waypoint), not this regime's: with
    # the speed goal at zero the controller alone wanders +-20 m in the wind.
    assert min(d_target) < 5.0 + 5.0
    # The obstacle stood on the direct path; abeam of it the lead was clear of it to one side
    # (which side is the dynamics' choice: with the centre 5 m left it went round the left, wide).
    assert east_at_obstacle is not None
    assert abs(east_at_obstacle - east_m) > radius + HALF_HULL_M
