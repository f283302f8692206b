"""Mission items and the three mission file formats the ground station reads and writes.

- YAML (this project's format; the same ``mission:`` schema is embedded in scenario files),
- QGroundControl ``.plan`` (JSON; only ``SimpleItem`` entries),
- ``QGC WPL 110`` waypoint text files, as MAVProxy ``wp load`` / ``wp save`` read and write them.

Every reader returns a :class:`Mission`: a home position and the mission items in upload order
(sequence numbers 0..n-1 as the MAVLink mission protocol numbers them; WPL's "seq 0 = home" line is
carried in ``Mission.home``, not in ``items``). A :class:`MissionItem` holds what a
``MISSION_ITEM_INT`` carries: frame, command, autocontinue, param1-4, x/y as scaled integers
(degE7 in global frames, metres x 1e4 in local frames, plain integers in MAV_FRAME_MISSION) and z.

Bad input raises :class:`ConfigFileError`, whose message names the file, the line or item, and the
field. The YAML helpers here (:func:`load_yaml_document`, :func:`validate_yaml_file`) are shared with
``airship_swarm.scenario``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import pymap3d
import yaml
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    StrictBool,
    StrictInt,
    ValidationError,
    model_validator,
)
from pymavlink.dialects.v20 import common as _mav

from airship_common.config import ConfigError
from airship_common.mavlink_ids import MAV_CMD_FORMATION_SWITCH

# ------------------------------------------------------------------------------------------------
# Errors and shared YAML loading
# ------------------------------------------------------------------------------------------------

Loc = tuple[str | int, ...]


@dataclass(frozen=True)
class ConfigIssue:
    """One problem in a configuration file: key path (``airships[1].start.yaw_deg``, may be empty),
    message, and the 1-based line it was found on (None when unknown)."""

    key: str
    message: str
    line: int | None = None

    def render(self, path: str) -> str:
        where = f" (line {self.line})" if self.line is not None else ""
        if self.key:
            return f"{path}: {self.key}: {self.message}{where}"
        return f"{path}: {self.message}{where}"


class ConfigFileError(ConfigError):
    """A configuration or mission file that cannot be used. ``str()`` gives one line per issue,
    each starting with the file path. A ConfigError (airship_common.config), so one ``except``
    catches bad scenario, mission and airship model files alike."""

    def __init__(self, path: str | Path, issues: Sequence[ConfigIssue]) -> None:
        self.path = str(path)
        self.issues: tuple[ConfigIssue, ...] = tuple(issues)
        super().__init__("\n".join(i.render(self.path) for i in self.issues))


class ConfigIssues(ValueError):
    """Raised inside a model validator to report problems at key paths *relative* to that model
    (pydantic would otherwise attach them all to the model itself)."""

    def __init__(self, issues: Sequence[tuple[Loc, str]]) -> None:
        self.issues: tuple[tuple[Loc, str], ...] = tuple(issues)
        super().__init__("; ".join(f"{format_loc(loc)}: {msg}" for loc, msg in self.issues))


def format_loc(loc: Iterable[str | int]) -> str:
    """``('airships', 1, 'start', 'yaw_deg')`` -> ``'airships[1].start.yaw_deg'``."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += f".{part}" if out else str(part)
    return out


def _line_for(loc: Loc, lines: dict[Loc, int]) -> int | None:
    for n in range(len(loc), -1, -1):
        if loc[:n] in lines:
            return lines[loc[:n]]
    return None


