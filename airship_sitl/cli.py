"""`airship-sitl`: one simulated airship (physics + flight controller) on its MAVLink links.

Example: airship-sitl --id 1 --model configs/airships/as800.yaml --home 47.397742,8.545594,488,0

When every link is bound it prints one JSON line to stdout, e.g.
{"event": "ready", "id": 1, "links": {"gcs": {"local": 14551, "remote": 14550}, ...}}
and runs until SIGINT/SIGTERM. Port scheme: airship_sitl/links/ports.py and docs/mavlink.md.
"""

from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")

import argparse
import contextlib
import json
import logging
import math
import signal
import sys
import time
from pathlib import Path
from typing import Optional, Sequence

from airship_common.clock import WallClock
from airship_sitl.fc.geo import GeoPoint
from airship_sitl.fc.modes import Personality
from airship_sitl.fc.sensors import Cylinder
from airship_sitl.links.ports import default_ports

DEFAULT_HOME = "47.397742,8.545594,488.0,0"  # PX4 SITL's default home (Zurich)


def _floats(text: str, n_min: int, n_max: int, what: str) -> list[float]:
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{what}: expected comma-separated numbers, got {text!r}") from None
    if not n_min <= len(vals) <= n_max:
        raise argparse.ArgumentTypeError(f"{what}: expected {n_min}..{n_max} numbers, got {len(vals)}")
    if not all(math.isfinite(v) for v in vals):
        raise argparse.ArgumentTypeError(f"{what}: values must be finite, got {text!r}")
    return vals


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="airship-sitl", description=__doc__.splitlines()[0])
    p.add_argument("--id", type=int, required=True, help="airship id = MAVLink system id (1..254)")
    p.add_argument("--model", required=True, help="airship model file (configs/airships/*.yaml)")
    p.add_argument("--home", default=DEFAULT_HOME,
                   help="home / start point LAT,LON,ALT_AMSL[,YAW_DEG] (default %(default)s)")
    p.add_argument("--origin", default=None,
                   help="local NED origin LAT,LON,ALT_AMSL shared by the swarm (default: home)")
    p.add_argument("--start-height", type=float, default=0.0,
                   help="start this many metres above home (default 0: on the ground, disarmed)")
    p.add_argument("--personality", choices=[x.value for x in Personality], default="px4")
    p.add_argument("--port-offset", type=int, default=0, help="K added to every port of the scheme")
    p.add_argument("--host", default="127.0.0.1", help="address the links bind to and send to")
    p.add_argument("--gcs-host", default=None, metavar="ADDR",
                   help="the GCS and API links send to ADDR (a ground station on another machine, "
                        "like PX4 SITL's -t) and listen on every interface; the companion link stays on --host")
    for link in ("gcs", "api", "companion"):
        p.add_argument(f"--{link}-port", type=int, default=None,
                       help=f"override: UDP port the {link} link sends to (0: none)")
        p.add_argument(f"--{link}-local-port", type=int, default=None,
                       help=f"override: UDP port the {link} link binds (0: any free port)")
    p.add_argument("--links", default="gcs,api,companion", help="links to open (comma-separated)")
    p.add_argument("--state-dir", default=None, help="directory for persisted parameters")
    p.add_argument("--tlog", default=None, help="directory for .tlog files of every link")
    p.add_argument("--tlog-links", default="gcs,api,companion", help="links recorded with --tlog")
    p.add_argument("--speedup", type=float, default=1.0, help="realtime clock: sim time / wall time (> 0)")
    p.add_argument("--companion-lockstep", action="store_true",
                   help="with --clock lockstep: the companion steps with this vehicle (airship-autopilot "
                        "--clock vehicle): each tick ends with a TIMESYNC request on the companion link and "
                        "the tick is acked once the companion answered it (waited for once the companion was "
                        "heard on the link; one silent for 2 s is not waited for until heard again)")
    p.add_argument("--lockstep-phase", default="sitl",
                   help="the master's phase this SITL steps in (default sitl: before the formation modules)")
    p.add_argument("--clock", choices=["realtime", "lockstep"], default="realtime",
                   help="realtime: paced by --speedup; lockstep: ticks of the swarm's LockstepMaster on --bus")
    p.add_argument("--bus", action="append", default=None,
                   help="Zenoh router endpoint (repeatable): the lockstep clock, whose ticks bring the other airships' true positions")
    p.add_argument("--swarm", default="default", help="swarm id (Zenoh key prefix)")
    p.add_argument("--env", default=None, help="environment file (WindConfig keys): wind and turbulence")
    p.add_argument("--dt", type=float, default=0.02, help="physics step, s")
    p.add_argument("--signing-key", default=None,
                   help="MAVLink 2 signing key: 64 hex digits, or @FILE holding them")
    p.add_argument("--signing-links", default="gcs,api,companion", help="links that sign/verify")
    p.add_argument("--obstacle", action="append", default=[], metavar="N,E,R[,D_TOP,D_BOTTOM]",
                   help="vertical cylinder obstacle in local NED metres (repeatable)")
    p.add_argument("--airship-radius", type=float, default=None,
                   help="radius other airships present to the obstacle sensor, m (default: model-based 5)")
    p.add_argument("--log-level", default="WARNING")
    return p


