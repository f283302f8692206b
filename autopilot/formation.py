"""Formation matrix (Bicho et al., eq. 26) as named, validated rows.

One row per airship, keyed by the airship id (its MAVLink system id, >= 1):

    row i = (leader_id L_i, l_d_m, dgamma_d_rad, dh_m)

in the column order of the paper's *text* (the displayed eq. 26 swaps columns 2 and 3; the
ICRA 2004 abstract agrees with the text), in SI units (the paper uses cm).

- Follower row: ``leader_id`` >= 1 is the airship it keeps formation on, ``l_d_m`` > 0 the desired
  horizontal distance to it, ``dgamma_d_rad`` the desired difference between the follower's heading
  and the direction at which it sees its leader, ``dh_m`` the altitude offset to the leader
  (positive = above it).
- Lead row: ``leader_id`` = 0. The paper overloads the columns of this row; here ``l_d_m`` is the
  distance (m, >= 0) at which the lead stops short of its final target, ``dgamma_d_rad`` must be 0
  and ``dh_m`` is the absolute formation altitude h_up (m, above the scenario origin).

Sign of dgamma (local NED frame, yaw clockwise from north, seen from above; every follower at
distance l_d from the leader L, all flying the leader's heading psi = north)::

                      ^ north = heading psi of all airships
                      |
       F . . . . . . .L. . . . . . . F      line, dgamma = -90 deg (left) / +90 deg (right)
                    . | .
                 .    |    .
              .       |       .
           F          F          F          oblique, dgamma = -45 deg (left) / +45 deg (right);
                                            column,  dgamma = 0 (straight behind)
        LEFT (port)         RIGHT (starboard)

- dgamma_d > 0 puts the follower on its leader's RIGHT (starboard), dgamma_d < 0 on its LEFT.
  Reason: in formation the follower flies the leader's heading psi and sees the leader at
  gamma = psi - dgamma_d; with clockwise-positive angles, a leader bearing counter-clockwise of the
  heading (dgamma_d > 0) lies to the follower's left, so the follower is on the leader's right.
- |dgamma_d| = pi/2 is the line formation, 0 the column, anything else up to 75 deg oblique.
  Followers ahead of their leader (|dgamma_d| > pi/2) are rejected: the path-speed law would push
  the wrong way there. Obliques steeper than 75 deg are rejected because path speed then barely
  changes the distance (d l / d t is proportional to cos dgamma_d) and the speed law's gain explodes.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

LEAD_LEADER_ID: int = 0
"""Leader id that marks the lead airship's row."""

MAX_OBLIQUE_RAD: float = math.radians(75.0)
"""Largest |dgamma_d| of an oblique row; exactly pi/2 (line) is allowed as well."""

_ANGLE_TOL_RAD: float = 1e-9

RULE_ID = "airship ids are integers >= 1"
RULE_ONE_LEAD = "exactly one lead row (leader 0)"
RULE_LEADER_EXISTS = "every leader is an airship of the formation"
RULE_NO_CYCLES = "every leader chain ends at the lead (no cycles)"
RULE_FINITE = "all values are finite numbers"
RULE_DISTANCE = "followers have a positive distance l_d_m; the lead a stop distance >= 0"
RULE_LEAD_ANGLE = "the lead row has dgamma_d = 0"
RULE_ANGLE_RANGE = "|dgamma_d| <= 75 deg (oblique) or exactly 90 deg (line)"
RULE_KEYS = "a row has the keys id, leader, l_d_m, dh_m and one of dgamma_d_deg / dgamma_d_rad"


class FormationError(ValueError):
    """A formation matrix breaks a rule. ``airship_id`` names the row (None: the whole matrix),
    ``rule`` the rule that is broken."""

    def __init__(self, airship_id: int | None, rule: str, detail: str) -> None:
        self.airship_id = airship_id
        self.rule = rule
        self.detail = detail
        where = "formation" if airship_id is None else f"formation row of airship {airship_id}"
        super().__init__(f"{where}: {detail} (rule: {rule})")


