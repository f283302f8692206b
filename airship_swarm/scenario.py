"""Scenario files: one YAML document read once into typed, validated objects.

``load_scenario(path)`` returns a :class:`Scenario`: origin, airships (MAVLink system ids, model
files, start poses), wind and turbulence, obstacles, the named formation matrices (each checked
with ``autopilot.formation.FormationMatrix``, i.e. eq. 26), the lead's mission with formation
switches by name, success criteria, simulation settings and an optional multi-host bus section.

Degrees only in YAML; radians and SI are exposed through properties (``yaw_rad``,
``dgamma_d_rad``, ``bearing_error_max_rad`` ...), and the formation set as FormationMatrix objects.
Every problem raises :class:`ScenarioError` naming the file, the key path and the line, e.g.
``configs/scenarios/x.yaml: airships[1].start.yaw_deg: Input should be a valid number (line 12)``.
The key-by-key reference is docs/scenarios.md.
"""

from __future__ import annotations

import ipaddress
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PrivateAttr,
    ValidationInfo,
    field_validator,
    model_validator,
)

from airship_common.config import ConfigError, load_yaml_model
from airship_common.zenoh_config import DEFAULT_LEASE_MS, LEASE_MS_MAX, LEASE_MS_MIN, read_credentials
from airship_sitl.environment.config import WindConfig
from airship_sitl.physics.params import AirshipModelCfg
from airship_swarm import feasibility
from airship_swarm.controller_spec import ControllerSpec
from autopilot.formation import FormationError, FormationMatrix
from ground_station.mission_files import (
    format_loc,
    MAV_CMD_NAV_WAYPOINT,
    ConfigFileError,
    ConfigIssues,
    GeoPoint,
    Loc,
    Mission,
    MissionSpec,
    local_to_geodetic,
    validate_yaml_file,
)

REPO_ROOT = Path(__file__).resolve().parents[1]
AIRSHIP_MODELS_DIR = REPO_ROOT / "configs" / "airships"
"""Relative airship model paths are looked up here."""

MAX_SYSID = 254  # 255 is the ground station's system id (airship_common.mavlink_ids)


class ScenarioError(ConfigFileError):
    """A scenario file that cannot be used; one line per problem, each naming file and key."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


def _finite(**kw: Any) -> Any:
    return Field(allow_inf_nan=False, **kw)


# ------------------------------------------------------------------------------------------------
# Sections
# ------------------------------------------------------------------------------------------------


class Origin(GeoPoint):
    """Origin of the local NED frame: lat_deg, lon_deg (WGS-84, deg), alt_m (m AMSL), and agl_m,
    the height (m) of the origin above the ground beneath it (wind shear and turbulence use
    height above ground: h_agl = agl_m + h_up)."""

    agl_m: float = _finite(default=0.0, ge=0.0)

    @property
    def geo(self) -> GeoPoint:
        return GeoPoint(lat_deg=self.lat_deg, lon_deg=self.lon_deg, alt_m=self.alt_m)


class StartPose(_Strict):
    """Start position in the local frame (m: north, east, up above the origin) and yaw (deg,
    clockwise from north)."""

    north_m: float = _finite()
    east_m: float = _finite()
    h_up_m: float = _finite()
    yaw_deg: float = _finite(ge=-360.0, le=360.0)

    @property
    def yaw_rad(self) -> float:
        """Yaw wrapped to (-pi, pi], rad."""
        a = math.remainder(math.radians(self.yaw_deg), 2.0 * math.pi)
        return math.pi if a == -math.pi else a

    @property
    def p_ned_m(self) -> tuple[float, float, float]:
        """(north, east, down) position, m."""
        return (self.north_m, self.east_m, -self.h_up_m)


class AirshipSpec(_Strict):
    """One airship: id (= MAVLink system id, 1..254), model file (relative to configs/airships,
    or absolute; stored resolved and checked to exist), start pose."""

    id: int = Field(ge=1, le=MAX_SYSID)
    model: Path
    start: StartPose

    _airship_model: AirshipModelCfg | None = PrivateAttr(default=None)

    @field_validator("model")
    @classmethod
    def _resolve_model(cls, v: Path, info: ValidationInfo) -> Path:
        base = Path((info.context or {}).get("airships_dir", AIRSHIP_MODELS_DIR))
        p = v if v.is_absolute() else base / v
        if not p.is_file():
            raise ValueError(f"airship model file not found: {p}")
        return p.resolve()

    @model_validator(mode="after")
    def _read_model(self, info: ValidationInfo) -> AirshipSpec:
        cache = (info.context or {}).setdefault("_model_cache", {})
        if self.model not in cache:
            # The schema only (not the derived matrices): a broken model file is reported when
            # the scenario is checked, not when the airship process starts.
            try:
                cache[self.model] = load_yaml_model(self.model, AirshipModelCfg)
            except ConfigError as exc:
                cache[self.model] = exc
        got = cache[self.model]
        if isinstance(got, Exception):
            raise ConfigIssues([(("model",), f"invalid airship model: {got}")])
        self._airship_model = got
        return self

    @property
    def airship_model(self) -> AirshipModelCfg:
        """The model file's validated configuration (airship_sitl.physics.params.AirshipModelCfg)."""
        assert self._airship_model is not None
        return self._airship_model