def _signing_key(arg: Optional[str]) -> Optional[bytes]:
    if arg is None:
        return None
    text = Path(arg[1:]).read_text().strip() if arg.startswith("@") else arg.strip()
    try:
        key = bytes.fromhex(text)
    except ValueError:
        raise SystemExit("airship-sitl: --signing-key must be 64 hex digits") from None
    if len(key) != 32:
        raise SystemExit(f"airship-sitl: --signing-key must be 32 bytes (64 hex digits), got {len(key)}")
    return key


def main(argv: Optional[Sequence[str]] = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=args.log_level.upper(), format="%(asctime)s airship-sitl[%(process)d] %(message)s")
    try:
        return _run(args)
    except (ValueError, OSError) as e:
        print(f"airship-sitl: {e}", file=sys.stderr)
        return 2


def _run(args: argparse.Namespace) -> int:
    if args.companion_lockstep and args.clock != "lockstep":
        raise ValueError("--companion-lockstep needs --clock lockstep (the companion steps with the vehicle's ticks)")
    # heavy imports after argument parsing so --help is fast
    from airship_sitl.airship import Airship
    from airship_sitl.fc.core import FcConfig
    from airship_sitl.fc.params import ParamFile, ParamStore, default_param_defs

    if not 1 <= args.id <= 254:
        raise ValueError(f"--id {args.id} outside 1..254")
    if not (args.speedup > 0 and math.isfinite(args.speedup)):
        raise ValueError(f"--speedup must be > 0, got {args.speedup}")
    h = _floats(args.home, 3, 4, "--home")
    home = GeoPoint(h[0], h[1], h[2])
    yaw0 = math.radians(h[3]) if len(h) == 4 else 0.0
    origin = home if args.origin is None else GeoPoint(*_floats(args.origin, 3, 3, "--origin"))
    obstacles = []
    for text in args.obstacle:
        v = _floats(text, 3, 5, "--obstacle")
        obstacles.append(Cylinder(v[0], v[1], v[2], *(v[3:] if len(v) == 5 else ())))
    link_names = [x for x in args.links.split(",") if x]
    for ln in link_names:
        if ln not in ("gcs", "api", "companion"):
            raise ValueError(f"--links: unknown link {ln!r}")
    key = _signing_key(args.signing_key)
    signed_links = set(x for x in args.signing_links.split(",") if x)

    from airship_sitl.fc.geo import LocalFrame
    frame = LocalFrame(origin)
    home_ned = frame.to_ned(home.lat_deg, home.lon_deg, home.alt_m)
    p0 = (home_ned[0], home_ned[1], home_ned[2] - args.start_height)
    from airship_sitl.physics.params import load_airship_model

    model = load_airship_model(args.model)
    wind = disturbance = None
    if args.env:
        from airship_common.config import load_yaml_model
        from airship_sitl.environment.config import WindConfig, build_environment

        wind, disturbance = build_environment(load_yaml_model(args.env, WindConfig), args.id, model.tau_max)
    airship = Airship(model, p0_ned_m=p0, yaw0_rad=yaw0, dt_s=args.dt, wind=wind, disturbance=disturbance)
    Airship.warm_up(model, args.dt)
    # The model's station-keeping radius scales the navigation defaults.
    accept_radius_m = airship.limits.accept_radius_m

    saved: dict = {}
    pfile = None
    if args.state_dir:
        pfile = ParamFile(args.state_dir, args.id)
        saved = pfile.load()
    params = ParamStore(
        default_param_defs(u_max_mps=airship.limits.u_max_mps, sysid=args.id,
                           climb_max_mps=airship.limits.climb_max_mps, accept_radius_m=accept_radius_m), saved,
        on_change=pfile.save if pfile else None)
    for name in params.ignored_saved:
        logging.warning("saved parameter %s ignored (unknown, read-only or out of range)", name)

    ports = default_ports(args.id, args.port_offset)
    uid = (0x4153_4800 << 32) | ((args.port_offset & 0xFFFF) << 8) | args.id
    cfg = FcConfig(
        sysid=args.id, origin=origin, home=home, personality=Personality(args.personality),
        links=tuple(link_names), uid=uid, unix_epoch0_s=time.time(), obstacles=tuple(obstacles),
        airship_radius_m=args.airship_radius or 5.0, accept_radius_m=accept_radius_m)
    if args.clock == "lockstep" and not args.bus:
        raise ValueError("--clock lockstep needs --bus (the Zenoh router of the swarm)")
    with contextlib.ExitStack() as stack:
        bus = None
        if args.bus:
            from airship_common.bus import SwarmBus
            from airship_common.zenoh_config import open_client

            session = stack.enter_context(open_client(args.bus))
            bus = SwarmBus(session, args.swarm)
        return _serve(args, airship, cfg, params, ports, key, signed_links, link_names, bus, stack)