def _short_repr(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def validation_issues(
    err: ValidationError, lines: dict[Loc, int] | None = None, prefix: Loc = ()
) -> list[ConfigIssue]:
    """Turn a pydantic ValidationError into ConfigIssues with key paths (and lines if known)."""
    lines = lines or {}
    out: list[ConfigIssue] = []
    for e in err.errors():
        loc: Loc = prefix + tuple(e["loc"])
        inner = (e.get("ctx") or {}).get("error")
        if isinstance(inner, ConfigIssues):
            for rel, msg in inner.issues:
                full = loc + tuple(rel)
                out.append(ConfigIssue(format_loc(full), msg, _line_for(full, lines)))
            continue
        msg = e["msg"]
        if msg.startswith("Value error, "):
            msg = msg[len("Value error, ") :]
        elif msg.startswith("Assertion failed, "):
            msg = msg[len("Assertion failed, ") :]
        if e["type"] not in ("missing", "extra_forbidden", "value_error", "assertion_error"):
            inp = e.get("input")
            if not isinstance(inp, (dict, list)):
                msg += f" (got {_short_repr(inp)})"
        out.append(ConfigIssue(format_loc(loc), msg, _line_for(loc, lines)))
    return out


def _walk_yaml(node: yaml.Node, loc: Loc, lines: dict[Loc, int], dups: list[ConfigIssue]) -> None:
    if isinstance(node, yaml.MappingNode):
        seen: dict[Any, int] = {}
        for key_node, value_node in node.value:
            key = key_node.value if isinstance(key_node, yaml.ScalarNode) else str(key_node)
            line = key_node.start_mark.line + 1
            if key in seen and key != "<<":
                dups.append(
                    ConfigIssue(
                        format_loc(loc + (key,)),
                        f"duplicate key (first given on line {seen[key]})",
                        line,
                    )
                )
            seen.setdefault(key, line)
            lines[loc + (key,)] = line
            _walk_yaml(value_node, loc + (key,), lines, dups)
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            lines[loc + (i,)] = item.start_mark.line + 1
            _walk_yaml(item, loc + (i,), lines, dups)


def load_yaml_document(path: str | Path) -> tuple[Any, dict[Loc, int]]:
    """Read one YAML document with ``yaml.SafeLoader``.

    Returns the data and a map from key path to 1-based line number. Raises ConfigFileError for an
    unreadable file, a YAML syntax error (with line and column) or a duplicate mapping key (which
    PyYAML would otherwise silently resolve to the last value).
    """
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigFileError(path, [ConfigIssue("", f"cannot read file: {exc.strerror or exc}")])
    loader = yaml.SafeLoader(text)
    try:
        node = loader.get_single_node()
        lines: dict[Loc, int] = {(): 1}
        if node is None:
            return None, lines
        dups: list[ConfigIssue] = []
        _walk_yaml(node, (), lines, dups)
        if dups:
            raise ConfigFileError(path, dups)
        return loader.construct_document(node), lines
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        problem = exc.problem or str(exc)
        if exc.context:
            problem = f"{exc.context}: {problem}"
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        raise ConfigFileError(path, [ConfigIssue("", f"{where}YAML syntax error: {problem}")])
    except yaml.YAMLError as exc:
        raise ConfigFileError(path, [ConfigIssue("", f"YAML error: {exc}")])
    finally:
        loader.dispose()


ModelT = TypeVar("ModelT", bound=BaseModel)


def validate_yaml_file(
    path: str | Path, model: type[ModelT], context: dict[str, Any] | None = None
) -> ModelT:
    """Load ``path`` and validate it as ``model``; every problem is reported with file, key and
    line in one ConfigFileError."""
    data, lines = load_yaml_document(path)
    if not isinstance(data, dict):
        got = "an empty file" if data is None else type(data).__name__
        raise ConfigFileError(
            path, [ConfigIssue("", f"expected a mapping at top level, got {got}")]
        )
    try:
        return model.model_validate(data, context=context)
    except ValidationError as err:
        raise ConfigFileError(path, validation_issues(err, lines)) from None


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


# ------------------------------------------------------------------------------------------------
# Geodesy
# ------------------------------------------------------------------------------------------------


class GeoPoint(_Strict):
    """A WGS-84 position: latitude and longitude in degrees, altitude ``alt_m`` in metres (AMSL, as
    MAV_FRAME_GLOBAL carries it; used as the ellipsoidal height in local conversions, which is
    consistent because both directions use the same height)."""

    lat_deg: float = Field(ge=-90.0, le=90.0, allow_inf_nan=False)
    lon_deg: float = Field(ge=-180.0, le=180.0, allow_inf_nan=False)
    alt_m: float = Field(allow_inf_nan=False)


def local_to_geodetic(origin: GeoPoint, north_m: float, east_m: float, h_up_m: float) -> GeoPoint:
    """Local north/east/up metres at ``origin`` -> WGS-84 point (pymap3d, exact ENU transform)."""
    lat, lon, alt = pymap3d.enu2geodetic(
        east_m, north_m, h_up_m, origin.lat_deg, origin.lon_deg, origin.alt_m
    )
    return GeoPoint(lat_deg=float(lat), lon_deg=float(lon), alt_m=float(alt))


def geodetic_to_local(
    origin: GeoPoint, lat_deg: float, lon_deg: float, alt_m: float
) -> tuple[float, float, float]:
    """WGS-84 point -> (north_m, east_m, h_up_m) in the local frame at ``origin``."""
    e, n, u = pymap3d.geodetic2enu(
        lat_deg, lon_deg, alt_m, origin.lat_deg, origin.lon_deg, origin.alt_m
    )
    return float(n), float(e), float(u)


# ------------------------------------------------------------------------------------------------
# Mission items
# ------------------------------------------------------------------------------------------------

MAV_FRAME_GLOBAL = _mav.MAV_FRAME_GLOBAL
MAV_FRAME_MISSION = _mav.MAV_FRAME_MISSION
MAV_CMD_NAV_WAYPOINT = _mav.MAV_CMD_NAV_WAYPOINT
MAV_CMD_DO_CHANGE_SPEED = _mav.MAV_CMD_DO_CHANGE_SPEED
SPEED_TYPE_GROUND = 1  # DO_CHANGE_SPEED param1: formation geometry is in the ground frame

# MISSION_ITEM_INT scaling of x/y by frame (MAVLink common.xml, MISSION_ITEM_INT.x/.y).
GLOBAL_FRAMES = frozenset({0, 3, 5, 6, 10, 11})
LOCAL_FRAMES = frozenset({1, 4, 7, 8, 9})
_XY_SCALE = {
    **{f: 1e7 for f in GLOBAL_FRAMES},
    **{f: 1e4 for f in LOCAL_FRAMES},
    MAV_FRAME_MISSION: 1,
}
_INT32 = (-(2**31), 2**31 - 1)


class ItemFieldError(ValueError):
    """A mission item value that does not fit; ``field`` names it (e.g. "x/latitude")."""

    def __init__(self, field: str, message: str) -> None:
        self.field = field
        super().__init__(message)


def _nan_key(v: Any) -> Any:
    return "nan" if isinstance(v, float) and math.isnan(v) else v


class MissionItem(_Strict):
    """One mission item as MISSION_ITEM_INT carries it (seq is its index in ``Mission.items``).

    x, y: degE7 (global frames), metres*1e4 (local frames) or the integer param5/6
    (MAV_FRAME_MISSION). z: altitude (m) or param7. Params may be NaN ("unused/unchanged").
    Equality treats NaN params as equal, so a written-then-read item compares equal.
    """

    frame: int = Field(ge=0, le=255)
    command: int = Field(ge=0, le=65535)
    autocontinue: bool = True
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = Field(0, ge=_INT32[0], le=_INT32[1])
    y: int = Field(0, ge=_INT32[0], le=_INT32[1])
    z: float = 0.0

    @model_validator(mode="after")
    def _known_frame(self) -> MissionItem:
        if self.frame not in _XY_SCALE:
            raise ValueError(
                f"frame {self.frame} is not supported (global {sorted(GLOBAL_FRAMES)}, "
                f"local {sorted(LOCAL_FRAMES)}, mission {MAV_FRAME_MISSION})"
            )
        return self

    def _key(self) -> tuple[Any, ...]:
        return tuple(
            _nan_key(v)
            for v in (
                self.frame,
                self.command,
                self.autocontinue,
                self.param1,
                self.param2,
                self.param3,
                self.param4,
                self.x,
                self.y,
                self.z,
            )
        )

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, MissionItem):
            return NotImplemented
        return self._key() == other._key()

    def __hash__(self) -> int:
        return hash(self._key())

    # --- construction ---------------------------------------------------------------------------

    @classmethod
    def from_file_values(
        cls, frame: int, command: int, params: Sequence[float], autocontinue: bool = True
    ) -> MissionItem:
        """From the 7 float params of a file (.plan ``params``, WPL columns 5-11): param5/6 are
        scaled to x/y by the frame. Raises ValueError naming param5/param6 when they do not fit."""
        if len(params) != 7:
            raise ValueError(f"expected 7 params, got {len(params)}")
        scale = _XY_SCALE.get(frame)
        if scale is None:
            cls(frame=frame, command=command)  # raises the unsupported-frame error
        xy: list[int] = []
        limits = {"x/latitude": 90.0, "y/longitude": 180.0} if frame in GLOBAL_FRAMES else {}
        for name, v in (("x/latitude", params[4]), ("y/longitude", params[5])):
            if not math.isfinite(v):
                if frame == MAV_FRAME_MISSION:
                    # MISSION_ITEM_INT carries param5/6 as int32: "unused" is 0 on the wire.
                    xy.append(0)
                    continue
                raise ItemFieldError(
                    name, f"{name} must be a finite number in frame {frame}, got {v}"
                )
            if name in limits and abs(v) > limits[name]:
                raise ItemFieldError(name, f"{name} = {v} deg is outside +-{limits[name]:g} deg")
            iv = round(v * scale)
            if not _INT32[0] <= iv <= _INT32[1]:
                raise ItemFieldError(
                    name, f"{name} = {v} does not fit MISSION_ITEM_INT in frame {frame}"
                )
            xy.append(iv)
        return cls(
            frame=frame,
            command=command,
            autocontinue=autocontinue,
            param1=params[0],
            param2=params[1],
            param3=params[2],
            param4=params[3],
            x=xy[0],
            y=xy[1],
            z=params[6],
        )

    @classmethod
    def waypoint(
        cls,
        lat_deg: float,
        lon_deg: float,
        alt_m: float,
        acceptance_radius_m: float,
        hold_s: float = 0.0,
    ) -> MissionItem:
        """MAV_CMD_NAV_WAYPOINT in MAV_FRAME_GLOBAL (altitude AMSL, m); yaw param4 NaN = unchanged."""
        return cls.from_file_values(
            MAV_FRAME_GLOBAL,
            MAV_CMD_NAV_WAYPOINT,
            [hold_s, acceptance_radius_m, 0.0, math.nan, lat_deg, lon_deg, alt_m],
        )

    @classmethod
    def waypoint_local(
        cls,
        origin: GeoPoint,
        north_m: float,
        east_m: float,
        h_up_m: float,
        acceptance_radius_m: float,
        hold_s: float = 0.0,
    ) -> MissionItem:
        """A waypoint given in the local north/east/up frame at ``origin``, stored as lat/lon/AMSL."""
        p = local_to_geodetic(origin, north_m, east_m, h_up_m)
        return cls.waypoint(p.lat_deg, p.lon_deg, p.alt_m, acceptance_radius_m, hold_s)

    @classmethod
    def change_speed(cls, speed_mps: float) -> MissionItem:
        """MAV_CMD_DO_CHANGE_SPEED: ground speed ``speed_mps``, throttle unchanged (-1)."""
        return cls(
            frame=MAV_FRAME_MISSION,
            command=MAV_CMD_DO_CHANGE_SPEED,
            param1=SPEED_TYPE_GROUND,
            param2=speed_mps,
            param3=-1.0,
            param4=0.0,
        )

    @classmethod
    def formation_switch(cls, index: int) -> MissionItem:
        """MAV_CMD_FORMATION_SWITCH: param1 = index of the formation in the uploaded set."""
        if index < 0:
            raise ValueError(f"formation index must be >= 0, got {index}")
        return cls(frame=MAV_FRAME_MISSION, command=MAV_CMD_FORMATION_SWITCH, param1=float(index))

    # --- views ----------------------------------------------------------------------------------

    @property
    def is_global(self) -> bool:
        return self.frame in GLOBAL_FRAMES

    @property
    def lat_deg(self) -> float:
        """Latitude (deg); only for global frames."""
        self._require_global()
        return self.x / 1e7

    @property
    def lon_deg(self) -> float:
        """Longitude (deg); only for global frames."""
        self._require_global()
        return self.y / 1e7

    def _require_global(self) -> None:
        if not self.is_global:
            raise ValueError(f"item in frame {self.frame} has no latitude/longitude")

    def file_values(self) -> list[float]:
        """The 7 float params as files carry them (param5/6 unscaled from x/y)."""
        scale = _XY_SCALE[self.frame]
        return [
            self.param1,
            self.param2,
            self.param3,
            self.param4,
            self.x / scale,
            self.y / scale,
            self.z,
        ]

    def local_neu(self, origin: GeoPoint) -> tuple[float, float, float]:
        """(north_m, east_m, h_up_m) of an AMSL global item (frames 0 and 5) relative to ``origin``."""
        if self.frame not in (0, 5):
            raise ValueError(f"local position needs an AMSL frame (0 or 5), item has {self.frame}")
        return geodetic_to_local(origin, self.lat_deg, self.lon_deg, self.z)

    def to_mavlink(
        self,
        seq: int,
        target_system: int,
        target_component: int,
        current: int = 0,
        mission_type: int = _mav.MAV_MISSION_TYPE_MISSION,
    ) -> _mav.MAVLink_mission_item_int_message:
        """The MISSION_ITEM_INT message for this item at sequence number ``seq``."""
        return _mav.MAVLink_mission_item_int_message(
            target_system,
            target_component,
            seq,
            self.frame,
            self.command,
            current,
            int(self.autocontinue),
            self.param1,
            self.param2,
            self.param3,
            self.param4,
            self.x,
            self.y,
            self.z,
            mission_type,
        )

    @classmethod
    def from_mavlink(cls, msg: Any) -> MissionItem:
        """From a received MISSION_ITEM_INT (or the legacy float MISSION_ITEM, scaled by frame)."""
        if msg.get_type() == "MISSION_ITEM":
            return cls.from_file_values(
                msg.frame,
                msg.command,
                [msg.param1, msg.param2, msg.param3, msg.param4, msg.x, msg.y, msg.z],
                bool(msg.autocontinue),
            )
        return cls(
            frame=msg.frame,
            command=msg.command,
            autocontinue=bool(msg.autocontinue),
            param1=msg.param1,
            param2=msg.param2,
            param3=msg.param3,
            param4=msg.param4,
            x=msg.x,
            y=msg.y,
            z=msg.z,
        )