@dataclass(frozen=True)
class FormationRow:
    """One row of the formation matrix (eq. 26, text column order, SI).

    leader_id: leader's airship id, 0 for the lead.
    l_d_m: follower: desired horizontal distance to the leader (m); lead: stop distance (m).
    dgamma_d_rad: desired heading minus leader bearing (rad, NED, > 0 = follower on the right).
    dh_m: follower: altitude above its leader (m, positive = above); lead: formation altitude (m, up).
    """

    leader_id: int
    l_d_m: float
    dgamma_d_rad: float
    dh_m: float

    @property
    def is_lead(self) -> bool:
        return self.leader_id == LEAD_LEADER_ID

    @property
    def kind(self) -> str:
        """'lead', 'column', 'line' or 'oblique'."""
        if self.is_lead:
            return "lead"
        if abs(self.dgamma_d_rad) <= _ANGLE_TOL_RAD:
            return "column"
        if abs(abs(self.dgamma_d_rad) - math.pi / 2.0) <= _ANGLE_TOL_RAD:
            return "line"
        return "oblique"

    @property
    def side(self) -> str:
        """Which side of its leader a follower flies on: 'right', 'left' or 'behind' (column);
        'none' for the lead. NED convention: dgamma_d > 0 is the right."""
        if self.is_lead:
            return "none"
        if self.kind == "column":
            return "behind"
        return "right" if self.dgamma_d_rad > 0.0 else "left"

    @property
    def d_stop_m(self) -> float:
        """Lead row only: distance (m) at which the lead stops short of its final target."""
        if not self.is_lead:
            raise AttributeError("d_stop_m exists only on the lead row")
        return self.l_d_m

    @property
    def h_form_up_m(self) -> float:
        """Lead row only: formation altitude (m, up)."""
        if not self.is_lead:
            raise AttributeError("h_form_up_m exists only on the lead row")
        return self.dh_m

    def validate(self, airship_id: int) -> None:
        """Check the rules that concern this row alone; raise FormationError naming airship_id."""
        if not _is_int(self.leader_id) or self.leader_id < 0:
            raise FormationError(
                airship_id, RULE_ID, f"leader id {self.leader_id!r} is not an integer >= 0"
            )
        for name in ("l_d_m", "dgamma_d_rad", "dh_m"):
            value = getattr(self, name)
            if not _is_real(value) or not math.isfinite(value):
                raise FormationError(
                    airship_id, RULE_FINITE, f"{name} = {value!r} is not a finite number"
                )
        if self.leader_id == airship_id:
            raise FormationError(airship_id, RULE_NO_CYCLES, "the airship is its own leader")
        if self.is_lead:
            if self.l_d_m < 0.0:
                raise FormationError(
                    airship_id, RULE_DISTANCE, f"lead stop distance l_d_m = {self.l_d_m} < 0"
                )
            if self.dgamma_d_rad != 0.0:
                raise FormationError(
                    airship_id,
                    RULE_LEAD_ANGLE,
                    f"lead dgamma_d = {math.degrees(self.dgamma_d_rad):.6g} deg",
                )
            return
        if self.l_d_m <= 0.0:
            raise FormationError(
                airship_id, RULE_DISTANCE, f"follower distance l_d_m = {self.l_d_m} is not > 0"
            )
        if self.kind != "line" and abs(self.dgamma_d_rad) > MAX_OBLIQUE_RAD + _ANGLE_TOL_RAD:
            raise FormationError(
                airship_id,
                RULE_ANGLE_RANGE,
                f"dgamma_d = {math.degrees(self.dgamma_d_rad):.6g} deg",
            )


