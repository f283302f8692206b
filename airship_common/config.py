"""Reading YAML configuration once into validated, typed pydantic models.

Every error names the file and the key path (`configs/x.yaml: hull.length_m: ...`), and YAML
syntax errors name the line, so a user can fix the file without reading our code.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ValidationError

M = TypeVar("M", bound=BaseModel)


class ConfigError(ValueError):
    """A configuration file is missing, malformed or invalid; the message names file and key."""


def _key_path(loc: tuple[Any, ...]) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out or "<root>"


def format_validation_error(source: str, err: ValidationError) -> str:
    """One line per problem: `<source>: <key.path>: <message>`."""
    lines = []
    for e in err.errors():
        loc = tuple(p for p in e["loc"] if p not in ("function-after", "function-before"))
        lines.append(f"{source}: {_key_path(loc)}: {e['msg']}")
    return "\n".join(lines)


def read_yaml(path: str | Path) -> Any:
    """Parse a YAML file; ConfigError names the file (and line, for syntax errors)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read: {exc.strerror or exc}") from exc
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise ConfigError(f"{p}: YAML syntax error: {where}{problem}") from exc


def validate(model: type[M], data: Any, source: str) -> M:
    """Validate already-parsed data; ConfigError names `source` and each failing key."""
    if data is None:
        raise ConfigError(f"{source}: file is empty")
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(source, exc)) from exc


def load_yaml_model(path: str | Path, model: type[M]) -> M:
    """Read `path` once and return it as a validated `model`."""
    return validate(model, read_yaml(path), str(path))
