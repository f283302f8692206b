"""Zenoh session configurations for the swarm bus: one router per host, its clients and peers.

The embedded default (one host) is a Python session in ROUTER mode listening on a loopback TCP
endpoint, hosted by the launcher; the airship processes and the ground station open CLIENT
sessions connected to it, or (formation modules of small swarms) PEER sessions connected to it
that link to each other directly (`peer_config`, `wait_for_peers`; docs/transport.md).
Multicast scouting is always off: its default interface choice is the host NIC, not loopback,
and peers behind a router do not see each other's data without gossip (notes/zenoh.md,
sections 2.2 and 2.3). Across hosts, each host's router also connects to the
other hosts' routers, optionally authenticated with user/password (notes/zenoh.md, section 6).

Nothing in here fork()s: processes that use these sessions must be started with subprocess or
multiprocessing "spawn" (a forked child of a process that used zenoh hangs, notes/zenoh.md P1).
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import random
import re
import socket
import threading
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import zenoh
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from airship_common.bus import StateStore

DEFAULT_ROUTER_ENDPOINT = "tcp/127.0.0.1:7447"
DEFAULT_LEASE_MS = 2000
LEASE_MS_MIN, LEASE_MS_MAX = 200, 60_000
LEASE_ENV = "AIRSHIP_ZENOH_LEASE_MS"
"""Environment variable: the lease (ms) of sessions opened without an explicit one. The launcher
sets it for its children from the scenario's `bus.lease_ms`, so every process of a swarm (and
its router) uses the same lease."""
DEFAULT_CONNECT_TIMEOUT_MS = 10_000
CREDENTIALS_ENV = "AIRSHIP_ZENOH_CREDENTIALS"
"""Environment variable: a file of ``user:password`` lines. Client and peer sessions opened
without explicit credentials present its first line; peers also accept only its lines. The
launcher sets it for its children from the scenario's `bus.credentials_file` (the path, never
the password, is on the environment)."""

_ENDPOINT_RE = re.compile(r"^(tcp|tls|udp|quic|ws)/(\[[0-9A-Fa-f:]+\]|[A-Za-z0-9_.\-]+):(\d{1,5})$")


def default_lease_ms() -> int:
    """The lease (ms) for sessions opened without one: $AIRSHIP_ZENOH_LEASE_MS, else 2000."""
    text = os.environ.get(LEASE_ENV, "").strip()
    if not text:
        return DEFAULT_LEASE_MS
    try:
        v = int(text)
    except ValueError:
        raise ValueError(f"{LEASE_ENV}={text!r}: expected an integer number of milliseconds") from None
    if not LEASE_MS_MIN <= v <= LEASE_MS_MAX:
        raise ValueError(f"{LEASE_ENV}={v}: lease must be {LEASE_MS_MIN}..{LEASE_MS_MAX} ms")
    return v


def _check_endpoint(endpoint: str) -> str:
    """Validate a Zenoh locator such as ``tcp/127.0.0.1:7447``; returns it unchanged."""
    m = _ENDPOINT_RE.match(endpoint)
    if m is None:
        raise ValueError(
            f"bad Zenoh endpoint {endpoint!r}: expected '<proto>/<host>:<port>', "
            "proto one of tcp, tls, udp, quic, ws (e.g. 'tcp/127.0.0.1:7447')"
        )
    if not 0 <= int(m.group(3)) <= 65535:
        raise ValueError(f"bad Zenoh endpoint {endpoint!r}: port out of range")
    return endpoint


class UserPassword(BaseModel):
    """Zenoh user/password authentication (``transport.auth.usrpwd``) of this process's session."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    user: str = Field(min_length=1)
    password: str = Field(min_length=1)


