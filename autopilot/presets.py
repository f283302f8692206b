"""The paper's formations as named presets (Sec. 3, Figs. 5-7), built as FormationMatrix.

Airship ids are 1..n, airship 1 is the lead. ``spacing_m`` is l_d of every follower,
``altitude_m`` the formation altitude (m, up) of the lead row, ``stop_distance_m`` the distance at
which the lead stops short of its final target, ``dh_step_m`` the altitude of every follower above
its own leader (m, positive = above; Fig. 7 D flies an oblique "at different altitudes").
Sides use the NED convention of autopilot.formation: dgamma > 0 = right of the leader.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from autopilot.formation import FormationMatrix, FormationRow

_RIGHT = 1.0
_LEFT = -1.0


def _lead(altitude_m: float, stop_distance_m: float) -> FormationRow:
    return FormationRow(0, float(stop_distance_m), 0.0, float(altitude_m))


def _check_n(n: int, minimum: int = 2) -> None:
    if isinstance(n, bool) or not isinstance(n, int) or n < minimum:
        raise ValueError(f"number of airships n = {n!r} must be an integer >= {minimum}")


def _side_sign(side: str) -> float:
    if side == "right":
        return _RIGHT
    if side == "left":
        return _LEFT
    raise ValueError(f"side = {side!r} must be 'right' or 'left'")


def _two_arms(
    n: int,
    spacing_m: float,
    altitude_m: float,
    stop_distance_m: float,
    angle_rad: float,
    dh_step_m: float,
) -> FormationMatrix:
    """Lead in the middle; even ids on the right arm, odd ids on the left, each at +-angle_rad on
    its inner neighbour (2 and 3 on the lead, 4 on 2, 5 on 3, ...)."""
    _check_n(n)
    rows = {1: _lead(altitude_m, stop_distance_m)}
    for k in range(2, n + 1):
        sign = _RIGHT if k % 2 == 0 else _LEFT
        leader = 1 if k <= 3 else k - 2
        rows[k] = FormationRow(leader, float(spacing_m), sign * angle_rad, float(dh_step_m))
    return FormationMatrix(rows)


def column(
    n: int,
    spacing_m: float,
    altitude_m: float,
    stop_distance_m: float = 0.0,
    dh_step_m: float = 0.0,
) -> FormationMatrix:
    """Column (Fig. 5 a): airship k flies straight behind airship k-1 (dgamma = 0)."""
    _check_n(n)
    rows = {1: _lead(altitude_m, stop_distance_m)}
    for k in range(2, n + 1):
        rows[k] = FormationRow(k - 1, float(spacing_m), 0.0, float(dh_step_m))
    return FormationMatrix(rows)


def line(
    n: int,
    spacing_m: float,
    altitude_m: float,
    stop_distance_m: float = 0.0,
    dh_step_m: float = 0.0,
) -> FormationMatrix:
    """Line (Fig. 5 c): side by side, the lead in the middle. Even ids go to the right, odd ids to
    the left; each keeps dgamma = +-90 deg on its inner neighbour (2 and 3 on the lead, 4 on 2, 5
    on 3, ...)."""
    return _two_arms(n, spacing_m, altitude_m, stop_distance_m, math.pi / 2.0, dh_step_m)


def oblique(
    n: int,
    spacing_m: float,
    altitude_m: float,
    stop_distance_m: float = 0.0,
    side: str = "right",
    angle_deg: float = 45.0,
    dh_step_m: float = 0.0,
) -> FormationMatrix:
    """Oblique / echelon (Fig. 5 b): airship k behind airship k-1 on ``side`` at ``angle_deg``."""
    _check_n(n)
    dgamma = _side_sign(side) * math.radians(angle_deg)
    rows = {1: _lead(altitude_m, stop_distance_m)}
    for k in range(2, n + 1):
        rows[k] = FormationRow(k - 1, float(spacing_m), dgamma, float(dh_step_m))
    return FormationMatrix(rows)


def v_formation(
    n: int,
    spacing_m: float,
    altitude_m: float,
    stop_distance_m: float = 0.0,
    angle_deg: float = 45.0,
    dh_step_m: float = 0.0,
) -> FormationMatrix:
    """V (Fig. 7 C): the lead at the apex; even ids form the right arm, odd ids the left arm, each
    oblique on its inner neighbour (2 and 3 on the lead, 4 on 2, 5 on 3, ...)."""
    return _two_arms(n, spacing_m, altitude_m, stop_distance_m, math.radians(angle_deg), dh_step_m)


def paper_fig6(
    spacing_m: float,
    altitude_m: float,
    stop_distance_m: float = 0.0,
    angle_deg: float = 45.0,
    dh_step_m: float = 0.0,
) -> FormationMatrix:
    """Fig. 6, five airships: A2 oblique on the left of A1, A3 oblique on the right of A1, A4 in
    column behind A2, A5 in column behind A3."""
    angle = math.radians(angle_deg)
    return FormationMatrix(
        {
            1: _lead(altitude_m, stop_distance_m),
            2: FormationRow(1, float(spacing_m), _LEFT * angle, float(dh_step_m)),
            3: FormationRow(1, float(spacing_m), _RIGHT * angle, float(dh_step_m)),
            4: FormationRow(2, float(spacing_m), 0.0, float(dh_step_m)),
            5: FormationRow(3, float(spacing_m), 0.0, float(dh_step_m)),
        }
    )


PRESETS: dict[str, Callable[..., FormationMatrix]] = {
    "line": line,
    "column": column,
    "oblique": oblique,
    "v": v_formation,
}
"""Presets that take the number of airships first: ``PRESETS[name](n, spacing_m, altitude_m, ...)``."""


def preset(
    name: str, n: int, spacing_m: float, altitude_m: float, **options: float | str
) -> FormationMatrix:
    """Formation by name: 'line', 'column', 'oblique', 'v' (n airships) or 'fig6' (n must be 5)."""
    if name == "fig6":
        if n != 5:
            raise ValueError(f"preset 'fig6' has 5 airships, not {n}")
        return paper_fig6(spacing_m, altitude_m, **options)  # type: ignore[arg-type]
    try:
        builder = PRESETS[name]
    except KeyError:
        raise ValueError(
            f"unknown formation preset {name!r}; known: {sorted(PRESETS) + ['fig6']}"
        ) from None
    return builder(n, spacing_m, altitude_m, **options)