class Mission(_Strict):
    """A mission for the lead: its home position and its items in upload order."""

    home: GeoPoint
    items: tuple[MissionItem, ...] = ()

    def formation_switches(self) -> list[tuple[int, int]]:
        """(seq, formation index) of every formation-switch item."""
        return [
            (i, int(it.param1))
            for i, it in enumerate(self.items)
            if it.command == MAV_CMD_FORMATION_SWITCH
        ]


# ------------------------------------------------------------------------------------------------
# YAML mission schema (shared with scenario files)
# ------------------------------------------------------------------------------------------------


class WaypointSpec(_Strict):
    """A waypoint: horizontal position either local (north_m, east_m) or global (lat_deg, lon_deg);
    height either local h_up_m (metres above the scenario origin) or alt_m (AMSL)."""

    north_m: float | None = Field(None, allow_inf_nan=False)
    east_m: float | None = Field(None, allow_inf_nan=False)
    lat_deg: float | None = Field(None, ge=-90.0, le=90.0, allow_inf_nan=False)
    lon_deg: float | None = Field(None, ge=-180.0, le=180.0, allow_inf_nan=False)
    h_up_m: float | None = Field(None, allow_inf_nan=False)
    alt_m: float | None = Field(None, allow_inf_nan=False)
    acceptance_radius_m: float | None = Field(None, gt=0.0, allow_inf_nan=False)
    hold_s: float = Field(0.0, ge=0.0, allow_inf_nan=False)

    @model_validator(mode="after")
    def _one_position(self) -> WaypointSpec:
        issues: list[tuple[Loc, str]] = []
        local = (self.north_m, self.east_m)
        geo = (self.lat_deg, self.lon_deg)
        for names, pair in ((("north_m", "east_m"), local), (("lat_deg", "lon_deg"), geo)):
            if (pair[0] is None) != (pair[1] is None):
                missing = names[0] if pair[0] is None else names[1]
                issues.append(((missing,), f"{names[0]} and {names[1]} go together"))
        if not issues:
            if all(v is None for v in local + geo):
                issues.append(((), "give the position as north_m/east_m or as lat_deg/lon_deg"))
            elif all(v is not None for v in local + geo):
                issues.append(((), "give north_m/east_m or lat_deg/lon_deg, not both"))
        if (self.h_up_m is None) == (self.alt_m is None):
            issues.append(((), "give exactly one of h_up_m (above the origin) or alt_m (AMSL)"))
        if issues:
            raise ConfigIssues(issues)
        return self

    @property
    def is_local(self) -> bool:
        """True when any coordinate needs the local origin to be turned into lat/lon/alt."""
        return self.north_m is not None or self.h_up_m is not None

    def to_item(self, origin: GeoPoint | None, default_radius_m: float) -> MissionItem:
        if self.is_local and origin is None:
            raise ValueError("a local waypoint (north_m/east_m/h_up_m) needs an origin")
        if self.north_m is not None and self.east_m is not None:
            assert origin is not None
            # Same transform (pymap3d ENU) as the inverse MissionItem.local_neu, so a local
            # waypoint read back from lat/lon/alt gives the numbers that were written.
            p = local_to_geodetic(origin, self.north_m, self.east_m, self.h_up_m or 0.0)
            lat, lon = p.lat_deg, p.lon_deg
            alt = p.alt_m if self.alt_m is None else self.alt_m
        else:
            assert self.lat_deg is not None and self.lon_deg is not None
            lat, lon = self.lat_deg, self.lon_deg
            if self.alt_m is not None:
                alt = self.alt_m
            else:
                assert origin is not None and self.h_up_m is not None
                alt = origin.alt_m + self.h_up_m
        radius = (
            self.acceptance_radius_m if self.acceptance_radius_m is not None else default_radius_m
        )
        return MissionItem.waypoint(lat, lon, alt, radius, self.hold_s)


