"""Formation set files: the ``formations:`` section of a scenario YAML, or a stand-alone YAML with
the same schema, read into what the ground station uploads.

Stand-alone form (docs/scenarios.md, "formations", and docs/ground_station.md)::

    formations:
      - name: column
        rows:
          - {id: 1, leader: 0, l_d_m: 5.0, dgamma_d_deg: 0.0, dh_m: 40.0}
          - {id: 2, leader: 1, l_d_m: 30.0, dgamma_d_deg: 0.0, dh_m: 0.0}
    initial_formation: column        # optional; default the first

A scenario file (it has ``airships:``) is read for ``formations`` and ``initial_formation`` only;
the rest of it is the launcher's business. In a stand-alone file any other top-level key is an
error. Rows are kept exactly as written, so the set can also be sent unchecked and judged by the
airships alone (``airship-gcs formations --no-local-check``).

Problems come back as ``ConfigIssue`` / ``ConfigFileError`` naming the file, the key path
(``formations[1].rows[2].leader``), the rule broken (autopilot.formation) and the line.
"""

from __future__ import annotations

import json
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from autopilot.formation import (
    RULE_LEADER_EXISTS,
    RULE_NO_CYCLES,
    FormationError,
    FormationMatrix,
)
from autopilot.formation_set import SCHEMA, FormationSet
from ground_station.mission_files import (
    ConfigFileError,
    ConfigIssue,
    Loc,
    format_loc,
    load_yaml_document,
)

_NAME_RE = re.compile(r"^[A-Za-z0-9_.-]+$")
_STANDALONE_KEYS = {"formations", "initial_formation", "name", "description"}
_FORMATION_KEYS = {"name", "description", "rows"}


@dataclass(frozen=True)
class FormationFile:
    """The formation set as written in ``path``: names in upload order, rows as given (JSON-ready
    mappings, degrees), the index of the initial formation, and key path -> line."""

    path: str
    names: tuple[str, ...]
    rows: tuple[tuple[dict[str, Any], ...], ...]
    initial: int
    lines: dict[Loc, int] = field(default_factory=dict, repr=False, compare=False)

    def _issue(self, loc: Loc, message: str) -> ConfigIssue:
        line = None
        for n in range(len(loc), -1, -1):
            if loc[:n] in self.lines:
                line = self.lines[loc[:n]]
                break
        return ConfigIssue(format_loc(loc), message, line)

    def issues(self, airship_ids: Iterable[int] | None = None) -> list[ConfigIssue]:
        """Every rule the set breaks: each matrix by eq. 26's rules (autopilot.formation), one
        lead for all formations, and, given the swarm's ``airship_ids``, exactly one row per
        airship of the swarm in every formation."""
        out: list[ConfigIssue] = []
        leads: dict[int, list[str]] = {}
        swarm = sorted(set(airship_ids)) if airship_ids is not None else None
        for k, (name, rows) in enumerate(zip(self.names, self.rows)):
            base: Loc = ("formations", k, "rows")
            row_of = {r.get("id"): j for j, r in enumerate(rows) if isinstance(r, Mapping)}
            try:
                m = FormationMatrix.from_rows(rows)
            except FormationError as exc:
                j = row_of.get(exc.airship_id) if exc.airship_id is not None else None
                loc: Loc = base if j is None else base + (j,)
                if j is not None and exc.rule in (RULE_LEADER_EXISTS, RULE_NO_CYCLES):
                    loc = loc + ("leader",)
                who = f"airship {exc.airship_id}: " if exc.airship_id is not None else ""
                out.append(
                    self._issue(loc, f"formation '{name}': {who}{exc.detail} (rule: {exc.rule})")
                )
                continue
            leads.setdefault(m.lead_id, []).append(name)
            if swarm is not None:
                for i in swarm:
                    if i not in m.ids:
                        out.append(
                            self._issue(
                                base,
                                f"formation '{name}': no row for airship {i} "
                                f"(the swarm has airships {_ids(swarm)})",
                            )
                        )
                for i in m.ids:
                    if i not in swarm:
                        out.append(
                            self._issue(
                                base + (row_of[i], "id"),
                                f"formation '{name}': airship {i} is not in the swarm "
                                f"(airships {_ids(swarm)})",
                            )
                        )
        if len(leads) > 1:
            which = "; ".join(f"lead {i} in {', '.join(ns)}" for i, ns in sorted(leads.items()))
            out.append(
                self._issue(
                    ("formations",),
                    f"all formations must have the same lead (the mission lives on it): {which}",
                )
            )
        return out

    def formation_set(
        self, upload_id: str, airship_ids: Iterable[int] | None = None
    ) -> FormationSet:
        """The validated FormationSet; ConfigFileError with every issue otherwise."""
        issues = self.issues(airship_ids)
        if issues:
            raise ConfigFileError(self.path, issues)
        return FormationSet.build(
            upload_id,
            [(n, FormationMatrix.from_rows(r)) for n, r in zip(self.names, self.rows)],
            self.initial,
        )

    def payload(self, upload_id: str) -> bytes:
        """The formation-set wire format (autopilot.formation_set) with the rows exactly as written,
        unchecked: the airships judge it."""
        return json.dumps(
            {
                "schema": SCHEMA,
                "upload_id": upload_id,
                "initial": self.initial,
                "formations": [{"name": n, "rows": list(r)} for n, r in zip(self.names, self.rows)],
            },
            default=str,
        ).encode()


