"""Start a scenario's swarm: the embedded Zenoh router, the lockstep master, and per airship one
`airship-sitl` and one `airship-autopilot` process; stop all of it on request or when any child
dies, leaving no orphan and no bound port.

A swarm spread over machines (scenario bus.hosts) has one launcher per host (``host``): each
starts its router and only its own airships; the host with the clock runs the lockstep master,
which waits for every airship of the scenario, the others follow that clock (LockstepWatcher) and
end when it ends.

Children get PR_SET_PDEATHSIG, so they die with the launcher even if it is killed with SIGKILL.
"""

from __future__ import annotations

import contextlib
import ctypes
import json
import logging
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import yaml
import zenoh

from airship_common.bus import SwarmBus
from airship_common.lockstep import LockstepError, LockstepMaster, LockstepWatcher
from airship_common.zenoh_config import CREDENTIALS_ENV, LEASE_ENV, loopback_of, open_router, router_config
from airship_sitl.links.ports import default_ports, router_port
from airship_swarm.scenario import Scenario, ScenarioError
from airship_swarm.tlog_share import TlogServer
from airship_swarm.world import WorldRelay
from ground_station.mission_files import ConfigIssue

log = logging.getLogger(__name__)

_PR_SET_PDEATHSIG = 1
LOCKSTEP_PHASES = ("sitl", "autopilot")
"""Each tick k: every SITL steps its physics to t_k and sends its telemetry (the state at t_k);
each formation module reads it and sends its setpoint, which the SITL applies from t_k on
(docs/transport.md, "Phases"). Module clock "vehicle": the module's tick is its SITL's request at
the end of that telemetry and the SITL acks tick k once its module answered, so the "autopilot"
phase stays empty (one tick and one ack per SITL and tick); "master": the modules are the
master's second phase (a tick and an ack more per module and tick, but the modules start only
once every SITL has stepped)."""


def _die_with_parent() -> None:
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    except OSError:
        pass


def free_tcp_port(host: str = "127.0.0.1") -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


MODULE_CLOCKS = ("vehicle", "master")


def participant_names(airships, modules: bool = False) -> set[str]:
    """The lockstep participants of these airships: ``sitl-<id>``, and ``autopilot-<id>`` when
    the formation modules step with the master (module clock "master") instead of with their
    vehicles."""
    names = {f"sitl-{a.id}" for a in airships}
    return names | {f"autopilot-{a.id}" for a in airships} if modules else names


def wind_config_of(scenario: Scenario) -> dict:
    """The scenario's wind (an airship_sitl.environment.WindConfig) as environment-file keys."""
    return scenario.wind.model_dump(mode="json", exclude_none=True)


@dataclass
class Child:
    name: str
    argv: list[str]
    proc: Optional[subprocess.Popen] = None
    log_path: Optional[Path] = None


@dataclass
class SwarmOptions:
    speedup: Optional[float] = None        # None = as fast as possible (lockstep "max")
    run_dir: Path = Path("out")
    tlog_dir: Optional[Path] = None        # SITL GCS-link tlogs: <tlog_dir>/airship-<id>.tlog
    port_offset: int = 0
    router_endpoint: Optional[str] = None  # default: loopback TCP 7447 + port_offset
    swarm_id: str = "default"
    personality: str = "px4"
    seed: Optional[int] = None
    tolerate_lost: bool = False            # go on when a process dies (failure tests)
    extra_router_connect: list[str] = field(default_factory=list)
    host: Optional[str] = None             # bus.hosts entry this launcher runs; None: the whole swarm
    module_clock: Optional[str] = None     # "vehicle", "master"; None: Swarm.module_clock decides