class RawItemSpec(_Strict):
    """Any MAVLink mission item, with params 5-7 as files carry them (x/y in degrees for global
    frames, metres for local frames)."""

    frame: int
    command: int
    autocontinue: bool = True
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: float = 0.0
    y: float = 0.0
    z: float = 0.0

    @model_validator(mode="after")
    def _fits(self) -> RawItemSpec:
        if self.frame not in _XY_SCALE:
            raise ConfigIssues([(("frame",), f"frame {self.frame} is not supported")])
        try:
            self.to_item()
        except ItemFieldError as exc:
            raise ConfigIssues([(("x",) if exc.field.startswith("x") else ("y",), str(exc))])
        except ValidationError as err:
            raise ConfigIssues(
                [((format_loc(e["loc"]) or "command",), e["msg"]) for e in err.errors()]
            )
        return self

    def to_item(self) -> MissionItem:
        return MissionItem.from_file_values(
            self.frame,
            self.command,
            [self.param1, self.param2, self.param3, self.param4, self.x, self.y, self.z],
            self.autocontinue,
        )


_ITEM_KINDS = ("waypoint", "speed_mps", "formation", "formation_index", "mavlink")


class MissionItemSpec(_Strict):
    """One mission entry; exactly one key is set:

    - ``waypoint``: a WaypointSpec,
    - ``speed_mps``: DO_CHANGE_SPEED to this ground speed (m/s),
    - ``formation``: switch to the formation of this NAME (resolved to its index in the set),
    - ``formation_index``: switch to the formation at this index,
    - ``mavlink``: a raw item (RawItemSpec).
    """

    waypoint: WaypointSpec | None = None
    speed_mps: float | None = Field(None, gt=0.0, allow_inf_nan=False)
    formation: str | None = Field(None, min_length=1)
    formation_index: int | None = Field(None, ge=0)
    mavlink: RawItemSpec | None = None

    @model_validator(mode="after")
    def _exactly_one(self) -> MissionItemSpec:
        given = [k for k in _ITEM_KINDS if getattr(self, k) is not None]
        if len(given) != 1:
            got = ", ".join(given) if given else "none"
            raise ValueError(
                f"a mission item needs exactly one of {', '.join(_ITEM_KINDS)}; got {got}"
            )
        return self