def _ids(ids: Iterable[int]) -> str:
    return ", ".join(str(i) for i in ids)


def read_formation_file(path: str | Path, initial: str | None = None) -> FormationFile:
    """Read a formation set from a scenario YAML or a stand-alone formations YAML.

    ``initial`` (a formation name) overrides the file's ``initial_formation``. Raises
    ConfigFileError naming file, key and line for anything that is not a list of named formations
    with rows; the formation rules themselves are checked by ``FormationFile.issues``.
    """
    data, lines = load_yaml_document(path)

    def fail(issues: list[tuple[Loc, str]]) -> ConfigFileError:
        ff = FormationFile(str(path), (), (), 0, lines)
        return ConfigFileError(path, [ff._issue(loc, msg) for loc, msg in issues])

    if not isinstance(data, dict):
        got = "an empty file" if data is None else type(data).__name__
        raise fail([((), f"expected a mapping with a 'formations' list at top level, got {got}")])
    issues: list[tuple[Loc, str]] = []
    if "airships" not in data:
        for key in sorted(str(k) for k in data if k not in _STANDALONE_KEYS):
            issues.append(
                (
                    (key,),
                    f"unknown key (a formations file has {', '.join(sorted(_STANDALONE_KEYS))})",
                )
            )
    forms = data.get("formations")
    if not isinstance(forms, list) or not forms:
        issues.append((("formations",), "missing, or not a non-empty list of formations"))
        raise fail(issues)
    names: list[str] = []
    rows: list[tuple[dict[str, Any], ...]] = []
    for k, f in enumerate(forms):
        loc: Loc = ("formations", k)
        if not isinstance(f, dict):
            issues.append((loc, f"expected a mapping with name and rows, got {type(f).__name__}"))
            continue
        for key in sorted(str(x) for x in f if x not in _FORMATION_KEYS):
            issues.append((loc + (key,), "unknown key (a formation has name, description, rows)"))
        name = f.get("name")
        if not isinstance(name, str) or not _NAME_RE.match(name):
            issues.append(
                (
                    loc + ("name",),
                    f"expected a name of letters, digits, '_', '.', '-', got {name!r}",
                )
            )
            name = f"#{k}"
        elif name in names:
            issues.append(
                (
                    loc + ("name",),
                    f"duplicate formation name {name!r} (also formations[{names.index(name)}])",
                )
            )
        raw_rows = f.get("rows")
        if not isinstance(raw_rows, list) or not raw_rows:
            issues.append((loc + ("rows",), "missing, or not a non-empty list of rows"))
            raw_rows = []
        good: list[dict[str, Any]] = []
        for j, r in enumerate(raw_rows):
            if not isinstance(r, dict):
                issues.append(
                    (
                        loc + ("rows", j),
                        (
                            f"expected a mapping (id, leader, l_d_m, dgamma_d_deg, dh_m), "
                            f"got {type(r).__name__}"
                        ),
                    )
                )
                continue
            good.append({str(key): v for key, v in r.items()})
        names.append(name)
        rows.append(tuple(good))
    wanted = initial if initial is not None else data.get("initial_formation")
    index = 0
    if wanted is not None:
        if wanted in names:
            index = names.index(wanted)
        else:
            msg = f"unknown formation {wanted!r}; known: {', '.join(names)}"
            if initial is None:
                issues.append((("initial_formation",), msg))
            else:
                issues.append(((), f"--initial: {msg}"))
    if issues:
        raise fail(issues)
    return FormationFile(str(path), tuple(names), tuple(rows), index, lines)