class ObstacleSpec(_Strict):
    """A vertical cylinder: centre north_m/east_m (m, local), radius_m (m), top_h_up_m (m above the
    origin; None = unbounded, the paper's obstacles are avoided by heading, not by climbing)."""

    name: str | None = None
    north_m: float = _finite()
    east_m: float = _finite()
    radius_m: float = _finite(gt=0.0)
    top_h_up_m: float | None = _finite(default=None)

    def contains(self, north_m: float, east_m: float, h_up_m: float, margin_m: float = 0.0) -> bool:
        """True when the point lies inside the cylinder grown by margin_m."""
        if self.top_h_up_m is not None and h_up_m > self.top_h_up_m + margin_m:
            return False
        return math.hypot(north_m - self.north_m, east_m - self.east_m) < self.radius_m + margin_m


class FormationRowSpec(_Strict):
    """One row of a formation matrix (eq. 26, autopilot.formation): airship id, its leader (0 for
    the lead), l_d_m (m; lead: stop distance short of the target), dgamma_d_deg (deg, > 0 =
    follower on its leader's right; lead: 0), dh_m (m above its leader; lead: formation altitude
    h_up)."""

    id: int = Field(ge=1, le=MAX_SYSID)
    leader: int = Field(ge=0, le=MAX_SYSID)
    l_d_m: float = _finite()
    dgamma_d_deg: float = _finite(ge=-180.0, le=180.0)
    dh_m: float = _finite()

    @property
    def dgamma_d_rad(self) -> float:
        return math.radians(self.dgamma_d_deg)


class FormationSpec(_Strict):
    """A named formation matrix; its position in ``formations`` is its index in the uploaded set
    (the param1 of a formation-switch mission item)."""

    name: str = Field(min_length=1, pattern=r"^[A-Za-z0-9_.-]+$")
    description: str = ""
    rows: list[FormationRowSpec] = Field(min_length=1)

    @model_validator(mode="after")
    def _eq26(self) -> FormationSpec:
        index_of: dict[int, int] = {}
        for j, row in enumerate(self.rows):
            if row.id in index_of:
                raise ConfigIssues(
                    [(("rows", j, "id"), f"airship {row.id} already has row {index_of[row.id]}")]
                )
            index_of[row.id] = j
        try:
            self._matrix = FormationMatrix.from_rows(r.model_dump() for r in self.rows)
        except FormationError as exc:
            j = index_of.get(exc.airship_id) if exc.airship_id is not None else None
            loc: Loc = ("rows", j) if j is not None else ("rows",)
            if exc.rule.startswith("every leader is") and j is not None:
                loc = loc + ("leader",)
            raise ConfigIssues([(loc, f"{exc.detail} (rule: {exc.rule})")]) from None
        return self

    _matrix: FormationMatrix = PrivateAttr()

    @property
    def matrix(self) -> FormationMatrix:
        """The validated formation matrix (SI, radians)."""
        return self._matrix

    @property
    def lead_id(self) -> int:
        return self._matrix.lead_id