class MissionSpec(_Strict):
    """The lead's mission as written in YAML.

    ``acceptance_radius_m``: default waypoint acceptance radius (m). ``cruise_speed_mps``: if set,
    a DO_CHANGE_SPEED item to this ground speed is put first. ``items``: the entries in order.
    """

    acceptance_radius_m: float = Field(10.0, gt=0.0, allow_inf_nan=False)
    cruise_speed_mps: float | None = Field(None, gt=0.0, allow_inf_nan=False)
    items: list[MissionItemSpec] = Field(min_length=1)

    @model_validator(mode="after")
    def _has_waypoint(self) -> MissionSpec:
        if not any(
            it.waypoint is not None
            or (it.mavlink is not None and it.mavlink.command == MAV_CMD_NAV_WAYPOINT)
            for it in self.items
        ):
            raise ConfigIssues([(("items",), "the mission needs at least one waypoint")])
        return self

    def reference_issues(
        self, formation_names: Sequence[str] | None, has_origin: bool
    ) -> list[tuple[Loc, str]]:
        """Problems that need outside knowledge: formation names/indices and local coordinates."""
        issues: list[tuple[Loc, str]] = []
        for i, it in enumerate(self.items):
            if it.formation is not None:
                if formation_names is None:
                    issues.append(
                        (
                            ("items", i, "formation"),
                            "switch by name needs the list of formation names",
                        )
                    )
                elif it.formation not in formation_names:
                    issues.append(
                        (
                            ("items", i, "formation"),
                            (
                                f"unknown formation {it.formation!r}; known: "
                                f"{', '.join(formation_names) or 'none'}"
                            ),
                        )
                    )
            if (
                it.formation_index is not None
                and formation_names is not None
                and it.formation_index >= len(formation_names)
            ):
                issues.append(
                    (
                        ("items", i, "formation_index"),
                        (
                            f"index {it.formation_index} is past the last formation "
                            f"({len(formation_names)} defined)"
                        ),
                    )
                )
            if it.waypoint is not None and it.waypoint.is_local and not has_origin:
                issues.append(
                    (
                        ("items", i, "waypoint"),
                        "local coordinates (north_m/east_m/h_up_m) need an origin",
                    )
                )
        return issues

    def to_items(
        self, origin: GeoPoint | None, formation_names: Sequence[str] | None = None
    ) -> tuple[MissionItem, ...]:
        """The MAVLink items, formation switches resolved from names to indices."""
        issues = self.reference_issues(formation_names, origin is not None)
        if issues:
            raise ConfigIssues(issues)
        out: list[MissionItem] = []
        if self.cruise_speed_mps is not None:
            out.append(MissionItem.change_speed(self.cruise_speed_mps))
        for it in self.items:
            if it.waypoint is not None:
                out.append(it.waypoint.to_item(origin, self.acceptance_radius_m))
            elif it.speed_mps is not None:
                out.append(MissionItem.change_speed(it.speed_mps))
            elif it.formation is not None:
                assert formation_names is not None
                out.append(MissionItem.formation_switch(list(formation_names).index(it.formation)))
            elif it.formation_index is not None:
                out.append(MissionItem.formation_switch(it.formation_index))
            else:
                assert it.mavlink is not None
                out.append(it.mavlink.to_item())
        return tuple(out)


