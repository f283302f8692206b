"""`airship-autopilot`: the onboard formation module of one airship.

Connects to its vehicle over MAVLink (the companion link; any MAVLink vehicle by URL) and to the
swarm over Zenoh (a router endpoint), and runs the attractor dynamics each clock tick.

    airship-autopilot --id 2 --bus tcp/127.0.0.1:7447            # our SITL's companion port
    airship-autopilot --id 2 --vehicle udpin:0.0.0.0:14540 ...    # any other MAVLink vehicle

Clock: --clock vehicle (what the launcher starts: the module steps with its vehicle, a SITL run
with --clock lockstep --companion-lockstep, whose tick requests on the companion link drive it;
autopilot.vehicle_clock), --clock lockstep (the module is a participant of the launcher's lockstep
master itself, in its "autopilot" phase) or --clock realtime (free-running at --speedup).

Leader sync (--leader-sync): "tick" (default with the vehicle and lockstep clocks) acts on the leader's
position sample of the current tick, waiting for it at most --leader-wait-ms of wall time;
"previous" (default with the realtime clock, whose ticks are not shared between modules) on the
newest sample that came before the tick. The environment variable AIRSHIP_LEADER_SYNC (tick or
previous) sets the default for a whole swarm (the launcher passes its environment on).

Zenoh (--peers): by default the module is a client of the router, and a leader's sample takes
two hops (leader -> router -> follower). With --peers K it is a peer: the router's gossip tells
it of the other peers and they link directly (one hop); the module waits for K such links
before it joins the clock. The launcher passes K = (formation modules - 1) on one host.
"""

from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")

import argparse
import contextlib
import logging
import signal
import sys
import time
from pathlib import Path
from typing import Optional, Sequence

from airship_common.config import ConfigError, read_yaml
from airship_common.lockstep import FreeRunningClock, LockstepClock, LockstepError
from airship_common.zenoh_config import open_client, peer_config, wait_for_peers
from airship_common.bus import SwarmBus
from airship_common.mavlink_ids import companion_port
from autopilot.controller import ControllerParams, ParameterError
from autopilot.module import FormationModule, ModuleConfig
from autopilot.transport import FormationTransport
from autopilot.vehicle import VehicleLink
from autopilot.vehicle_clock import VehicleTickClock

log = logging.getLogger("airship-autopilot")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="airship-autopilot", description=__doc__.splitlines()[0])
    p.add_argument("--id", type=int, required=True, help="airship id = its vehicle's MAVLink system id")
    p.add_argument("--vehicle", default=None,
                   help="MAVLink URL of the vehicle (default: this project's SITL companion link, "
                        "udpin:127.0.0.1:<15600+K+id>)")
    p.add_argument("--port-offset", type=int, default=0, help="K of the SITL port scheme")
    p.add_argument("--bus", action="append", default=None,
                   help="Zenoh router endpoint (repeatable; default tcp/127.0.0.1:7447)")
    p.add_argument("--swarm", default="default", help="swarm id (Zenoh key prefix)")
    p.add_argument("--peers", type=int, default=0,
                   help="open the Zenoh session as a peer and wait until this many other peers (the "
                        "swarm's other formation modules) have linked to it directly before joining "
                        "the clock; 0 (default): a client of the router")
    p.add_argument("--peers-wait-s", type=float, default=30.0,
                   help="--peers: wall s to wait for the links at start-up")
    p.add_argument("--clock", choices=["vehicle", "lockstep", "realtime"], default="realtime")
    p.add_argument("--tick-s", type=float, default=None,
                   help="--clock vehicle: the lockstep tick (s); sim times are then whole ticks, as the "
                        "master computes them (the launcher passes the formation period)")
    p.add_argument("--vehicle-wait-s", type=float, default=30.0,
                   help="--clock vehicle: wall s to wait at start-up for the vehicle's first datagram")
    p.add_argument("--lockstep-phase", default="autopilot",
                   help="the master's phase this module steps in (default autopilot: after the SITLs)")
    p.add_argument("--speedup", type=float, default=1.0, help="realtime clock: sim / wall time")
    p.add_argument("--rate", type=float, default=10.0, help="realtime clock: ticks per sim second")
    p.add_argument("--leader-timeout", type=float, default=3.0, help="sim s without leader data before holding")
    p.add_argument("--params", default=None, help="YAML file of attractor-dynamics parameters")
    p.add_argument("--leader-sync", choices=["tick", "previous"], default=None,
                   help="whose leader sample a tick acts on (default: tick with --clock vehicle or "
                        "lockstep, previous with --clock realtime)")
    p.add_argument("--leader-wait-ms", type=float, default=1000.0,
                   help="leader-sync tick: wall ms to wait at most for the leader's sample")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--log-level", default="WARNING")
    return p


PEER_LINK_RETRY_S = 5.0
"""--peers: wall s after which a session whose peers have not linked is opened again."""