class SuccessCriteria(_Strict):
    """When a run passes (airship-swarm run exits 0 exactly when all hold).

    distance_error_max_pct: |l - l_d| <= this % of l_d for every follower once settled.
    bearing_error_max_deg: bearing error (deg) once settled.
    settle_time_s: allowance (s of sim time) after the start and after each formation switch
        before the two error bounds are judged.
    min_separation_m: safety distance: no two airships' centres closer than this (3-D, m).
    lead_target_radius_m: the lead ends within this distance (m, horizontal) of its final waypoint.
    max_sim_duration_s: the run is stopped (and fails if not done) after this much sim time.
    min_obstacle_clearance_m: optional; every airship's centre stays this far (m) outside every
        obstacle's surface.
    ignore_errors_near_obstacles_m: optional; formation errors are not judged while an airship is
        within this distance (m) of an obstacle surface (the paper keeps formation there only "as
        close as possible").
    ignore_errors_final_approach_m: optional; formation errors are not judged once the lead is
        within this horizontal distance (m) of its final waypoint on its last leg (it decelerates
        to stop there, and a follower of a stopping leader has no steady slot).
    turn_settle_time_s: allowance (s) after each of the lead's turn windows before the error
        bounds are judged again (docs/report.md, turn windows); default settle_time_s.
    bearing_reference: the leader direction the bearing error is measured from: "heading"
        (psi_L from ATTITUDE), "course" (the leader's smoothed ground course; its heading below
        0.3 m/s ground speed), or "track" (the course of the lead's current leg, for every
        leader: the formation's frame), the last two judging the formation's shape over ground.
    lead_cross_track_max_m: optional; the lead's distance (m) to its current leg's line, judged
        on each leg once established (leg_settle_time_s after the previous turn window).
    leg_settle_time_s: allowance (s) after a turn window (and after the mission start) before
        the lead's cross-track error is judged on the next leg.
    waypoints_passed: when true, every nav waypoint must be reported reached, in order, and none
        orbited (docs/report.md).
    """

    distance_error_max_pct: float = _finite(gt=0.0, le=100.0)
    bearing_error_max_deg: float = _finite(gt=0.0, le=180.0)
    settle_time_s: float = _finite(ge=0.0)
    min_separation_m: float = _finite(gt=0.0)
    lead_target_radius_m: float = _finite(gt=0.0)
    max_sim_duration_s: float = _finite(gt=0.0)
    min_obstacle_clearance_m: float | None = _finite(default=None, ge=0.0)
    ignore_errors_near_obstacles_m: float | None = _finite(default=None, ge=0.0)
    ignore_errors_final_approach_m: float | None = _finite(default=None, ge=0.0)
    turn_settle_time_s: float | None = _finite(default=None, ge=0.0)
    bearing_reference: Literal["heading", "course", "track"] = "heading"
    lead_cross_track_max_m: float | None = _finite(default=None, gt=0.0)
    leg_settle_time_s: float = _finite(default=30.0, ge=0.0)
    waypoints_passed: bool = False

    @property
    def turn_settle_s(self) -> float:
        """Allowance (s) after a turn window: turn_settle_time_s, else settle_time_s."""
        return self.settle_time_s if self.turn_settle_time_s is None else self.turn_settle_time_s

    @property
    def distance_error_max_fraction(self) -> float:
        return self.distance_error_max_pct / 100.0

    @property
    def bearing_error_max_rad(self) -> float:
        return math.radians(self.bearing_error_max_deg)


class SimulationSpec(_Strict):
    """physics_dt_s: physics step (s). formation_rate_hz: formation-module update rate (Hz); its
    period must be a whole number of physics steps (lockstep). default_speedup: sim seconds per
    wall second when the command line gives none (a number > 0, or "max"). hold_before_start_s:
    sim seconds `airship-swarm run` lets the armed swarm hold (the lead in HOLD, the followers on
    their places) before the lead starts its mission, as an operator lets it settle into the
    wind (0: start at once)."""

    physics_dt_s: float = _finite(default=0.02, gt=0.0, le=0.1)
    formation_rate_hz: float = _finite(default=10.0, gt=0.0, le=100.0)
    default_speedup: float | Literal["max"] = 1.0
    hold_before_start_s: float = _finite(default=30.0, ge=0.0, le=600.0)

    @field_validator("default_speedup")
    @classmethod
    def _positive(cls, v: float | str) -> float | str:
        if isinstance(v, float) and not (v > 0.0 and math.isfinite(v)):
            raise ValueError('must be a finite number > 0 or "max"')
        return v

    @model_validator(mode="after")
    def _lockstep(self) -> SimulationSpec:
        steps = self.formation_period_s / self.physics_dt_s
        if steps < 1.0 - 1e-9 or abs(steps - round(steps)) > 1e-6:
            raise ConfigIssues(
                [
                    (
                        ("formation_rate_hz",),
                        (
                            f"period {self.formation_period_s:g} s is not a whole number of "
                            f"physics steps of {self.physics_dt_s:g} s"
                        ),
                    )
                ]
            )
        return self

    @property
    def formation_period_s(self) -> float:
        return 1.0 / self.formation_rate_hz

    @property
    def physics_steps_per_formation_step(self) -> int:
        return round(self.formation_period_s / self.physics_dt_s)