class MissionFileSpec(MissionSpec):
    """A stand-alone YAML mission file: the MissionSpec keys plus

    - ``origin``: GeoPoint for local coordinates (north_m/east_m/h_up_m),
    - ``home``: GeoPoint of the vehicle's home (defaults to ``origin``),
    - ``formations``: formation names in upload order, to resolve ``formation: NAME``.
    """

    origin: GeoPoint | None = None
    home: GeoPoint | None = None
    formations: list[str] | None = None

    @model_validator(mode="after")
    def _references(self) -> MissionFileSpec:
        issues = self.reference_issues(self.formations, self.origin is not None)
        if self.home is None and self.origin is None:
            issues.append(((), "give home (or origin, which then is the home)"))
        if self.formations is not None and len(set(self.formations)) != len(self.formations):
            issues.append((("formations",), "formation names must be unique"))
        if issues:
            raise ConfigIssues(issues)
        return self

    def to_mission(self) -> Mission:
        home = self.home if self.home is not None else self.origin
        assert home is not None
        return Mission(home=home, items=self.to_items(self.origin, self.formations))


# ------------------------------------------------------------------------------------------------
# YAML reader / writer
# ------------------------------------------------------------------------------------------------


def read_yaml_mission(path: str | Path) -> Mission:
    """Read a YAML mission file (MissionFileSpec)."""
    return validate_yaml_file(path, MissionFileSpec).to_mission()


def _yaml_entry(item: MissionItem, formation_names: Sequence[str] | None) -> dict[str, Any]:
    if (
        item.command == MAV_CMD_NAV_WAYPOINT
        and item.frame == MAV_FRAME_GLOBAL
        and item.param3 == 0.0
        and math.isnan(item.param4)
        and item.param2 > 0.0
        and item.autocontinue
    ):
        wp: dict[str, Any] = {
            "lat_deg": item.lat_deg,
            "lon_deg": item.lon_deg,
            "alt_m": item.z,
            "acceptance_radius_m": item.param2,
        }
        if item.param1 != 0.0:
            wp["hold_s"] = item.param1
        return {"waypoint": wp}
    if item == MissionItem.change_speed(item.param2) and item.param2 > 0.0:
        return {"speed_mps": item.param2}
    if (
        item.command == MAV_CMD_FORMATION_SWITCH
        and float(item.param1).is_integer()
        and item.param1 >= 0
        and item == MissionItem.formation_switch(int(item.param1))
    ):
        idx = int(item.param1)
        if formation_names is not None and idx < len(formation_names):
            return {"formation": formation_names[idx]}
        return {"formation_index": idx}
    v = item.file_values()
    return {
        "mavlink": {
            "frame": item.frame,
            "command": item.command,
            "autocontinue": item.autocontinue,
            "param1": v[0],
            "param2": v[1],
            "param3": v[2],
            "param4": v[3],
            "x": v[4],
            "y": v[5],
            "z": v[6],
        }
    }


def write_yaml_mission(
    path: str | Path, mission: Mission, formation_names: Sequence[str] | None = None
) -> None:
    """Write ``mission`` as a YAML mission file (waypoints in lat/lon/AMSL, switches by name when
    ``formation_names`` is given)."""
    if not mission.items:
        raise ValueError("a YAML mission needs at least one item")
    doc: dict[str, Any] = {"home": mission.home.model_dump()}
    if formation_names is not None:
        doc["formations"] = list(formation_names)
    doc["items"] = [_yaml_entry(it, formation_names) for it in mission.items]
    Path(path).write_text(
        "# Mission written by ground_station.mission_files\n"
        + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None),
        encoding="utf-8",
    )


# ------------------------------------------------------------------------------------------------
# QGroundControl .plan
# ------------------------------------------------------------------------------------------------


class _PlanItem(BaseModel):
    """A .plan SimpleItem (QGC writes more keys, e.g. Altitude/AltitudeMode; they are ignored:
    the MAVLink fields are authoritative)."""

    model_config = ConfigDict(extra="ignore")
    type: str
    command: StrictInt = Field(ge=0, le=65535)
    frame: StrictInt = Field(ge=0, le=255)
    params: list[float | None] = Field(min_length=7, max_length=7)
    autoContinue: StrictBool = True


