"""The lead's mission out of a scenario YAML, without the launcher's scenario loader (the ground
station may run where airship models and the rest of the project are absent).

It reads what the mission needs from the scenario file: ``mission``, ``origin`` (for local
coordinates), the formation names in upload order (for ``formation: NAME``) and the lead's start
position (the home, as `airship-swarm` gives it: ``Scenario.mission_plan``). The mission schema and
its checks are ``ground_station.mission_files.MissionSpec``'s; errors name file, key and line.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pydantic import ValidationError

from ground_station.mission_files import (
    ConfigFileError,
    ConfigIssue,
    ConfigIssues,
    GeoPoint,
    Loc,
    Mission,
    MissionSpec,
    format_loc,
    load_yaml_document,
    local_to_geodetic,
    validation_issues,
)


def _line(lines: dict[Loc, int], loc: Loc) -> int | None:
    for n in range(len(loc), -1, -1):
        if loc[:n] in lines:
            return lines[loc[:n]]
    return None


def is_scenario_document(data: Any) -> bool:
    """A scenario file has airships and a mission (a mission file has neither airships nor a
    nested mission)."""
    return isinstance(data, dict) and "airships" in data and "mission" in data


def read_scenario_mission(path: str | Path) -> Mission:
    """The lead's mission of the scenario at ``path``; ConfigFileError naming file, key and line."""
    data, lines = load_yaml_document(path)
    if not is_scenario_document(data):
        raise ConfigFileError(
            path, [ConfigIssue("", "not a scenario file (needs airships and mission)")]
        )

    o = data.get("origin")
    try:
        origin = GeoPoint.model_validate(
            {k: o.get(k) for k in ("lat_deg", "lon_deg", "alt_m")} if isinstance(o, dict) else o
        )
    except ValidationError as err:
        raise ConfigFileError(path, validation_issues(err, lines, prefix=("origin",))) from None
    forms = data.get("formations")
    names = [f.get("name") for f in forms if isinstance(f, dict)] if isinstance(forms, list) else []
    lead = None
    for f in forms if isinstance(forms, list) else []:
        for r in (f.get("rows") or []) if isinstance(f, dict) else []:
            if isinstance(r, dict) and r.get("leader") == 0:
                lead = r.get("id")
        if lead is not None:
            break
    start = None
    for a in data.get("airships") or []:
        if isinstance(a, dict) and a.get("id") == lead and isinstance(a.get("start"), dict):
            start = a["start"]
    try:
        spec = MissionSpec.model_validate(data["mission"])
        items = spec.to_items(origin, [str(n) for n in names])
    except ValidationError as err:
        raise ConfigFileError(path, validation_issues(err, lines, prefix=("mission",))) from None
    except ConfigIssues as exc:
        raise ConfigFileError(
            path,
            [
                ConfigIssue(format_loc(("mission", *loc)), msg, _line(lines, ("mission", *loc)))
                for loc, msg in exc.issues
            ],
        ) from None
    home = origin
    if start is not None:
        try:
            home = local_to_geodetic(
                origin, float(start["north_m"]), float(start["east_m"]), float(start["h_up_m"])
            )
        except (KeyError, TypeError, ValueError):
            home = origin
    return Mission(home=home, items=items)