class FormationMatrix(Mapping[int, FormationRow]):
    """The validated formation matrix S (eq. 26): airship id -> FormationRow.

    Rules (each violation raises FormationError naming the row and the rule): ids are integers
    >= 1; exactly one lead row (leader 0); every leader exists; every leader chain ends at the lead
    (no cycles, no self-leader); all values finite; followers have l_d_m > 0, the lead a stop
    distance >= 0 and dgamma_d = 0; |dgamma_d| <= 75 deg or exactly 90 deg.
    """

    __slots__ = ("_lead_id", "_rows")

    def __init__(self, rows: Mapping[int, FormationRow]) -> None:
        if not isinstance(rows, Mapping) or len(rows) == 0:
            raise FormationError(None, RULE_ONE_LEAD, "the formation has no rows")
        checked: dict[int, FormationRow] = {}
        for airship_id, row in rows.items():
            if not _is_int(airship_id) or airship_id < 1:
                raise FormationError(
                    None, RULE_ID, f"airship id {airship_id!r} is not an integer >= 1"
                )
            if not isinstance(row, FormationRow):
                raise FormationError(
                    airship_id, RULE_KEYS, f"row is a {type(row).__name__}, not a FormationRow"
                )
            row.validate(airship_id)
            checked[int(airship_id)] = row
        leads = sorted(i for i, r in checked.items() if r.is_lead)
        if len(leads) != 1:
            if not leads:
                raise FormationError(None, RULE_ONE_LEAD, "no row has leader 0")
            raise FormationError(leads[1], RULE_ONE_LEAD, f"airships {leads} all have leader 0")
        for airship_id in sorted(checked):
            row = checked[airship_id]
            if not row.is_lead and row.leader_id not in checked:
                raise FormationError(
                    airship_id, RULE_LEADER_EXISTS, f"leader {row.leader_id} has no row"
                )
        for airship_id in sorted(checked):
            chain = [airship_id]
            current = airship_id
            while not checked[current].is_lead:
                current = checked[current].leader_id
                if current in chain:
                    path = " -> ".join(str(i) for i in chain + [current])
                    raise FormationError(
                        airship_id, RULE_NO_CYCLES, f"leader chain {path} never reaches the lead"
                    )
                chain.append(current)
        self._rows = MappingProxyType(dict(sorted(checked.items())))
        self._lead_id = leads[0]

    # Mapping protocol
    def __getitem__(self, airship_id: int) -> FormationRow:
        return self._rows[airship_id]

    def __iter__(self) -> Iterator[int]:
        return iter(self._rows)

    def __len__(self) -> int:
        return len(self._rows)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, FormationMatrix) and dict(self._rows) == dict(other._rows)

    def __hash__(self) -> int:
        return hash(tuple(self._rows.items()))

    def __repr__(self) -> str:
        return f"FormationMatrix({dict(self._rows)!r})"

    @property
    def lead_id(self) -> int:
        """Id of the lead airship."""
        return self._lead_id

    @property
    def ids(self) -> tuple[int, ...]:
        """All airship ids, ascending."""
        return tuple(self._rows)

    def row(self, airship_id: int) -> FormationRow:
        """The row of airship_id; FormationError if it has none."""
        try:
            return self._rows[airship_id]
        except KeyError:
            raise FormationError(
                airship_id, RULE_LEADER_EXISTS, "no such airship in the formation"
            ) from None

    def followers_of(self, airship_id: int) -> tuple[int, ...]:
        """Ids of the airships whose leader is airship_id, ascending."""
        return tuple(i for i, r in self._rows.items() if r.leader_id == airship_id)

    def chain_to_lead(self, airship_id: int) -> tuple[int, ...]:
        """airship_id, its leader, its leader's leader, ..., the lead."""
        chain = [airship_id]
        while not self.row(chain[-1]).is_lead:
            chain.append(self._rows[chain[-1]].leader_id)
        return tuple(chain)

    @classmethod
    def from_rows(cls, rows: Iterable[Mapping[str, Any]]) -> FormationMatrix:
        """Build from YAML-style rows, e.g. ``{id: 2, leader: 1, l_d_m: 30, dgamma_d_deg: 45,
        dh_m: 0}``. The angle is given either as ``dgamma_d_deg`` (degrees, what people type) or
        ``dgamma_d_rad``; ``leader_id`` is accepted for ``leader``. Unknown or missing keys raise
        FormationError naming the row."""
        parsed: dict[int, FormationRow] = {}
        for index, raw in enumerate(rows):
            if not isinstance(raw, Mapping):
                raise FormationError(
                    None, RULE_KEYS, f"row #{index} is a {type(raw).__name__}, not a mapping"
                )
            airship_id = raw.get("id")
            if not _is_int(airship_id) or airship_id < 1:
                raise FormationError(
                    None, RULE_ID, f"row #{index}: id {airship_id!r} is not an integer >= 1"
                )
            if airship_id in parsed:
                raise FormationError(airship_id, RULE_ID, "the id appears in more than one row")
            parsed[airship_id] = _row_from_mapping(airship_id, raw)
        return cls(parsed)

    @classmethod
    def from_radians(cls, rows: Mapping[int, tuple[int, float, float, float]]) -> FormationMatrix:
        """Build from ``{id: (leader_id, l_d_m, dgamma_d_rad, dh_m)}`` (eq. 26 text order, SI)."""
        built: dict[int, FormationRow] = {}
        for airship_id, values in rows.items():
            try:
                leader_id, l_d_m, dgamma_d_rad, dh_m = values
            except (TypeError, ValueError):
                raise FormationError(
                    airship_id,
                    RULE_KEYS,
                    f"row {values!r} is not (leader, l_d_m, dgamma_d_rad, dh_m)",
                ) from None
            built[airship_id] = FormationRow(
                leader_id,
                _as_float(airship_id, "l_d_m", l_d_m),
                _as_float(airship_id, "dgamma_d_rad", dgamma_d_rad),
                _as_float(airship_id, "dh_m", dh_m),
            )
        return cls(built)

    def to_rows(self) -> list[dict[str, Any]]:
        """YAML-style rows with the angle in degrees (inverse of from_rows)."""
        return [
            {
                "id": i,
                "leader": r.leader_id,
                "l_d_m": r.l_d_m,
                "dgamma_d_deg": math.degrees(r.dgamma_d_rad),
                "dh_m": r.dh_m,
            }
            for i, r in self._rows.items()
        ]


