"""Contacts from OBSTACLE_DISTANCE sectors with closing speeds (autopilot.proximity), and how the
controller weighs their repellers (heading.approach_weight, FormationController)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import pytest

from autopilot.controller import ControllerParams, FormationController, Obstacle, OwnState, Target
from autopilot.dynamics.heading import approach_weight
from autopilot.formation import FormationRow
from autopilot.proximity import ContactTracker

INC = math.radians(5.0)


@dataclass(frozen=True)
class S:
    bearing_rad: float
    distance_m: float
    half_width_rad: float = INC / 2.0


def _cylinder(p_own, psi, centre, radius):
    """Hit sectors of a vertical cylinder as the SITL's 72-sector sensor sees it (centre rays)."""
    out = []
    for i in range(72):
        b = i * INC
        a = psi + b
        dx, dy = math.cos(a), math.sin(a)
        fx, fy = p_own[0] - centre[0], p_own[1] - centre[1]
        bq = fx * dx + fy * dy
        c = fx * fx + fy * fy - radius * radius
        disc = bq * bq - c
        if disc < 0.0:
            continue
        t = -bq - math.sqrt(disc)
        if 0.0 < t <= 100.0:
            out.append(S(b if b <= math.pi else b - 2 * math.pi, t))
    return out


def _fly(tracker, own_v, obj_v, t_end=6.0, dt=0.5, psi=0.0):
    p_own, p_obj = [0.0, 0.0], [40.0, 10.0]
    contacts = []
    t = 0.0
    while t <= t_end:
        contacts = tracker.update(t, (*p_own, 0.0), psi, _cylinder(p_own, psi, p_obj, 3.0))
        for k in range(2):
            p_own[k] += own_v[k] * dt
            p_obj[k] += obj_v[k] * dt
        t += dt
    return contacts


def test_a_static_obstacle_ahead_closes_at_the_own_speed_along_the_line_of_sight() -> None:
    contacts = _fly(ContactTracker(), (2.5, 0.0), (0.0, 0.0))
    assert len(contacts) == 1
    c = contacts[0]
    # line of sight about 15-20 deg off the track while approaching: closing ~ 2.5 cos(los)
    assert 2.0 < c.closing_mps < 2.6


def test_a_mate_flying_alongside_does_not_close() -> None:
    contacts = _fly(ContactTracker(), (2.5, 0.0), (2.5, 0.0))
    assert len(contacts) == 1
    assert abs(contacts[0].closing_mps) < 0.05


def test_an_airship_coming_head_on_closes_at_the_sum_of_the_speeds() -> None:
    contacts = _fly(ContactTracker(), (2.0, 0.0), (-2.0, 0.0), t_end=4.0)
    assert contacts[0].closing_mps > 3.0


def test_first_sight_has_no_closing_speed_and_two_objects_are_two_contacts() -> None:
    tr = ContactTracker()
    sectors = _cylinder((0, 0), 0.0, (40.0, 10.0), 3.0) + _cylinder((0, 0), 0.0, (-30.0, -30.0), 3.0)
    contacts = tr.update(0.0, (0.0, 0.0, 0.0), 0.0, sectors)
    assert len(contacts) == 2
    assert all(c.closing_mps is None for c in contacts)
    assert sorted(round(c.range_m) for c in contacts) == sorted(
        [round(math.hypot(40, 10) - 3), round(math.hypot(30, 30) - 3)]
    )


def test_a_contact_across_the_seam_behind_is_one_contact() -> None:
    sectors = _cylinder((0, 0), 0.0, (-30.0, 0.0), 4.0)
    assert any(s.bearing_rad > 0 for s in sectors) and any(s.bearing_rad < 0 for s in sectors)
    assert len(ContactTracker().update(0.0, (0.0, 0.0, 0.0), 0.0, sectors)) == 1


@pytest.mark.parametrize(
    "closing, d, w",
    [(None, 50.0, 1.0), (0.0, 50.0, 0.0), (0.1, 50.0, 0.0), (0.4, 50.0, 0.5), (2.5, 50.0, 1.0),
     (-1.0, 5.0, 1.0), (0.0, 19.9, 1.0)],
)
def test_approach_weight(closing, d, w) -> None:
    assert approach_weight(closing, d, 20.0, 0.2, 0.6) == pytest.approx(w)


def _heading_rate(obstacle: Obstacle) -> float:
    lead = FormationController(FormationRow(0, 5.0, 0.0, 30.0), ControllerParams(noise_q_rad2ps=0.0), 1)
    own = OwnState((0.0, 0.0, -30.0), 0.0, 2.5, 30.0)
    target = Target((1000.0, 0.0, -30.0))
    lead.step(0.1, own, target, [obstacle])
    return lead.state.psi_d_rad / 0.1


def test_a_mate_alongside_leaves_the_heading_alone_a_static_one_turns_it() -> None:
    # an object 22 deg right of the nose, 45 m clearance: the Gaussian tail of its repeller
    static = Obstacle.seen(math.radians(22.0), 55.0, 2.0)
    alongside = Obstacle.seen(math.radians(22.0), 55.0, 2.0, closing_mps=0.0)
    closing = Obstacle.seen(math.radians(22.0), 55.0, 2.0, closing_mps=2.5)
    assert _heading_rate(static) < -1e-3          # turned left, away
    assert _heading_rate(alongside) == pytest.approx(0.0, abs=1e-12)
    assert _heading_rate(closing) == pytest.approx(_heading_rate(static))