def read_plan(path: str | Path) -> Mission:
    """Read a QGroundControl .plan file (mission.items SimpleItems, mission.plannedHomePosition).
    ComplexItems (survey, corridor scan, structure scan) are rejected: they only become MAVLink
    items inside QGroundControl."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigFileError(path, [ConfigIssue("", f"cannot read file: {exc.strerror or exc}")])
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ConfigFileError(
            path,
            [
                ConfigIssue(
                    "", f"line {exc.lineno}, column {exc.colno}: JSON syntax error: {exc.msg}"
                )
            ],
        )

    def fail(key: Loc, msg: str) -> ConfigFileError:
        return ConfigFileError(path, [ConfigIssue(format_loc(key), msg)])

    if not isinstance(doc, dict):
        raise fail((), "expected a JSON object at top level")
    if doc.get("fileType") != "Plan":
        raise fail(("fileType",), f'must be "Plan", got {_short_repr(doc.get("fileType"))}')
    mission = doc.get("mission")
    if not isinstance(mission, dict):
        raise fail(("mission",), "missing or not an object")
    if mission.get("version") != 2:
        raise fail(
            ("mission", "version"),
            f"only mission version 2 is supported, got {_short_repr(mission.get('version'))}",
        )
    hp = mission.get("plannedHomePosition")
    if (
        not isinstance(hp, list)
        or len(hp) != 3
        or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in hp)
    ):
        raise fail(
            ("mission", "plannedHomePosition"),
            f"must be [latitude_deg, longitude_deg, altitude_m], got {_short_repr(hp)}",
        )
    try:
        home = GeoPoint(lat_deg=hp[0], lon_deg=hp[1], alt_m=hp[2])
    except ValidationError as err:
        raise ConfigFileError(
            path, validation_issues(err, prefix=("mission", "plannedHomePosition"))
        )
    raw_items = mission.get("items")
    if not isinstance(raw_items, list):
        raise fail(("mission", "items"), "missing or not a list")
    items: list[MissionItem] = []
    issues: list[ConfigIssue] = []
    for i, raw in enumerate(raw_items):
        loc: Loc = ("mission", "items", i)
        if not isinstance(raw, dict):
            issues.append(ConfigIssue(format_loc(loc), "expected an object"))
            continue
        kind = raw.get("type")
        if kind == "ComplexItem":
            issues.append(
                ConfigIssue(
                    format_loc(loc + ("type",)),
                    (
                        f"ComplexItem ({raw.get('complexItemType', 'unknown kind')}) is not supported: "
                        "only SimpleItem entries map to MAVLink mission items. Upload the plan from "
                        "QGroundControl instead, or export its expanded waypoints"
                    ),
                )
            )
            continue
        if kind != "SimpleItem":
            issues.append(
                ConfigIssue(
                    format_loc(loc + ("type",)), f'expected "SimpleItem", got {_short_repr(kind)}'
                )
            )
            continue
        try:
            pi = _PlanItem.model_validate(raw)
            params = [math.nan if p is None else float(p) for p in pi.params]
            items.append(
                MissionItem.from_file_values(pi.frame, pi.command, params, pi.autoContinue)
            )
        except ValidationError as err:
            issues.extend(validation_issues(err, prefix=loc))
        except ItemFieldError as exc:
            slot = 4 if exc.field.startswith("x") else 5
            issues.append(ConfigIssue(format_loc(loc + ("params", slot)), str(exc)))
    if issues:
        raise ConfigFileError(path, issues)
    return Mission(home=home, items=tuple(items))


def _json_num(v: float) -> float | None:
    return None if math.isnan(v) else v


def write_plan(path: str | Path, mission: Mission) -> None:
    """Write ``mission`` as a QGroundControl .plan (mission version 2, SimpleItems only)."""
    speeds = [it.param2 for it in mission.items if it.command == MAV_CMD_DO_CHANGE_SPEED]
    cruise = speeds[0] if speeds else 3.0
    items = [
        {
            "autoContinue": it.autocontinue,
            "command": it.command,
            "doJumpId": seq + 1,
            "frame": it.frame,
            "params": [_json_num(v) for v in it.file_values()],
            "type": "SimpleItem",
        }
        for seq, it in enumerate(mission.items)
    ]
    doc = {
        "fileType": "Plan",
        "geoFence": {"circles": [], "polygons": [], "version": 2},
        "groundStation": "airship-gcs",
        "mission": {
            "cruiseSpeed": cruise,
            "firmwareType": _mav.MAV_AUTOPILOT_GENERIC,
            "hoverSpeed": cruise,
            "items": items,
            "plannedHomePosition": [mission.home.lat_deg, mission.home.lon_deg, mission.home.alt_m],
            "vehicleType": _mav.MAV_TYPE_AIRSHIP,
            "version": 2,
        },
        "rallyPoints": {"points": [], "version": 2},
        "version": 1,
    }
    Path(path).write_text(json.dumps(doc, indent=4, allow_nan=False) + "\n", encoding="utf-8")


# ------------------------------------------------------------------------------------------------
# QGC WPL 110
# ------------------------------------------------------------------------------------------------

WPL_HEADER = "QGC WPL 110"
_WPL_FIELDS = (
    "seq",
    "current",
    "frame",
    "command",
    "param1",
    "param2",
    "param3",
    "param4",
    "x/latitude",
    "y/longitude",
    "z/altitude",
    "autocontinue",
)


def read_wpl(path: str | Path) -> Mission:
    """Read a ``QGC WPL 110`` file: 12 tab- (or space-) separated columns per line, lines starting
    with '#' are comments (MAVProxy writes them), seq 0 is the home position."""
    try:
        lines = Path(path).read_text(encoding="utf-8").splitlines()
    except OSError as exc:
        raise ConfigFileError(path, [ConfigIssue("", f"cannot read file: {exc.strerror or exc}")])

    def fail(line_no: int, field: str, msg: str) -> ConfigFileError:
        key = f"field {field}" if field else ""
        return ConfigFileError(path, [ConfigIssue(key, msg, line_no)])

    if not lines or lines[0].strip() != WPL_HEADER:
        got = lines[0].strip() if lines else "an empty file"
        raise fail(1, "", f"expected the header {WPL_HEADER!r}, got {_short_repr(got)}")
    home: GeoPoint | None = None
    items: list[MissionItem] = []
    expected_seq = 0
    for line_no, line in enumerate(lines[1:], start=2):
        text = line.strip()
        if not text or text.startswith("#"):
            continue
        cols = text.split()
        if len(cols) != 12:
            raise fail(
                line_no, "", f"expected 12 columns ({', '.join(_WPL_FIELDS)}), got {len(cols)}"
            )
        ints: dict[str, int] = {}
        for idx in (0, 1, 2, 3, 11):
            try:
                ints[_WPL_FIELDS[idx]] = int(cols[idx])
            except ValueError:
                raise fail(
                    line_no, _WPL_FIELDS[idx], f"expected an integer, got {cols[idx]!r}"
                ) from None
        floats: list[float] = []
        for idx in range(4, 11):
            try:
                floats.append(float(cols[idx]))
            except ValueError:
                raise fail(
                    line_no, _WPL_FIELDS[idx], f"expected a number, got {cols[idx]!r}"
                ) from None
        if ints["seq"] != expected_seq:
            raise fail(
                line_no,
                "seq",
                f"expected {expected_seq} (items must be numbered in order), got {ints['seq']}",
            )
        for flag in ("current", "autocontinue"):
            if ints[flag] not in (0, 1):
                raise fail(line_no, flag, f"must be 0 or 1, got {ints[flag]}")
        expected_seq += 1
        if ints["seq"] == 0:
            # Mission Planner writes command 0 for home; pymavlink's loader turns it into 16.
            if (
                ints["command"] not in (0, MAV_CMD_NAV_WAYPOINT)
                or ints["frame"] != MAV_FRAME_GLOBAL
            ):
                raise fail(
                    line_no,
                    "frame",
                    "seq 0 must be the home position: command 16 in "
                    f"frame 0 (AMSL), got command {ints['command']} "
                    f"frame {ints['frame']}",
                )
            try:
                home = GeoPoint(lat_deg=floats[4], lon_deg=floats[5], alt_m=floats[6])
            except ValidationError as err:
                iss = validation_issues(err)
                raise fail(line_no, iss[0].key, iss[0].message) from None
            continue
        try:
            items.append(
                MissionItem.from_file_values(
                    ints["frame"], ints["command"], floats, bool(ints["autocontinue"])
                )
            )
        except ValidationError as err:
            iss = validation_issues(err)
            raise fail(line_no, iss[0].key or "frame", iss[0].message) from None
        except ItemFieldError as exc:
            raise fail(line_no, exc.field, str(exc)) from None
    if home is None:
        raise fail(len(lines), "", "no home line (seq 0)")
    return Mission(home=home, items=tuple(items))


def _wpl_num(v: float) -> str:
    if math.isnan(v):
        return "nan"
    return repr(float(v))


def write_wpl(path: str | Path, mission: Mission) -> None:
    """Write ``mission`` as ``QGC WPL 110`` (tab-separated, home at seq 0), the form MAVProxy
    ``wp load`` reads. Latitude/longitude get 7 decimals, which is exactly degE7."""
    out = [WPL_HEADER]
    h = mission.home
    out.append(
        "\t".join(
            [
                "0",
                "1",
                str(MAV_FRAME_GLOBAL),
                str(MAV_CMD_NAV_WAYPOINT),
                "0",
                "0",
                "0",
                "0",
                repr(h.lat_deg),
                repr(h.lon_deg),
                repr(h.alt_m),
                "1",
            ]
        )
    )
    for seq, it in enumerate(mission.items, start=1):
        scale = _XY_SCALE[it.frame]
        if scale == 1e7:
            x, y = f"{it.x / 1e7:.7f}", f"{it.y / 1e7:.7f}"
        elif scale == 1e4:
            x, y = f"{it.x / 1e4:.4f}", f"{it.y / 1e4:.4f}"
        else:
            x, y = str(it.x), str(it.y)
        out.append(
            "\t".join(
                [
                    str(seq),
                    "0",
                    str(it.frame),
                    str(it.command),
                    _wpl_num(it.param1),
                    _wpl_num(it.param2),
                    _wpl_num(it.param3),
                    _wpl_num(it.param4),
                    x,
                    y,
                    _wpl_num(it.z),
                    str(int(it.autocontinue)),
                ]
            )
        )
    Path(path).write_text("\n".join(out) + "\n", encoding="utf-8")


# ------------------------------------------------------------------------------------------------
# Dispatch by file type
# ------------------------------------------------------------------------------------------------


def read_mission(path: str | Path) -> Mission:
    """Read a mission from YAML (.yaml/.yml), QGroundControl (.plan) or WPL (any file whose first
    line is ``QGC WPL 110``, e.g. .txt or .waypoints)."""
    suffix = Path(path).suffix.lower()
    if suffix in (".yaml", ".yml"):
        return read_yaml_mission(path)
    if suffix == ".plan":
        return read_plan(path)
    return read_wpl(path)


def write_mission(
    path: str | Path, mission: Mission, formation_names: Sequence[str] | None = None
) -> None:
    """Write ``mission`` in the format given by the suffix: .yaml/.yml, .plan, else WPL 110."""
    suffix = Path(path).suffix.lower()
    if suffix in (".yaml", ".yml"):
        write_yaml_mission(path, mission, formation_names)
    elif suffix == ".plan":
        write_plan(path, mission)
    else:
        write_wpl(path, mission)
