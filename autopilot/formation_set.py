"""The formation set: the named formation matrices the ground station uploads to the swarm.

Wire format (JSON, UTF-8) on the bus key airswarm/<swarm>/formation/set:

    {"schema": 1, "upload_id": "<text>", "initial": 0,
     "formations": [{"name": "line", "rows": [{"id": 1, "leader": 0, "l_d_m": 20,
                                               "dgamma_d_deg": 0, "dh_m": 50}, ...]}, ...]}

`initial` is the index of the formation flown before the first formation-switch mission item.
Every airship validates the whole set (each matrix by eq. 26's rules, and its own id present in
every matrix) and answers on airswarm/<swarm>/formation/ack/<id> with
`{"upload_id": ..., "id": <airship>, "ok": true|false, "error": "..."}`; a rejected set changes
nothing on that airship.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

from airship_common.bus import swarm_prefix
from autopilot.formation import FormationError, FormationMatrix

SCHEMA = 1


class FormationSetError(ValueError):
    """The formation set is malformed; the message names the formation and the row."""


@dataclass(frozen=True)
class FormationSet:
    """Named formation matrices, in upload order (mission items refer to them by index)."""

    upload_id: str
    names: tuple[str, ...]
    matrices: tuple[FormationMatrix, ...]
    initial: int = 0

    def index_of(self, name: str) -> int:
        return self.names.index(name)

    def to_json(self) -> bytes:
        return json.dumps({
            "schema": SCHEMA, "upload_id": self.upload_id, "initial": self.initial,
            "formations": [{"name": n, "rows": m.to_rows()} for n, m in zip(self.names, self.matrices)],
        }).encode()

    @classmethod
    def build(cls, upload_id: str, formations: Sequence[tuple[str, FormationMatrix]], initial: int = 0) -> "FormationSet":
        names = tuple(n for n, _ in formations)
        if not formations:
            raise FormationSetError("formation set: no formations")
        if len(set(names)) != len(names):
            raise FormationSetError(f"formation set: duplicate formation names {sorted(names)}")
        if not 0 <= initial < len(formations):
            raise FormationSetError(f"formation set: initial index {initial} outside 0..{len(formations) - 1}")
        return cls(upload_id, names, tuple(m for _, m in formations), initial)

    @classmethod
    def from_json(cls, payload: bytes) -> "FormationSet":
        try:
            raw = json.loads(payload.decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise FormationSetError(f"formation set: not JSON: {exc}") from None
        if not isinstance(raw, Mapping) or raw.get("schema") != SCHEMA:
            raise FormationSetError(f"formation set: schema must be {SCHEMA}")
        forms = raw.get("formations")
        if not isinstance(forms, list):
            raise FormationSetError("formation set: 'formations' must be a list")
        built = []
        for i, f in enumerate(forms):
            name = f.get("name") if isinstance(f, Mapping) else None
            if not isinstance(name, str) or not name:
                raise FormationSetError(f"formation set: formations[{i}]: missing name")
            try:
                built.append((name, FormationMatrix.from_rows(f.get("rows") or [])))
            except FormationError as exc:
                raise FormationSetError(f"formation '{name}': {exc}") from None
        initial = raw.get("initial", 0)
        if not isinstance(initial, int) or isinstance(initial, bool):
            raise FormationSetError("formation set: 'initial' must be an integer")
        return cls.build(str(raw.get("upload_id", "")), built, initial)

    def check_airship(self, airship_id: int) -> None:
        """Raise FormationSetError unless airship_id has a row in every formation."""
        for name, m in zip(self.names, self.matrices):
            if airship_id not in m.ids:
                raise FormationSetError(f"formation '{name}': no row for airship {airship_id}")


def upload_id_of(payload: bytes) -> str:
    """The upload_id of a payload, even of one that is otherwise invalid ('' if unreadable), so
    that a rejection reaches the uploader."""
    try:
        raw = json.loads(payload.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError):
        return ""
    return str(raw.get("upload_id", "")) if isinstance(raw, Mapping) else ""


def ack_payload(upload_id: str, airship_id: int, error: str | None) -> bytes:
    return json.dumps({"upload_id": upload_id, "id": airship_id, "ok": error is None,
                       "error": error or ""}).encode()


def parse_ack(payload: bytes) -> dict[str, Any]:
    return json.loads(payload.decode("utf-8"))


def ack_key(swarm_id: str, airship_id: int | str) -> str:
    return f"{swarm_prefix(swarm_id)}/formation/ack/{airship_id}"
