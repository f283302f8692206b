"""Where the ground station finds the swarm: per airship a MAVLink URL, the Zenoh router(s) and the
swarm id, from the endpoint map `airship-swarm launch --endpoints FILE` writes (DESIGN.md) and from
command-line overrides.

    {"airships": [{"id": 1, "sysid": 1, "mavsdk_url": "...", "mavlink_url": "udpin:127.0.0.1:15001"}, ...],
     "gcs_url": "...", "zenoh_router": "tcp/127.0.0.1:7447", "swarm_id": "default"}
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import zenoh

from airship_common.bus import check_swarm_id
from airship_common.zenoh_config import UserPassword, _check_endpoint, read_credentials

DEFAULT_ROUTER = "tcp/127.0.0.1:7447"
DEFAULT_SWARM = "default"


class EndpointError(ValueError):
    """The endpoint map or an override is unusable; the message names the file/flag and key."""


@dataclass(frozen=True)
class SwarmEndpoints:
    """airships: id -> MAVLink URL (pymavlink form), in id order; bus: Zenoh router endpoints."""

    airships: dict[int, str] = field(default_factory=dict)
    bus: tuple[str, ...] = (DEFAULT_ROUTER,)
    swarm_id: str = DEFAULT_SWARM
    auth: UserPassword | None = None
    """Zenoh credentials (--credentials); None: $AIRSHIP_ZENOH_CREDENTIALS, else none."""
    zenoh_config: str | None = None
    """Zenoh JSON5 file under the session's own settings (--zenoh-config), e.g. TLS."""

    def url(self, airship_id: int) -> str:
        try:
            return self.airships[airship_id]
        except KeyError:
            known = ", ".join(str(i) for i in self.airships) or "none"
            raise EndpointError(
                f"airship {airship_id}: no MAVLink URL known (airships with one: {known}); "
                f"give --endpoints FILE or --mavlink {airship_id}=URL"
            ) from None


def read_endpoint_map(path: str | Path) -> tuple[dict[int, str], str | None, str | None]:
    """(id -> mavlink_url, zenoh_router or None, swarm_id or None) from an endpoint map file."""
    try:
        raw = json.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as exc:
        raise EndpointError(f"{path}: cannot read endpoint map: {exc.strerror or exc}") from None
    except json.JSONDecodeError as exc:
        raise EndpointError(
            f"{path}: line {exc.lineno}, column {exc.colno}: not JSON: {exc.msg}"
        ) from None
    if not isinstance(raw, dict):
        raise EndpointError(
            f"{path}: expected a JSON object with 'airships', got {type(raw).__name__}"
        )
    ships = raw.get("airships")
    if not isinstance(ships, list):
        raise EndpointError(f"{path}: airships: missing or not a list")
    out: dict[int, str] = {}
    for k, a in enumerate(ships):
        if not isinstance(a, dict):
            raise EndpointError(f"{path}: airships[{k}]: expected an object")
        sysid = a.get("sysid", a.get("id"))
        if isinstance(sysid, bool) or not isinstance(sysid, int) or not 1 <= sysid <= 254:
            raise EndpointError(
                f"{path}: airships[{k}].sysid: expected an integer 1..254, got {sysid!r}"
            )
        url = a.get("mavlink_url")
        if not isinstance(url, str) or not url:
            raise EndpointError(f"{path}: airships[{k}].mavlink_url: missing or not a string")
        if sysid in out:
            raise EndpointError(f"{path}: airships[{k}].sysid: airship {sysid} is listed twice")
        out[sysid] = url
    router = raw.get("zenoh_router")
    if router is not None and not isinstance(router, str):
        raise EndpointError(f"{path}: zenoh_router: expected a string such as 'tcp/127.0.0.1:7447'")
    swarm = raw.get("swarm_id")
    if swarm is not None and not isinstance(swarm, str):
        raise EndpointError(f"{path}: swarm_id: expected a string")
    return out, router, swarm


def parse_mavlink_override(text: str) -> tuple[int, str]:
    """``ID=URL`` (``--mavlink 2=udpin:127.0.0.1:15002``) -> (2, URL)."""
    sid, sep, url = text.partition("=")
    try:
        airship_id = int(sid)
    except ValueError:
        airship_id = -1
    if not sep or not url or not 1 <= airship_id <= 254:
        raise EndpointError(
            f"--mavlink {text!r}: expected ID=URL with ID in 1..254, "
            "e.g. --mavlink 2=udpin:127.0.0.1:15002"
        )
    return airship_id, url


def resolve(
    endpoints_files: str | Sequence[str] | None,
    bus: Sequence[str] | None,
    swarm_id: str | None,
    mavlink: Sequence[str] | None,
    credentials: str | None = None,
    zenoh_config: str | None = None,
) -> SwarmEndpoints:
    """The files' values, then the command line's: --bus replaces the router, --swarm the swarm
    id, --mavlink ID=URL adds or replaces one airship's URL.

    Several files (one per host of a swarm spread over machines, each written by that host's
    launcher) are merged: their airships together (an airship in two files is an error), the
    first file's router (the others name their own host's loopback), one swarm id."""
    files = [endpoints_files] if isinstance(endpoints_files, str) else list(endpoints_files or ())
    ships: dict[int, str] = {}
    from_file: dict[int, str] = {}
    router = swarm = None
    first = files[0] if files else None
    for path in files:
        more, r, sw = read_endpoint_map(path)
        for i, url in more.items():
            if i in ships:
                raise EndpointError(f"{path}: airship {i} is also in {from_file[i]}")
            ships[i], from_file[i] = url, path
        if path == first:
            router, swarm = r, sw
        elif sw is not None and sw != (swarm or DEFAULT_SWARM):
            raise EndpointError(f"{path}: swarm_id {sw!r} differs from {first}'s {swarm or DEFAULT_SWARM!r}")
    for text in mavlink or ():
        i, url = parse_mavlink_override(text)
        ships[i] = url
    eps = tuple(bus) if bus else ((router,) if router else (DEFAULT_ROUTER,))
    for ep in eps:
        try:
            _check_endpoint(ep)
        except ValueError as exc:
            where = "--bus" if bus else f"{first}: zenoh_router"
            raise EndpointError(f"{where}: {exc}") from None
    sid = swarm_id or swarm or DEFAULT_SWARM
    try:
        check_swarm_id(sid)
    except ValueError as exc:
        where = "--swarm" if swarm_id else f"{first}: swarm_id"
        raise EndpointError(f"{where}: {exc}") from None
    auth = None
    if credentials is not None:
        try:
            auth = read_credentials(credentials)
        except ValueError as exc:
            raise EndpointError(f"--credentials: {exc}") from None
    if zenoh_config is not None:
        try:
            zenoh.Config.from_file(zenoh_config)
        except zenoh.ZError as exc:
            raise EndpointError(f"--zenoh-config: {zenoh_config}: not a Zenoh config: {exc}") from None
    return SwarmEndpoints(dict(sorted(ships.items())), eps, sid, auth, zenoh_config)