class Swarm:
    """A running swarm; use as a context manager. `start()` returns when every process is up and
    registered with the clock; `stop()` ends everything it started."""

    def __init__(self, scenario: Scenario, opts: SwarmOptions) -> None:
        self.scenario = scenario
        self.opts = opts
        self.children: list[Child] = []
        self._argv_of: dict[str, list[str]] = {}
        self._stack = contextlib.ExitStack()
        self.world: Optional[WorldRelay] = None
        self.bus: Optional[SwarmBus] = None
        self.master: Optional[LockstepMaster] = None
        self._clock_thread: Optional[threading.Thread] = None
        self._stop_clock = threading.Event()
        self._clock_cv = threading.Condition()
        self._pause_at = float("inf")
        self._clock_held = False   # the clock thread stands at a hold (no tick under way)
        self._present: set[int] = set()   # airships whose module's presence token is up
        self.clock_error: Optional[BaseException] = None
        self.lost: list[tuple[str, int]] = []
        self.failed = False
        """A child died or the clock or the start failed: the stop then says nothing to the
        other hosts, which see the clock vanish (exit 1) instead of an end (exit 0)."""
        self.watcher: Optional[LockstepWatcher] = None
        self.part = scenario.host_part(opts.host)
        """What this launcher runs (all of the scenario, or its host's share: bus.hosts)."""
        self.airships = [scenario.airship(i) for i in self.part.airship_ids]
        """The airships whose processes this launcher starts."""
        if opts.module_clock is not None and opts.module_clock not in MODULE_CLOCKS:
            raise ValueError(f"module clock must be one of {', '.join(MODULE_CLOCKS)}, got {opts.module_clock!r}")
        if opts.module_clock == "master" and not self.part.whole:
            raise ValueError(f"host {opts.host}: module clock 'master' needs the whole swarm on one launcher; "
                             "across hosts the modules step with their vehicles")
        self.module_clock = opts.module_clock or (
            "master" if self.part.whole and opts.speedup is not None and opts.speedup <= 1.0 else "vehicle")
        """What the formation modules step with (docs/transport.md, "Phases"). By default their
        vehicles, one master round trip per tick (the speed-up); at real time on one host the
        master, whose second phase starts the modules only once every SITL has stepped, so a
        follower's setpoint does not wait behind the other SITLs (the formation loop's latency).
        Both fly the same flight. A swarm over hosts always steps them with their vehicles: the
        hosts then need not agree on it."""
        self.router_listen: list[str] = (
            list(self.part.router_listen) if self.part.router_listen
            else [opts.router_endpoint or f"tcp/127.0.0.1:{router_port(opts.port_offset)}"])
        """Endpoints the launcher's router listens on (scenario bus.router_listen or the host's,
        else loopback TCP 7447 + port offset: a swarm at another offset has its own router)."""
        self.router_connect: list[str] = [*self.part.router_connect, *opts.extra_router_connect]
        """Other hosts' routers the launcher's router connects to (bus.router_connect)."""
        plain = next((e for e in self.router_listen if e.startswith("tcp/")), None)
        self._children_listen: list[str] = []
        if plain is None:
            # The scenario's endpoints are for other hosts (tls/, quic/ ...): this host's processes
            # reach the router over plain TCP on loopback, which never leaves the machine.
            plain = f"tcp/127.0.0.1:{free_tcp_port()}"
            self._children_listen = [plain]
        self.endpoint = loopback_of(plain)
        """Where this host's processes reach the router: the loopback form of the first tcp/
        listen endpoint, else a loopback TCP port added for them."""
        self.quantum_s = scenario.simulation.formation_period_s

    # -- lifecycle --------------------------------------------------------------------------

    def __enter__(self) -> "Swarm":
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def start(self, timeout_s: float = 60.0, hold_at_s: Optional[float] = None) -> None:
        """Start the router, the master and every child; the clock then runs freely, or, with
        hold_at_s (sim s), runs to hold_at_s and holds there until run_until / run_free. On a
        host without the clock: the router and this host's children, no master (hold_at_s is
        the clock host's to give); returns when the children are on the bus."""
        try:
            self._start(timeout_s, hold_at_s)
        except BaseException:
            self.failed = True
            raise

    def _start(self, timeout_s: float, hold_at_s: Optional[float]) -> None:
        o = self.opts
        if hold_at_s is not None:
            self._pause_at = float(hold_at_s)
        o.run_dir.mkdir(parents=True, exist_ok=True)
        (o.run_dir / "logs").mkdir(exist_ok=True)
        if self._children_listen and (self.scenario.bus is None or self.scenario.bus.credentials_file is None):
            log.warning("router_listen has no tcp/ endpoint: this host's processes reach the router on %s, "
                        "which every local user can join; set bus.credentials_file to authenticate them",
                        self._children_listen[0])
        try:
            session = self._stack.enter_context(open_router(self._router_config()))
        except zenoh.ZError as exc:
            where = ("router_listen, config_file, credentials_file" if self.part.router_listen
                     else f"the port of --port-offset {o.port_offset}: another swarm at that offset?")
            raise RuntimeError(f"{self.scenario.source or self.scenario.name}: bus: the Zenoh router did not "
                               f"open on {', '.join(self.router_listen)} ({where}): {exc}") from None
        self.bus = SwarmBus(session, o.swarm_id)
        self._stack.callback(self.bus.close)
        if o.tlog_dir is not None:
            # Another host's `run` builds its report from these (airship_swarm.tlog_share).
            server = TlogServer(session, o.swarm_id, {a.id: o.tlog_dir / f"airship-{a.id}.tlog" for a in self.airships})
            self._stack.callback(server.close)
        if self.part.runs_clock:
            self.world = WorldRelay(self.quantum_s)
            self.master = LockstepMaster(self.bus, participant_names(self.scenario.airships, self._modules_in_master),
                                         self.quantum_s,
                                         o.speedup, ack_timeout_s=30.0, start_timeout_s=timeout_s,
                                         on_participant_lost=self._on_lost if o.tolerate_lost else None,
                                         phases=LOCKSTEP_PHASES, two_phase=False,
                                         tick_payload=self.world.tick_payload,
                                         on_ack_payload=self.world.on_ack)
            self._stack.callback(self.master.close)
        else:
            self.watcher = LockstepWatcher(self.bus, LOCKSTEP_PHASES[0])
            self._stack.callback(self.watcher.close)
        if not self._modules_in_master:
            sub = self.bus.watch_presence(self._on_presence)
            self._stack.callback(sub.close)
        env_path = o.run_dir / "environment.yaml"
        env_path.write_text(yaml.safe_dump(wind_config_of(self.scenario)))
        for a in self.airships:
            self._spawn(self._sitl_argv(a, env_path), f"sitl-{a.id}")
            # A module waits for its vehicle as long as the launch waits for the swarm: a cold
            # first start (the physics compiled on a loaded machine) takes longer than 30 s.
            self._spawn(self._autopilot_argv(a) + ["--vehicle-wait-s", repr(timeout_s)],
                        f"autopilot-{a.id}")
        deadline = time.monotonic() + timeout_s
        if self.watcher is not None:
            # The clock is another host's: this host is up when its processes are on the bus
            # (they register with that host's master whenever it runs).
            while True:
                self.check_children()
                missing = set(self.watcher.wait_for_members(participant_names(self.airships, self._modules_in_master), 0.5))
                missing |= self._modules_not_present(0.5)
                if not missing:
                    return
                if time.monotonic() > deadline:
                    raise LockstepError(f"not on the bus after {timeout_s:.0f} s: {', '.join(sorted(missing))}")
        while True:
            self.check_children()
            try:
                self.master.wait_for_participants(timeout_s=0.5)
                missing = self._modules_not_present(0.5)
                if not missing:
                    break
                if time.monotonic() > deadline:
                    raise LockstepError(f"not on the bus after {timeout_s:.0f} s: {', '.join(sorted(missing))}")
            except LockstepError:
                if time.monotonic() > deadline:
                    raise
        self._clock_thread = threading.Thread(target=self._run_clock, name="lockstep-master", daemon=True)
        self._clock_thread.start()

    @property
    def _modules_in_master(self) -> bool:
        return self.module_clock == "master"

    def _modules_not_present(self, wait_s: float = 0.0) -> set[str]:
        """Module clock "vehicle": the modules whose presence token is not up yet
        (``autopilot-<id>``), of the whole scenario on the clock's host (whose master would
        otherwise tick before another host's modules are up), else of this host. A module
        declares it after its vehicle has heard from it, so once all are present each steps
        with its vehicle from the first tick on (the master's participants are the SITLs).
        Waits up to wait_s (wall) for the missing ones."""
        if self._modules_in_master:
            return set()
        airships = self.scenario.airships if self.part.runs_clock else self.airships
        deadline = time.monotonic() + wait_s
        with self._clock_cv:
            while True:
                missing = {f"autopilot-{a.id}" for a in airships if a.id not in self._present}
                left = deadline - time.monotonic()
                if not missing or left <= 0.0:
                    return missing
                self._clock_cv.wait(left)

    def _on_presence(self, sysid: int, alive: bool) -> None:
        with self._clock_cv:
            if alive:
                self._present.add(sysid)
            else:
                self._present.discard(sysid)
            self._clock_cv.notify_all()

    def _router_config(self) -> zenoh.Config:
        """The router's zenoh.Config: the scenario's bus.config_file if any, with this swarm's
        settings (mode, listen and connect endpoints, lease, scouting, bus.credentials_file)
        written over it (zenoh_config.router_config's ``base``)."""
        bus = self.scenario.bus
        creds = bus.credentials_file if bus is not None else None
        base = bus.config_file if bus is not None else None
        try:
            return router_config([*self.router_listen, *self._children_listen], connect_routers=self.router_connect,
                                 lease_ms=self.scenario.lease_ms, credentials_file=creds, base=base)
        except zenoh.ZError as exc:
            if base is None:
                raise
            raise ScenarioError(self.scenario.source or "<scenario>", [ConfigIssue(
                "bus.config_file", f"{base} is not a Zenoh config: {exc}")]) from None

    def _sitl_argv(self, a, env_path: Path) -> list[str]:
        sc, o = self.scenario, self.opts
        home = sc.start_geodetic(a.id)
        origin = sc.origin
        argv = [sys.executable, "-m", "airship_sitl.cli", "--id", str(a.id), "--model", str(a.model),
                "--home", f"{home.lat_deg:.9f},{home.lon_deg:.9f},{origin.alt_m:.3f},{a.start.yaw_deg}",
                "--origin", f"{origin.lat_deg:.9f},{origin.lon_deg:.9f},{origin.alt_m:.3f}",
                "--start-height", f"{a.start.h_up_m}", "--personality", o.personality,
                "--port-offset", str(o.port_offset), "--dt", str(sc.simulation.physics_dt_s),
                "--clock", "lockstep", "--bus", self.endpoint, "--swarm", o.swarm_id,
                "--env", str(env_path), "--state-dir", str(o.run_dir / "state" / f"airship-{a.id}")]
        if not self._modules_in_master:
            argv.append("--companion-lockstep")
        if o.tlog_dir is not None:
            argv += ["--tlog", str(o.tlog_dir), "--tlog-links", "gcs"]
        if self.part.mavlink_to is not None:
            argv += ["--gcs-host", self.part.mavlink_to]
        for ob in sc.obstacles:
            top = ob.top_h_up_m
            spec = f"{ob.north_m},{ob.east_m},{ob.radius_m}"
            if top is not None:
                spec += f",{-top},{1e6}"
            argv += ["--obstacle", spec]
        return argv

    def _autopilot_argv(self, a) -> list[str]:
        o = self.opts
        seed = self.scenario.seed if o.seed is None else o.seed
        argv = [sys.executable, "-m", "autopilot.cli", "--id", str(a.id), "--port-offset", str(o.port_offset),
                "--bus", self.endpoint, "--swarm", o.swarm_id, "--seed", str(seed)]
        if self._modules_in_master:
            argv += ["--clock", "lockstep"]
        else:
            argv += ["--clock", "vehicle", "--tick-s", repr(self.quantum_s)]
        if self.part.whole and self.scenario.formation_links_direct and len(self.scenario.airships) > 1:
            argv += ["--peers", str(len(self.scenario.airships) - 1)]
        params = self.scenario.controller.params_for(a.id)
        if params:
            path = self.opts.run_dir / f"controller-{a.id}.yaml"
            path.write_text(yaml.safe_dump(params, sort_keys=True))
            argv += ["--params", str(path)]
        return argv

    def child_env(self) -> dict[str, str]:
        """Environment of every child: MAVLink 2, unbuffered output, the scenario's Zenoh lease
        and credentials file (AIRSHIP_ZENOH_LEASE_MS, AIRSHIP_ZENOH_CREDENTIALS, read by
        airship_common.zenoh_config)."""
        env = dict(os.environ, MAVLINK20="1", PYTHONUNBUFFERED="1", **{LEASE_ENV: str(self.scenario.lease_ms)})
        bus = self.scenario.bus
        if bus is not None and bus.credentials_file is not None:
            env[CREDENTIALS_ENV] = str(bus.credentials_file)
        else:
            # One from the user's shell (meant for airship-gcs) would make the children present
            # credentials to a router that has none, which refuses them.
            env.pop(CREDENTIALS_ENV, None)
        return env

    def _spawn(self, argv: list[str], name: str) -> Child:
        log_path = self.opts.run_dir / "logs" / f"{name}.log"
        self._argv_of[name] = argv
        prof = os.environ.get("AIRSHIP_PROFILE_DIR")
        if prof:
            # Benchmarks and performance work: each child writes a cProfile file when it exits.
            Path(prof).mkdir(parents=True, exist_ok=True)
            argv = [argv[0], "-m", "cProfile", "-o", str(Path(prof) / f"{name}.prof"), "-m"] + argv[2:]
        fh = open(log_path, "ab")
        env = self.child_env()
        proc = subprocess.Popen(argv, stdout=fh, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                preexec_fn=_die_with_parent, env=env)
        fh.close()
        child = Child(name, argv, proc, log_path)
        self.children.append(child)
        return child

    def _on_lost(self, name: str, tick: int) -> None:
        log.warning("%s left the lockstep at tick %d; the swarm goes on without it", name, tick)
        self.lost.append((name, tick))

    def _run_clock(self) -> None:
        assert self.master is not None
        try:
            while not self._stop_clock.is_set():
                with self._clock_cv:
                    held = False
                    while self.master.sim_time() >= self._pause_at - 1e-9 and not self._stop_clock.is_set():
                        if not held:
                            # Participants serve their links at once instead of after their
                            # tick timeout: a ground-station step is its own round trips.
                            self.master.hold()
                        held = True
                        self._clock_held = True
                        self._clock_cv.notify_all()
                        self._clock_cv.wait(timeout=0.2)
                    self._clock_held = False
                if self._stop_clock.is_set():
                    break
                if held:
                    # A hold is a pause: real time goes on from here, not in a sprint that
                    # makes up for it (clients would see the swarm run faster than asked).
                    self.master.rebase_pacing()
                self.master.step()
        except BaseException as exc:  # noqa: BLE001 - reported to the caller via clock_error
            if not self._stop_clock.is_set():
                self.clock_error = exc
                log.error("lockstep clock stopped: %s", exc)

    @property
    def clock_host(self) -> Optional[str]:
        """Name of the host whose launcher runs the clock (None: this one)."""
        return None if self.part.runs_clock else self.scenario.clock_host

    def finished(self) -> bool:
        """On a host without the clock: the clock's host ended the run (or vanished: see
        ``clock_vanished``) and every process here has left it. Always False on the clock's
        host (it ends the run)."""
        if self.watcher is None or not self.watcher.ended:
            return False
        return all(c.proc is None or c.proc.poll() is not None for c in self.children)

    @property
    def clock_vanished(self) -> bool:
        """On a host without the clock: the clock's master went without ending the run (its
        launcher was killed, its host or the link to it lost)."""
        return self.watcher is not None and self.watcher.vanished

    def check_children(self) -> None:
        """Raise RuntimeError naming the first child that exited, with the tail of its log
        (processes that left after the clock's host ended the run exited as they should)."""
        ended = self.watcher is not None and self.watcher.ended
        for c in self.children:
            if c.proc is not None and c.proc.poll() is not None:
                if ended and c.proc.returncode == 0:
                    continue
                self.failed = True
                tail = ""
                if c.log_path and c.log_path.exists():
                    tail = "\n".join(c.log_path.read_text(errors="replace").splitlines()[-15:])
                raise RuntimeError(f"{c.name} exited with status {c.proc.returncode}\n{tail}")

    def sim_time(self) -> float:
        """Sim time (s): the master's, or on a host without the clock the latest tick seen."""
        if self.master is not None:
            return self.master.sim_time()
        return 0.0 if self.watcher is None else self.watcher.sim_time()

    def _need_clock(self, what: str) -> None:
        if not self.part.runs_clock:
            raise RuntimeError(f"{what}: the clock runs on host {self.clock_host!r}, not on "
                               f"{self.part.name!r}; step it from there")

    def run_until(self, t_s: float, wall_timeout_s: float = 600.0) -> float:
        """Let sim time run to t_s, then hold the clock there (the processes keep serving their
        links: heartbeats go on). Returns the sim time reached."""
        self._need_clock("run_until")
        deadline = time.monotonic() + wall_timeout_s
        with self._clock_cv:
            self._pause_at = t_s
            self._clock_cv.notify_all()
            # Until the clock thread stands at the hold: a t_s already passed stops it after the
            # tick it may be stepping, and only then is every participant's tick acknowledged
            # (each SITL's .tlog written out up to it).
            while self.sim_time() < t_s - 1e-9 or not self._clock_held:
                self.check_children()
                if self.clock_error is not None:
                    raise RuntimeError(f"lockstep clock failed: {self.clock_error}")
                if self._stop_clock.is_set():
                    break
                if time.monotonic() > deadline:
                    raise TimeoutError(f"sim time {self.sim_time():.1f} s did not reach {t_s:.1f} s")
                self._clock_cv.wait(timeout=0.2)
        return self.sim_time()

    def hold(self, wall_timeout_s: float = 60.0) -> float:
        """Hold the clock after the tick it is at (or stepping); returns that sim time."""
        return self.run_until(self.sim_time(), wall_timeout_s)

    def run_free(self) -> None:
        """Let the clock run on without a stop time."""
        self._need_clock("run_free")
        with self._clock_cv:
            self._pause_at = float("inf")
            self._clock_cv.notify_all()

    def child(self, name: str) -> Child:
        for c in self.children:
            if c.name == name:
                return c
        raise KeyError(name)

    def kill(self, name: str) -> None:
        """SIGKILL a child (a crash, for failure tests); the swarm goes on if tolerate_lost."""
        c = self.child(name)
        assert c.proc is not None
        c.proc.kill()
        c.proc.wait()
        self.children.remove(c)

    def restart(self, name: str) -> Child:
        """Start a child again with its original command line."""
        for c in list(self.children):
            if c.name == name and c.proc is not None and c.proc.poll() is None:
                raise RuntimeError(f"{name} is still running")
        argv = self._argv_of[name]
        return self._spawn(argv, name)

    def stop(self) -> None:
        self._stop_clock.set()
        with self._clock_cv:
            self._clock_cv.notify_all()
        if self._clock_thread is not None:
            self._clock_thread.join(timeout=2.0)
        if self.master is not None and not (self.failed or self.clock_error is not None):
            # Said before the master's token goes: other hosts tell an end from a crash.
            with contextlib.suppress(zenoh.ZError):
                self.master.stop()
        for c in self.children:
            if c.proc is not None and c.proc.poll() is None:
                c.proc.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + 5.0
        for c in self.children:
            if c.proc is None:
                continue
            try:
                c.proc.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                c.proc.kill()
                c.proc.wait()
        self._stack.close()

    # -- endpoints --------------------------------------------------------------------------

    def endpoints(self) -> dict:
        """The endpoint map of the command-line contract (DESIGN.md): this launcher's airships.
        With the host's mavlink_to, mavlink_url is for a client on that machine."""
        o = self.opts
        gcs_addr = self.part.mavlink_to or "127.0.0.1"
        out = []
        for a in self.airships:
            p = default_ports(a.id, o.port_offset)
            out.append({"id": a.id, "sysid": a.id,
                        "mavsdk_url": f"udpin://0.0.0.0:{p.api_remote}",
                        "mavlink_url": f"udpin:{gcs_addr}:{p.api_remote}",
                        "companion_url": f"udpin:127.0.0.1:{p.companion_remote}"})
        gcs = default_ports(self.scenario.airships[0].id, o.port_offset).gcs_remote
        eps = {"airships": out, "gcs_url": f"udpin:0.0.0.0:{gcs}", "zenoh_router": self.endpoint,
               "zenoh_router_listen": self.router_listen, "swarm_id": o.swarm_id}
        if self.part.name is not None:
            eps["host"] = self.part.name
            eps["clock_host"] = self.clock_host or self.part.name
        return eps

    def write_endpoints(self, path: Path) -> None:
        path.write_text(json.dumps(self.endpoints(), indent=2) + "\n")