def read_credentials(path: str | Path) -> UserPassword:
    """The first ``user:password`` line of a credentials file (Zenoh's usrpwd dictionary format:
    blank lines skipped; no comments, since Zenoh takes every other line as a user, a ``#`` line
    with a colon as a login). Raises ValueError naming the file and line."""
    p = Path(path)
    try:
        lines = p.read_text(encoding="utf-8").splitlines()
    except OSError as exc:
        raise ValueError(f"{p}: cannot read credentials: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise ValueError(f"{p}: not a UTF-8 text file") from None
    first: UserPassword | None = None
    for n, line in enumerate(lines, 1):
        text = line.strip()
        if not text:
            continue
        if text.startswith("#"):
            raise ValueError(f"{p}: line {n}: no comments: Zenoh reads every line as 'user:password'")
        user, sep, password = text.partition(":")
        if not sep or not user or not password:
            raise ValueError(f"{p}: line {n}: expected 'user:password'")
        if first is None:
            first = UserPassword(user=user, password=password)
    if first is None:
        raise ValueError(f"{p}: no 'user:password' line")
    return first


def default_credentials_file() -> Path | None:
    """$AIRSHIP_ZENOH_CREDENTIALS as a path, else None."""
    text = os.environ.get(CREDENTIALS_ENV, "").strip()
    return Path(text) if text else None


class BusConfig(BaseModel):
    """Where the swarm bus runs: this host's router endpoints, other hosts' routers, auth, lease.

    YAML/JSON example (multi-host, authenticated)::

        listen: ["tcp/0.0.0.0:7447"]
        routers: ["tcp/10.0.0.2:7447"]
        lease_ms: 2000
        auth: {user: host1, password: secret}
        credentials_file: /etc/airswarm/zenoh-users.txt   # lines 'user:password', router side
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    listen: list[str] = Field(default_factory=lambda: [DEFAULT_ROUTER_ENDPOINT], min_length=1)
    """Endpoints this host's router listens on."""
    routers: list[str] = Field(default_factory=list)
    """Other hosts' router endpoints this router connects to (router to router)."""
    connect: list[str] | None = None
    """Endpoints clients on this host connect to; default ``listen``, 0.0.0.0/[::] -> loopback."""
    lease_ms: int = Field(default=DEFAULT_LEASE_MS, ge=LEASE_MS_MIN, le=LEASE_MS_MAX)
    """Link lease (ms): a hung (not crashed) process is declared gone after this long."""
    connect_timeout_ms: int = Field(default=DEFAULT_CONNECT_TIMEOUT_MS, ge=-1)
    """How long a client waits for its router at open (ms); -1 waits forever."""
    auth: UserPassword | None = None
    """Credentials this host's sessions present (router to router and client to router)."""
    credentials_file: Path | None = None
    """Router side: file of 'user:password' lines it accepts. Requires ``auth``."""

    @field_validator("listen", "routers", "connect")
    @classmethod
    def _endpoints_valid(cls, v: list[str] | None) -> list[str] | None:
        if v is not None:
            for e in v:
                _check_endpoint(e)
        return v

    @model_validator(mode="after")
    def _auth_consistent(self) -> BusConfig:
        if self.credentials_file is not None and self.auth is None:
            raise ValueError("credentials_file needs auth (the router's own user/password) as well")
        return self

    def client_endpoints(self) -> list[str]:
        """Endpoints a client on this host connects to."""
        if self.connect is not None:
            return list(self.connect)
        return [loopback_of(e) for e in self.listen]

    def router_zenoh_config(self) -> zenoh.Config:
        """The zenoh.Config of this host's router."""
        return router_config(
            self.listen,
            connect_routers=self.routers,
            lease_ms=self.lease_ms,
            auth=self.auth,
            credentials_file=self.credentials_file,
        )

    def client_zenoh_config(self) -> zenoh.Config:
        """The zenoh.Config of a client (airship process, ground station) on this host."""
        return client_config(
            self.client_endpoints(),
            lease_ms=self.lease_ms,
            connect_timeout_ms=self.connect_timeout_ms,
            auth=self.auth,
        )


def loopback_of(endpoint: str) -> str:
    """Where a process on this host reaches a listen endpoint: 0.0.0.0 / [::] -> 127.0.0.1."""
    proto, rest = endpoint.split("/", 1)
    host, port = rest.rsplit(":", 1)
    if host in ("0.0.0.0", "[::]"):
        host = "127.0.0.1"
    return f"{proto}/{host}:{port}"


def _as_list(endpoints: str | Sequence[str]) -> list[str]:
    eps = [endpoints] if isinstance(endpoints, str) else list(endpoints)
    for e in eps:
        _check_endpoint(e)
    return eps


def _common(lease_ms: int, auth: UserPassword | None) -> dict[str, Any]:
    conf: dict[str, Any] = {
        # Off in every config: default multicast picks the host NIC (notes/zenoh.md P6).
        "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": True}},
        "transport": {"link": {"tx": {"lease": int(lease_ms), "keep_alive": 4}}},
    }
    if auth is not None:
        conf["transport"]["auth"] = {"usrpwd": {"user": auth.user, "password": auth.password}}
    return conf