_ZENOH_ENDPOINT = re.compile(r"^(tcp|udp|tls|quic|ws|unixsock-stream)/\S+$")


MESH_MAX_AIRSHIPS = 10
"""bus.formation_links "auto": the largest swarm whose formation modules link directly."""


def _check_endpoints(v: list[str]) -> list[str]:
    for e in v:
        if not _ZENOH_ENDPOINT.match(e):
            raise ValueError(f"{e!r} is not a Zenoh endpoint like 'tcp/127.0.0.1:7447'")
    return v


class HostSpec(_Strict):
    """One machine of a swarm spread over several (bus.hosts): the airships whose processes it
    runs, its router's endpoints, whether it runs the swarm's one clock.

    name: what ``airship-swarm launch SCENARIO --host NAME`` picks.
    airships: ids of the airships this host runs (each airship on exactly one host).
    router_listen, router_connect: as in BusSpec, for this host's router.
    clock: this host's launcher runs the lockstep master (exactly one host; default the first
        host that does not say clock: false).
    mavlink_to: IP address of the ground station's machine: this host's airships send their GCS
        and API links there and take commands from anywhere (like PX4 SITL's ``-t``); default
        127.0.0.1, this host.
    """

    name: str = Field(pattern=r"^[A-Za-z0-9_.-]+$", max_length=64)
    airships: list[int] = Field(min_length=1)
    router_listen: list[str] = Field(default_factory=list)
    router_connect: list[str] = Field(default_factory=list)
    clock: bool | None = None
    mavlink_to: str | None = None

    _endpoints = field_validator("router_listen", "router_connect")(_check_endpoints)

    @field_validator("mavlink_to")
    @classmethod
    def _ip_address(cls, v: str | None) -> str | None:
        if v is None:
            return None
        try:
            return str(ipaddress.ip_address(v))
        except ValueError:
            raise ValueError(f"{v!r} is not an IP address such as '10.0.0.5'") from None


@dataclass(frozen=True)
class HostPart:
    """What one launcher runs of a scenario (Scenario.host_part)."""

    name: str | None             # None: the whole swarm on this host (no bus.hosts, or run)
    airship_ids: tuple[int, ...]
    router_listen: tuple[str, ...]
    router_connect: tuple[str, ...]
    runs_clock: bool
    mavlink_to: str | None

    @property
    def whole(self) -> bool:
        """Whether this host runs every airship of the scenario."""
        return self.name is None