_ROW_KEYS = {"id", "leader", "leader_id", "l_d_m", "dgamma_d_deg", "dgamma_d_rad", "dh_m"}


def _row_from_mapping(airship_id: int, raw: Mapping[str, Any]) -> FormationRow:
    unknown = sorted(str(k) for k in raw if k not in _ROW_KEYS)
    if unknown:
        raise FormationError(airship_id, RULE_KEYS, f"unknown key(s) {unknown}")
    if ("leader" in raw) == ("leader_id" in raw):
        raise FormationError(airship_id, RULE_KEYS, "give exactly one of 'leader' / 'leader_id'")
    if ("dgamma_d_deg" in raw) == ("dgamma_d_rad" in raw):
        raise FormationError(
            airship_id, RULE_KEYS, "give exactly one of 'dgamma_d_deg' / 'dgamma_d_rad'"
        )
    for key in ("l_d_m", "dh_m"):
        if key not in raw:
            raise FormationError(airship_id, RULE_KEYS, f"missing key '{key}'")
    leader_id = raw["leader"] if "leader" in raw else raw["leader_id"]
    if not _is_int(leader_id) or leader_id < 0:
        raise FormationError(airship_id, RULE_ID, f"leader {leader_id!r} is not an integer >= 0")
    if "dgamma_d_deg" in raw:
        dgamma = math.radians(_as_float(airship_id, "dgamma_d_deg", raw["dgamma_d_deg"]))
    else:
        dgamma = _as_float(airship_id, "dgamma_d_rad", raw["dgamma_d_rad"])
    return FormationRow(
        int(leader_id),
        _as_float(airship_id, "l_d_m", raw["l_d_m"]),
        dgamma,
        _as_float(airship_id, "dh_m", raw["dh_m"]),
    )


def _as_float(airship_id: int, key: str, value: Any) -> float:
    if not _is_real(value):
        raise FormationError(airship_id, RULE_FINITE, f"{key} = {value!r} is not a number")
    result = float(value)
    if not math.isfinite(result):
        raise FormationError(airship_id, RULE_FINITE, f"{key} = {value!r} is not finite")
    return result


def _is_int(value: Any) -> bool:
    # bool is an int subclass; YAML 'true' must not become airship 1.
    return isinstance(value, int) and not isinstance(value, bool)


def _is_real(value: Any) -> bool:
    if isinstance(value, bool):
        return False
    try:
        float(value)
    except (TypeError, ValueError):
        return False
    return not isinstance(value, str)