def router_config(
    listen_endpoint: str | Sequence[str] = DEFAULT_ROUTER_ENDPOINT,
    *,
    connect_routers: Sequence[str] = (),
    lease_ms: int | None = None,
    auth: UserPassword | None = None,
    credentials_file: str | Path | None = None,
    base: str | Path | None = None,
) -> zenoh.Config:
    """Config of a Python router session listening on ``listen_endpoint`` (one or several).
    ``base``: a Zenoh JSON5 file this config is written over (e.g. TLS certificates), as in
    `client_config`.

    ``connect_routers`` are other hosts' routers (multi-host); ``auth`` is this router's own
    credentials when it connects to them (default: the first line of ``credentials_file``);
    ``credentials_file`` ('user:password' lines) makes it refuse sessions that do not present
    one of those credentials. ``lease_ms`` None: `default_lease_ms()`.
    """
    if auth is None and credentials_file is not None:
        auth = read_credentials(credentials_file)
    conf = _common(default_lease_ms() if lease_ms is None else lease_ms, auth)
    conf["mode"] = "router"
    # Without multicast there is nobody to wait for at open; the default delay costs 0.5 s.
    conf["scouting"]["delay"] = 0
    conf["listen"] = {"endpoints": _as_list(listen_endpoint)}
    routers = _as_list(connect_routers) if connect_routers else []
    if routers:
        conf["connect"] = {
            "endpoints": routers,
            # Keep retrying other hosts' routers in the background without blocking open():
            # -1 with exit_on_failure false. (0 tries once: a router started before the one it
            # connects to never linked to it, measured with zenoh 1.x.)
            "timeout_ms": {"router": -1, "peer": -1, "client": 0},
            "exit_on_failure": {"router": False, "peer": False, "client": True},
            "retry": {"period_init_ms": 200, "period_max_ms": 2000, "period_increase_factor": 2},
        }
    if credentials_file is not None:
        conf["transport"]["auth"]["usrpwd"]["dictionary_file"] = str(credentials_file)
    return _written_over(base, conf)


def client_config(
    connect_endpoints: str | Sequence[str],
    *,
    lease_ms: int | None = None,
    connect_timeout_ms: int = DEFAULT_CONNECT_TIMEOUT_MS,
    auth: UserPassword | None = None,
    base: str | Path | None = None,
) -> zenoh.Config:
    """Config of a client session connected to the router(s) at ``connect_endpoints``.
    ``base``: a Zenoh JSON5 file whose settings this config is written over (e.g. TLS's
    transport/link/tls/root_ca_certificate for a tls/ endpoint).

    The client waits up to ``connect_timeout_ms`` (-1: forever) for a router at open, then raises
    zenoh.ZError; after a router restart it reconnects within about 0.3 s (fast retry,
    notes/zenoh.md 2.4) and re-declares its subscriptions by itself. ``lease_ms`` None:
    `default_lease_ms()`.
    """
    return _connected_config("client", connect_endpoints, [], lease_ms, connect_timeout_ms, auth, None, base)


def peer_config(
    connect_endpoints: str | Sequence[str],
    *,
    listen: str = "tcp/127.0.0.1:0",
    lease_ms: int | None = None,
    connect_timeout_ms: int = DEFAULT_CONNECT_TIMEOUT_MS,
    auth: UserPassword | None = None,
    credentials_file: str | Path | None = None,
) -> zenoh.Config:
    """Config of a peer session: connected to the router(s) at ``connect_endpoints`` like a
    client, and listening on ``listen`` (loopback, a port the OS picks) so that the other peers
    behind the same router, told of it by the router's gossip, link to it directly.
    ``credentials_file`` (default $AIRSHIP_ZENOH_CREDENTIALS): the other peers must present one
    of its lines (with usrpwd on the router, peers without it never linked to each other).

    Data between two peers goes over their direct link, one hop instead of two through the
    router; a router does not forward between peers (notes/zenoh.md 2.2), so whoever relies on
    peer-to-peer data waits for the links first (`wait_for_peers`). Clients of the router reach
    peers through the router as before.
    """
    return _connected_config("peer", connect_endpoints, [_check_endpoint(listen)], lease_ms,
                             connect_timeout_ms, auth, credentials_file)


def _connected_config(mode: str, connect_endpoints: str | Sequence[str], listen: list[str],
                      lease_ms: int | None, connect_timeout_ms: int, auth: UserPassword | None,
                      credentials_file: str | Path | None, base: str | Path | None = None) -> zenoh.Config:
    eps = _as_list(connect_endpoints)
    if not eps:
        raise ValueError(f"{mode}_config needs at least one router endpoint")
    creds = credentials_file if credentials_file is not None else default_credentials_file()
    if auth is None and creds is not None:
        auth = read_credentials(creds)
    conf = _common(default_lease_ms() if lease_ms is None else lease_ms, auth)
    if mode == "peer" and creds is not None:
        conf["transport"]["auth"]["usrpwd"]["dictionary_file"] = str(creds)
    conf["mode"] = mode
    conf["connect"] = {
        "endpoints": eps,
        "timeout_ms": int(connect_timeout_ms),
        "retry": {"period_init_ms": 100, "period_max_ms": 500, "period_increase_factor": 2},
    }
    conf["listen"] = {"endpoints": listen}
    if mode == "peer":
        # Without multicast there is nobody to wait for at open; the default delay costs 0.5 s.
        conf["scouting"]["delay"] = 0
    return _written_over(base, conf)