class BusSpec(_Strict):
    """Multi-host Zenoh bus (omitted: the launcher's embedded router on 127.0.0.1).

    router_listen: endpoints this host's router listens on, e.g. "tcp/0.0.0.0:7447".
    router_connect: other hosts' routers to connect to, e.g. "tcp/10.0.0.2:7447".
    config_file: optional Zenoh JSON5 config for the router (e.g. TLS), relative to the
        scenario file or absolute.
    credentials_file: optional file of 'user:password' lines (relative or absolute): the
        router accepts only sessions presenting one of them, and every session the launcher
        opens or starts, and the router towards other routers, presents the first.
    lease_ms: Zenoh link lease (ms, 200..60000, default 2000) of the router and of every
        process the launcher starts: a session that sends nothing for this long (a hung or
        starved process) is declared gone. Large swarms on few cores need more, so that
        overload slows the clock instead of ending the run.
    formation_links: how the formation modules reach each other over Zenoh. "direct": as peers
        linked to each other (the router's gossip introduces them), one hop per leader sample;
        "router": as clients of the router, two hops; "auto" (default): direct for swarms of up
        to MESH_MAX_AIRSHIPS airships on one host, router for larger ones (a mesh of N peers has
        N(N-1)/2 links, each with its own keep-alives) and with router_connect (peers listen on
        loopback, and a router does not forward between peers).
    """

    router_listen: list[str] = Field(default_factory=list)
    router_connect: list[str] = Field(default_factory=list)
    config_file: Path | None = None
    credentials_file: Path | None = None
    lease_ms: int = Field(default=DEFAULT_LEASE_MS, ge=LEASE_MS_MIN, le=LEASE_MS_MAX)
    formation_links: Literal["auto", "direct", "router"] = "auto"
    hosts: list[HostSpec] = Field(default_factory=list)

    @model_validator(mode="after")
    def _direct_links_stay_on_one_host(self) -> "BusSpec":
        if self.formation_links == "direct" and (self.router_connect or len(self.hosts) > 1):
            raise ValueError("formation_links: direct links are loopback peers of one host's router; "
                             "for a swarm over several hosts (router_connect, hosts) use router or auto")
        return self

    @model_validator(mode="after")
    def _hosts(self) -> "BusSpec":
        if not self.hosts:
            return self
        if self.router_listen or self.router_connect:
            raise ValueError("router_listen/router_connect: with hosts, give each host's endpoints "
                             "in its entry (hosts[k].router_listen, hosts[k].router_connect)")
        seen: dict[str, int] = {}
        for k, h in enumerate(self.hosts):
            if h.name in seen:
                raise ValueError(f"hosts[{k}].name: duplicate host name {h.name!r} (also hosts[{seen[h.name]}])")
            seen[h.name] = k
        clocks = [k for k, h in enumerate(self.hosts) if h.clock]
        if len(clocks) > 1:
            raise ValueError(f"hosts: exactly one host runs the clock; clock: true on hosts{clocks}")
        if not clocks and all(h.clock is False for h in self.hosts):
            raise ValueError("hosts: clock: false on every host; one host must run the clock")
        return self

    _endpoints = field_validator("router_listen", "router_connect")(_check_endpoints)

    @property
    def clock_index(self) -> int | None:
        """Index in hosts of the host that runs the clock: the one with clock: true, else the
        first that does not say clock: false (None: no hosts)."""
        if not self.hosts:
            return None
        return next((k for k, h in enumerate(self.hosts) if h.clock),
                    next(k for k, h in enumerate(self.hosts) if h.clock is None))

    @field_validator("config_file", "credentials_file")
    @classmethod
    def _file_exists(cls, v: Path | None, info: ValidationInfo) -> Path | None:
        if v is None:
            return None
        base = Path((info.context or {}).get("scenario_dir", "."))
        p = v if v.is_absolute() else base / v
        what = "Zenoh config" if info.field_name == "config_file" else "credentials"
        if not p.is_file():
            raise ValueError(f"{what} file not found: {p}")
        if info.field_name == "credentials_file":
            read_credentials(p)   # ValueError naming the file and line
        return p.resolve()


# ------------------------------------------------------------------------------------------------
# Scenario
# ------------------------------------------------------------------------------------------------