def _open_session(stack: contextlib.ExitStack, endpoints: list[str], peers: int, wait_s: float):
    """The module's Zenoh session (a client of the router; with ``peers`` a peer that waits until
    that many other peers have linked to it directly: a router does not forward between peers,
    so a follower would miss its leader's samples until their link is up). A peer session whose
    links have not come within PEER_LINK_RETRY_S is closed and opened again, until ``wait_s``:
    two authenticated peers starting together now and then never linked (Zenoh 1.10; about one
    start in three in the credentials card once the swarm's start-up timing changed)."""
    if not peers:
        return stack.enter_context(open_client(endpoints))
    deadline = time.monotonic() + wait_s
    while True:
        attempt = contextlib.ExitStack()
        session = attempt.enter_context(open_client(peer_config(endpoints)))
        left = deadline - time.monotonic()
        try:
            wait_for_peers(session, peers, max(0.0, min(PEER_LINK_RETRY_S, left)))
        except TimeoutError:
            have = len(session.info.peers_zid())
            attempt.close()
            if time.monotonic() >= deadline:
                raise TimeoutError(f"Zenoh peer session: {have} of {peers} peers linked after {wait_s:g} s "
                                   "(the others are not up, or the router's gossip does not reach them)") from None
            log.warning("peers not linked after %.0f s: opening the Zenoh session again", PEER_LINK_RETRY_S)
            continue
        stack.enter_context(attempt)
        return session


def main(argv: Optional[Sequence[str]] = None) -> int:
    a = build_parser().parse_args(argv)
    logging.basicConfig(level=a.log_level.upper(), format=f"autopilot-{a.id} %(levelname)s %(message)s")
    try:
        params = ControllerParams.from_dict(read_yaml(a.params) or {}) if a.params else ControllerParams()
    except (ConfigError, ParameterError) as exc:
        print(f"airship-autopilot: {a.params}: {exc}", file=sys.stderr)
        return 2
    url = a.vehicle or f"udpin:127.0.0.1:{companion_port(a.id, a.port_offset)}"
    if a.tick_s is not None and not a.tick_s > 0.0:
        print(f"airship-autopilot: --tick-s must be > 0, got {a.tick_s}", file=sys.stderr)
        return 2
    if a.clock == "vehicle" and not url.startswith(("udpin:", "udpout:", "udp:")):
        print(f"airship-autopilot: --clock vehicle needs a UDP vehicle link, got --vehicle {url}", file=sys.stderr)
        return 2
    stop = {"now": False}

    def _stop(*_: object) -> None:
        stop["now"] = True

    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)
    sync = a.leader_sync or os.environ.get("AIRSHIP_LEADER_SYNC") or ("tick" if a.clock in ("vehicle", "lockstep") else "previous")
    if sync not in ("tick", "previous"):
        print(f"airship-autopilot: AIRSHIP_LEADER_SYNC must be tick or previous, got {sync!r}", file=sys.stderr)
        return 2
    if not a.leader_wait_ms > 0.0:
        print(f"airship-autopilot: --leader-wait-ms must be > 0, got {a.leader_wait_ms}", file=sys.stderr)
        return 2
    cfg = ModuleConfig(airship_id=a.id, leader_timeout_s=a.leader_timeout, seed=a.seed, params=params,
                       leader_sync=sync, leader_wait_s=a.leader_wait_ms / 1000.0)
    if a.peers < 0:
        print(f"airship-autopilot: --peers must be >= 0, got {a.peers}", file=sys.stderr)
        return 2
    endpoints = a.bus or ["tcp/127.0.0.1:7447"]
    with contextlib.ExitStack() as stack:
        try:
            session = _open_session(stack, endpoints, a.peers, a.peers_wait_s)
        except TimeoutError as exc:
            print(f"airship-autopilot {a.id}: {exc}", file=sys.stderr)
            return 1
        bus = SwarmBus(session, a.swarm)
        vehicle = VehicleLink(url, a.id)
        if a.clock == "vehicle":
            try:
                # Before the presence token (FormationTransport): present means stepped with
                # the vehicle from its next tick on.
                clock = VehicleTickClock(vehicle, bus, tick_s=a.tick_s, hello_timeout_s=a.vehicle_wait_s)
            except TimeoutError as exc:
                vehicle.close()
                print(f"airship-autopilot {a.id}: {exc} at {url}", file=sys.stderr)
                return 1
        transport = FormationTransport(bus, a.id)
        module = FormationModule(cfg, vehicle, transport)
        if a.clock == "lockstep":
            clock = LockstepClock(bus, f"autopilot-{a.id}", phase=a.lockstep_phase)
        elif a.clock == "realtime":
            clock = FreeRunningClock(1.0 / a.rate, a.speedup)
        try:
            while not stop["now"]:
                try:
                    t = clock.wait_tick(timeout_s=1.0)
                except LockstepError as exc:
                    if "timeout" in type(exc).__name__.lower():
                        # The clock is held (a ground-station step, a paused swarm): keep telling
                        # monitors the module is alive; its state does not change while held.
                        module.publish_status(clock.now())
                        continue
                    log.warning("clock: %s", exc)
                    break
                if not isinstance(clock, FreeRunningClock):
                    module.read_inputs(t)
                    clock.drained()
                else:
                    module.read_inputs()
                module.tick(t)
                clock.ack()
        finally:
            clock.close()
            transport.close()
            vehicle.close()
            bus.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