def _leaves(conf: dict[str, Any], prefix: str = "") -> Iterator[tuple[str, Any]]:
    for k, v in conf.items():
        if isinstance(v, dict) and v:
            yield from _leaves(v, f"{prefix}{k}/")
        else:
            yield f"{prefix}{k}", v


def _written_over(base: str | Path | None, conf: dict[str, Any]) -> zenoh.Config:
    """``conf`` as a zenoh.Config, or the file ``base`` with every setting of ``conf`` written
    over it (the file keeps what ``conf`` does not set)."""
    if base is None:
        return zenoh.Config.from_json5(json.dumps(conf))
    zconf = zenoh.Config.from_file(str(base))
    for key, value in _leaves(conf):
        while True:
            try:
                zconf.insert_json5(key, json.dumps(value))
                break
            except zenoh.ZError:
                # An optional section the file leaves unset (connect/retry) takes no single
                # key: write the whole section of ours instead.
                if "/" not in key:
                    raise
                key = key.rsplit("/", 1)[0]
                value = conf
                for part in key.split("/"):
                    value = value[part]
    return zconf


def wait_for_peers(session: zenoh.Session, count: int, timeout_s: float) -> None:
    """Block until ``session`` has direct links to at least ``count`` peers (start-up only, wall
    time); raises TimeoutError naming how many it has after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while True:
        have = len(session.info.peers_zid())
        if have >= count:
            return
        if time.monotonic() > deadline:
            raise TimeoutError(f"Zenoh peer session: {have} of {count} peers linked after {timeout_s:g} s "
                               "(the others are not up, or the router's gossip does not reach them)")
        time.sleep(0.01)


@contextlib.contextmanager
def open_router(
    config: BusConfig | zenoh.Config | str | None = None,
    *,
    store: bool = True,
) -> Iterator[zenoh.Session]:
    """Open this host's router session for the duration of a ``with`` block.

    ``config``: a BusConfig, a ready zenoh.Config, a listen endpoint string, or None for
    ``tcp/127.0.0.1:7447``. With ``store`` the router also keeps the newest formation set and
    active formation of every swarm and answers late joiners' queries for them (see bus.py), so
    a ground station that uploaded and exited still serves airships that start later.
    Run it in the launcher's own process (or a thread of it); it is closed on exit of the block.
    """
    if config is None:
        zconf = router_config(DEFAULT_ROUTER_ENDPOINT)
    elif isinstance(config, str):
        zconf = router_config(config)
    elif isinstance(config, BusConfig):
        zconf = config.router_zenoh_config()
    else:
        zconf = config
    session = zenoh.open(zconf)
    state_store = None
    try:
        if store:
            state_store = StateStore(session)
        yield session
    finally:
        if state_store is not None:
            state_store.close()
        session.close()


def serve_router(
    config: BusConfig | zenoh.Config | str | None,
    stop: threading.Event | Any,
    *,
    store: bool = True,
    ready: threading.Event | Any | None = None,
) -> None:
    """Run this host's router until ``stop`` is set: the body of a launcher thread or of a
    process started with multiprocessing "spawn" (then pass mp Events). ``ready`` is set once
    the router listens."""
    with open_router(config, store=store):
        if ready is not None:
            ready.set()
        stop.wait()


@contextlib.contextmanager
def open_client(config: BusConfig | zenoh.Config | str | Sequence[str]) -> Iterator[zenoh.Session]:
    """Open a client session (BusConfig, zenoh.Config or router endpoint(s)); closed on exit.

    Always close sessions: an interpreter exiting with a Python-callback subscriber still
    declared hangs forever (notes/zenoh.md P2).
    """
    if isinstance(config, BusConfig):
        zconf = config.client_zenoh_config()
    elif isinstance(config, zenoh.Config):
        zconf = config
    else:
        zconf = client_config(config)
    session = zenoh.open(zconf)
    try:
        yield session
    finally:
        session.close()


def free_tcp_port(lo: int = 25000, hi: int = 25999, host: str = "127.0.0.1") -> int:
    """A TCP port in [lo, hi] that nothing listens on right now (bind test; racy by nature).

    Zenoh cannot report the port it picked for ``:0`` (notes/zenoh.md P7), so callers pick one
    here and retry on "Address already in use".
    """
    ports = list(range(lo, hi + 1))
    random.shuffle(ports)
    for port in ports:
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
            try:
                s.bind((host, port))
            except OSError as exc:
                if exc.errno in (errno.EADDRINUSE, errno.EACCES):
                    continue
                raise
            return port
    raise RuntimeError(f"no free TCP port in {lo}-{hi} on {host}")