class Scenario(_Strict):
    """A whole scenario (module docstring; docs/scenarios.md)."""

    name: str = Field(min_length=1)
    description: str = ""
    seed: int = Field(ge=0)
    origin: Origin
    airships: list[AirshipSpec] = Field(min_length=1)
    wind: WindConfig = WindConfig()
    obstacles: list[ObstacleSpec] = Field(default_factory=list)
    formations: list[FormationSpec] = Field(min_length=1)
    initial_formation: str | None = None
    mission: MissionSpec
    success: SuccessCriteria
    simulation: SimulationSpec = SimulationSpec()
    bus: BusSpec | None = None
    controller: ControllerSpec = ControllerSpec()

    @property
    def lease_ms(self) -> int:
        """Zenoh lease (ms) of the swarm's sessions (`bus.lease_ms`, default 2000)."""
        return self.bus.lease_ms if self.bus is not None else DEFAULT_LEASE_MS

    @property
    def formation_links_direct(self) -> bool:
        """Whether the formation modules are Zenoh peers linked to each other (`bus.formation_links`)."""
        mode = self.bus.formation_links if self.bus is not None else "auto"
        if mode == "auto":
            multi_host = self.bus is not None and bool(self.bus.router_connect)
            return len(self.airships) <= MESH_MAX_AIRSHIPS and not multi_host
        return mode == "direct"

    @property
    def host_names(self) -> tuple[str, ...]:
        """Names of bus.hosts (empty: the swarm runs on one host)."""
        return tuple(h.name for h in self.bus.hosts) if self.bus is not None else ()

    @property
    def clock_host(self) -> str | None:
        """Name of the bus.hosts entry that runs the clock (None: no hosts)."""
        k = self.bus.clock_index if self.bus is not None else None
        return None if k is None else self.host_names[k]

    def host_of(self, airship_id: int) -> HostPart:
        """The bus.hosts part that runs the airship (KeyError without hosts or for another id)."""
        for h in self.bus.hosts if self.bus is not None else []:
            if airship_id in h.airships:
                return self.host_part(h.name)
        raise KeyError(f"airship {airship_id} is on no host of bus.hosts")

    def host_part(self, name: str | None = None) -> HostPart:
        """What the launcher of host ``name`` (bus.hosts) runs; None: the whole swarm on this host,
        with the bus section's own endpoints (``airship-swarm run``, a scenario without hosts).
        Raises KeyError naming the known hosts for an unknown name."""
        bus = self.bus
        if name is None:
            return HostPart(None, self.airship_ids,
                            tuple(bus.router_listen) if bus is not None else (),
                            tuple(bus.router_connect) if bus is not None else (), True, None)
        hosts = bus.hosts if bus is not None else []
        for k, h in enumerate(hosts):
            if h.name == name:
                return HostPart(h.name, tuple(h.airships), tuple(h.router_listen),
                                tuple(h.router_connect), k == bus.clock_index, h.mavlink_to)
        known = ", ".join(x.name for x in hosts) or "none: the scenario has no bus.hosts"
        raise KeyError(f"no host {name!r} in bus.hosts (hosts: {known})")

    _source: Path | None = PrivateAttr(default=None)
    _warnings: tuple[tuple[Loc, str], ...] = PrivateAttr(default=())

    @model_validator(mode="before")
    @classmethod
    def _wind_shares_seed_and_origin(cls, data: Any) -> Any:
        """The wind's seed and origin height are the scenario's: one value each, set once."""
        if not isinstance(data, dict):
            return data
        wind = data.get("wind", {})
        if not isinstance(wind, dict):
            return data
        for key, where in (("seed", "seed"), ("origin_agl_m", "origin.agl_m")):
            if key in wind:
                raise ConfigIssues(
                    [(("wind", key), f"set {where} instead (one value for the whole scenario)")]
                )
        wind = dict(wind)
        seed = data.get("seed")
        if isinstance(seed, int) and not isinstance(seed, bool) and seed >= 0:
            wind["seed"] = seed
        origin = data.get("origin")
        agl = origin.get("agl_m", 0.0) if isinstance(origin, dict) else None
        if isinstance(agl, (int, float)) and not isinstance(agl, bool) and agl >= 0:
            wind["origin_agl_m"] = float(agl)
        return {**data, "wind": wind}

    @model_validator(mode="after")
    def _cross_checks(self) -> Scenario:
        issues: list[tuple[Loc, str]] = []
        ids: dict[int, int] = {}
        for i, a in enumerate(self.airships):
            if a.id in ids:
                issues.append(
                    (
                        ("airships", i, "id"),
                        f"duplicate airship id {a.id} (also airships[{ids[a.id]}])",
                    )
                )
            else:
                ids[a.id] = i
        names: dict[str, int] = {}
        for k, f in enumerate(self.formations):
            if f.name in names:
                issues.append(
                    (
                        ("formations", k, "name"),
                        f"duplicate formation name {f.name!r} (also formations[{names[f.name]}])",
                    )
                )
            else:
                names[f.name] = k
            row_ids = {r.id for r in f.rows}
            for j, r in enumerate(f.rows):
                if r.id not in ids:
                    issues.append(
                        (("formations", k, "rows", j, "id"), f"airship {r.id} is not in airships")
                    )
            missing = sorted(set(ids) - row_ids)
            if missing:
                issues.append(
                    (
                        ("formations", k, "rows"),
                        f"no row for airship(s) {missing}: every airship needs a row",
                    )
                )
        leads = {f.lead_id for f in self.formations}
        if len(leads) > 1:
            issues.append(
                (
                    ("formations",),
                    (
                        f"all formations must have the same lead (the mission lives on it); "
                        f"leads: {sorted(leads)}"
                    ),
                )
            )
        on_host: dict[int, int] = {}
        for k, h in enumerate(self.bus.hosts if self.bus is not None else []):
            for j, i in enumerate(h.airships):
                if i not in ids:
                    issues.append((("bus", "hosts", k, "airships", j), f"airship {i} is not in airships"))
                elif i in on_host:
                    issues.append((("bus", "hosts", k, "airships", j),
                                   f"airship {i} is also on hosts[{on_host[i]}]: each airship runs on one host"))
                else:
                    on_host[i] = k
        if on_host:
            missing = sorted(set(ids) - set(on_host))
            if missing:
                issues.append((("bus", "hosts"), f"no host runs airship(s) {missing}"))
        if self.initial_formation is not None and self.initial_formation not in names:
            issues.append((("initial_formation",), f"unknown formation {self.initial_formation!r}"))
        issues.extend(
            (("mission",) + loc, msg)
            for loc, msg in self.mission.reference_issues(list(names), has_origin=True)
        )
        for i, a in enumerate(self.airships):
            for k, ob in enumerate(self.obstacles):
                if ob.contains(a.start.north_m, a.start.east_m, a.start.h_up_m):
                    issues.append((("airships", i, "start"), f"starts inside obstacles[{k}]"))
            for j in range(i):
                b = self.airships[j]
                d = math.dist(
                    (a.start.north_m, a.start.east_m, a.start.h_up_m),
                    (b.start.north_m, b.start.east_m, b.start.h_up_m),
                )
                if d < self.success.min_separation_m:
                    issues.append(
                        (
                            ("airships", i, "start"),
                            (
                                f"{d:.1f} m from airships[{j}], closer than "
                                f"success.min_separation_m = {self.success.min_separation_m:g}"
                            ),
                        )
                    )
        lead = next((a for a in self.airships if a.id == self.formations[0].lead_id), None)
        if lead is not None:
            u_max = lead.airship_model.control.limits.u_max_mps
            speeds: list[tuple[Loc, float]] = []
            if self.mission.cruise_speed_mps is not None:
                speeds.append((("mission", "cruise_speed_mps"), self.mission.cruise_speed_mps))
            speeds += [
                (("mission", "items", n, "speed_mps"), it.speed_mps)
                for n, it in enumerate(self.mission.items)
                if it.speed_mps is not None
            ]
            for loc, v in speeds:
                if v > u_max:
                    issues.append(
                        (
                            loc,
                            (
                                f"{v:g} m/s is above the lead's u_max_mps = {u_max:g} "
                                f"({lead.model.name}); its flight controller would reject it"
                            ),
                        )
                    )
        for n, it in enumerate(self.mission.items):
            wp = it.waypoint
            if wp is None or wp.north_m is None or wp.east_m is None:
                continue
            for k, ob in enumerate(self.obstacles):
                h = wp.h_up_m if wp.h_up_m is not None else -math.inf
                if ob.contains(wp.north_m, wp.east_m, h):
                    issues.append(
                        (
                            ("mission", "items", n, "waypoint"),
                            f"lies inside obstacles[{k}]: unreachable",
                        )
                    )
        issues.extend(self.controller.issues(tuple(ids)))
        if issues:
            raise ConfigIssues(issues)
        findings = feasibility.check(self)
        errors = [(f.loc, f.message) for f in findings if f.error]
        if errors:
            raise ConfigIssues(errors)
        self._warnings = tuple((f.loc, f.message) for f in findings if not f.error)
        return self

    # --- views ----------------------------------------------------------------------------------

    @property
    def warnings(self) -> tuple[str, ...]:
        """What the feasibility check (airship_swarm.feasibility) warns about, one line each,
        `<file>: <key>: warning: <message>`."""
        src = str(self._source) if self._source is not None else self.name
        return tuple(f"{src}: {format_loc(loc)}: warning: {msg}" for loc, msg in self._warnings)

    @property
    def formation_altitude_agl_m(self) -> float:
        """Height above ground (m) of the formation: the lead row's dh_m of the initial formation
        (the lead's formation altitude above the origin) plus origin.agl_m."""
        formation = self.formations[self.initial_formation_index]
        lead_row = next(r for r in formation.rows if r.leader == 0)
        return self.origin.agl_m + lead_row.dh_m

    @property
    def source(self) -> Path | None:
        """The file this scenario was loaded from (None if built in code)."""
        return self._source

    @property
    def airship_ids(self) -> tuple[int, ...]:
        return tuple(a.id for a in self.airships)

    def airship(self, airship_id: int) -> AirshipSpec:
        for a in self.airships:
            if a.id == airship_id:
                return a
        raise KeyError(f"no airship {airship_id} in scenario {self.name!r}")

    @property
    def lead_id(self) -> int:
        """The lead airship (leader 0 in every formation)."""
        return self.formations[0].lead_id

    @property
    def formation_names(self) -> tuple[str, ...]:
        """Formation names in upload order (index = param1 of a formation switch)."""
        return tuple(f.name for f in self.formations)

    def formation_index(self, name: str) -> int:
        try:
            return self.formation_names.index(name)
        except ValueError:
            raise KeyError(
                f"no formation {name!r}; known: {', '.join(self.formation_names)}"
            ) from None

    @property
    def formation_matrices(self) -> tuple[FormationMatrix, ...]:
        """The formation set in upload order, as validated FormationMatrix objects (SI, rad)."""
        return tuple(f.matrix for f in self.formations)

    @property
    def initial_formation_index(self) -> int:
        """Index of the formation flown from the start (default: the first)."""
        return 0 if self.initial_formation is None else self.formation_index(self.initial_formation)

    def start_geodetic(self, airship_id: int) -> GeoPoint:
        """Start position of an airship as lat/lon/alt (AMSL)."""
        s = self.airship(airship_id).start
        return local_to_geodetic(self.origin.geo, s.north_m, s.east_m, s.h_up_m)

    def mission_plan(self) -> Mission:
        """The lead's mission as MAVLink items (home = the lead's start position; formation
        switches by index into ``formation_names``)."""
        return Mission(
            home=self.start_geodetic(self.lead_id),
            items=self.mission.to_items(self.origin.geo, self.formation_names),
        )

    def final_target_ned_m(self) -> tuple[float, float, float]:
        """(north, east, down) of the mission's last waypoint, m."""
        last = [it for it in self.mission_plan().items if it.command == MAV_CMD_NAV_WAYPOINT][-1]
        n, e, u = last.local_neu(self.origin.geo)
        return (n, e, -u)