def _serve(args, airship, cfg, params, ports, key, signed_links, link_names, bus, stack) -> int:
    from airship_sitl.fc.core import FlightController
    from airship_sitl.fc.geo import LocalFrame
    from airship_sitl.fc.runner import CompanionLockstep, RealTimePacer, Runner, TickPacer
    from airship_sitl.links.tlog import TlogWriter
    from airship_sitl.links.udp import MavlinkCodec, UdpLink

    link_clock = WallClock(1.0)  # protocol timers are judged by clients in wall time
    if args.clock == "lockstep":
        from airship_common.lockstep import LockstepClock, LockstepTimeout
        from airship_sitl.swarm_io import OtherAirships, truth_payload

        ticks = LockstepClock(bus, f"sitl-{args.id}", phase=args.lockstep_phase)
        stack.callback(ticks.close)
        sim_clock = ticks
        others = OtherAirships(args.id, LocalFrame(cfg.origin))
        pacer = TickPacer(ticks, timeout_s=0.25, timeout_exc=LockstepTimeout,
                          ack_payload=lambda: truth_payload(args.id, fc.position_geodetic()))

        def on_step(f: FlightController) -> None:
            # The world of the previous tick came with this one; converted only when the
            # obstacle sensor looks (2 Hz).
            others.offer(ticks.tick_payload)
            f.set_other_airships(others.snapshot())
    else:
        sim_clock = WallClock(args.speedup)
        pacer = RealTimePacer(sim_clock, airship.dt_s, args.speedup)
        on_step = None
    fc = FlightController(airship, sim_clock, cfg, link_clock=link_clock, params=params)

    scheme = {
        "gcs": (ports.gcs_remote, ports.gcs_local),
        "api": (ports.api_remote, ports.api_local),
        "companion": (ports.companion_remote, ports.companion_local),
    }
    links = []
    info = {}
    try:
        for ln in link_names:
            remote, local = scheme[ln]
            o_remote = getattr(args, f"{ln}_port")
            o_local = getattr(args, f"{ln}_local_port")
            remote = remote if o_remote is None else o_remote
            local = local if o_local is None else o_local
            tlog = None
            if args.tlog and ln in args.tlog_links.split(","):
                name = f"airship-{args.id}.tlog" if ln == "gcs" else f"airship-{args.id}-{ln}.tlog"
                tlog = TlogWriter(Path(args.tlog) / name)
            codec = MavlinkCodec(
                args.id, 1, signing_key=key if ln in signed_links else None,
                require_signed=params["MAV_SIGN_REQ"] >= 1, link_id=len(links), tlog=tlog)
            bind_addr, send_addr = args.host, args.host
            if args.gcs_host is not None and ln in ("gcs", "api"):
                bind_addr, send_addr = "0.0.0.0", args.gcs_host
            link = UdpLink(ln, codec, (bind_addr, local), (send_addr, remote) if remote else None,
                           skip_dead=ln == "gcs")
            links.append(link)
            info[ln] = {"local": link.local_port, "remote": remote or None}
    except OSError as e:
        for link in links:
            link.close()
        raise OSError(f"cannot bind link ports: {e}") from e

    def on_param(name: str, value: float) -> None:
        if name == "MAV_SIGN_REQ":
            for link in links:
                link.codec.set_require_signed(value >= 1)

    params.add_listener(on_param)
    companion = CompanionLockstep() if args.companion_lockstep else None
    runner = Runner(fc, links, pacer, on_step=on_step, companion=companion)
    stopping = {"flag": False}

    def _stop(signum, _frame):
        stopping["flag"] = True

    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)
    print(json.dumps({"event": "ready", "id": args.id, "personality": args.personality,
                      "links": info, "pid": os.getpid()}), flush=True)
    try:
        runner.run(lambda: stopping["flag"])
    except Exception as e:  # lockstep master gone or stopped: leave cleanly, say why
        from airship_common.lockstep import LockstepError

        if not isinstance(e, LockstepError):
            raise
        logging.warning("lockstep ended: %s", e)
    finally:
        runner.close()
        counters = {ln.name: ln.codec.counters.as_dict() for ln in links}
        print(json.dumps({"event": "stopped", "id": args.id, "fc": fc.counters, "links": counters}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