def load_scenario(path: str | Path, *, airships_dir: str | Path | None = None) -> Scenario:
    """Read and validate a scenario file once.

    ``airships_dir``: where relative airship model paths are looked up (default: the repository's
    configs/airships). Raises ScenarioError naming file, key path and line for every problem,
    including YAML syntax errors and duplicate keys.
    """
    context = {
        "airships_dir": Path(airships_dir) if airships_dir is not None else AIRSHIP_MODELS_DIR,
        "scenario_dir": Path(path).parent,
    }
    try:
        scenario = validate_yaml_file(path, Scenario, context)
    except ConfigFileError as exc:
        raise ScenarioError(exc.path, exc.issues) from None
    scenario._source = Path(path)
    return scenario


def main(argv: list[str] | None = None) -> int:
    """``python -m airship_swarm.scenario check FILE...`` validates scenario files (exit 1 on the
    first bad one, errors on stderr); ``export-mission SCENARIO OUT`` writes the lead's mission as
    YAML, .plan or WPL 110 (by OUT's suffix)."""
    import argparse
    import sys

    from ground_station.mission_files import write_mission

    parser = argparse.ArgumentParser(prog="python -m airship_swarm.scenario")
    sub = parser.add_subparsers(dest="cmd", required=True)
    check = sub.add_parser("check", help="validate scenario files")
    check.add_argument("files", nargs="+", type=Path)
    export = sub.add_parser("export-mission", help="write the lead's mission to a file")
    export.add_argument("scenario", type=Path)
    export.add_argument("out", type=Path)
    args = parser.parse_args(argv)
    try:
        if args.cmd == "check":
            for f in args.files:
                s = load_scenario(f)
                print(
                    f"{f}: ok: {len(s.airships)} airships, formations "
                    f"{', '.join(s.formation_names)}, {len(s.mission_plan().items)} mission items"
                )
        else:
            s = load_scenario(args.scenario)
            write_mission(args.out, s.mission_plan(), s.formation_names)
            print(f"{args.out}: {len(s.mission_plan().items)} mission items")
    except ConfigFileError as exc:
        print(exc, file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
