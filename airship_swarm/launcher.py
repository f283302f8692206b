"""Start a scenario's swarm: the embedded Zenoh router, the lockstep master, and per airship one
`airship-sitl` and one `airship-autopilot` process; stop all of it on request or when any child
dies, leaving no orphan and no bound port.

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

from airship_common.bus import SwarmBus
from airship_common.lockstep import LockstepError, LockstepMaster
from airship_common.zenoh_config import open_router
from airship_sitl.links.ports import default_ports
from airship_swarm.scenario import Scenario

log = logging.getLogger(__name__)

_PR_SET_PDEATHSIG = 1


def _die_with_parent() -> None:
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    except OSError:
        pass


def free_tcp_port(host: str = "127.0.0.1") -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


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
    router_endpoint: Optional[str] = None  # default: a free loopback TCP port
    swarm_id: str = "default"
    personality: str = "px4"
    seed: Optional[int] = None
    extra_router_connect: list[str] = field(default_factory=list)


class Swarm:
    """A running swarm; use as a context manager. `start()` returns when every process is up and
    registered with the clock; `stop()` ends everything it started."""

    def __init__(self, scenario: Scenario, opts: SwarmOptions) -> None:
        self.scenario = scenario
        self.opts = opts
        self.children: list[Child] = []
        self._stack = contextlib.ExitStack()
        self.bus: Optional[SwarmBus] = None
        self.master: Optional[LockstepMaster] = None
        self._clock_thread: Optional[threading.Thread] = None
        self._stop_clock = threading.Event()
        self.clock_error: Optional[BaseException] = None
        self.endpoint = opts.router_endpoint or f"tcp/127.0.0.1:{free_tcp_port()}"
        self.quantum_s = scenario.simulation.formation_period_s

    # -- lifecycle --------------------------------------------------------------------------

    def __enter__(self) -> "Swarm":
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def start(self, timeout_s: float = 60.0) -> None:
        o = self.opts
        o.run_dir.mkdir(parents=True, exist_ok=True)
        (o.run_dir / "logs").mkdir(exist_ok=True)
        session = self._stack.enter_context(open_router(self.endpoint))
        self.bus = SwarmBus(session, o.swarm_id)
        self._stack.callback(self.bus.close)
        names = set()
        for a in self.scenario.airships:
            names |= {f"sitl-{a.id}", f"autopilot-{a.id}"}
        self.master = LockstepMaster(self.bus, names, self.quantum_s, o.speedup,
                                     ack_timeout_s=30.0, start_timeout_s=timeout_s)
        self._stack.callback(self.master.close)
        env_path = o.run_dir / "environment.yaml"
        env_path.write_text(yaml.safe_dump(wind_config_of(self.scenario)))
        for a in self.scenario.airships:
            self._spawn(self._sitl_argv(a, env_path), f"sitl-{a.id}")
            self._spawn(self._autopilot_argv(a), f"autopilot-{a.id}")
        deadline = time.monotonic() + timeout_s
        while True:
            self.check_children()
            try:
                self.master.wait_for_participants(timeout_s=0.5)
                break
            except LockstepError:
                if time.monotonic() > deadline:
                    raise
        self._clock_thread = threading.Thread(target=self._run_clock, name="lockstep-master", daemon=True)
        self._clock_thread.start()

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
        if o.tlog_dir is not None:
            argv += ["--tlog", str(o.tlog_dir), "--tlog-links", "gcs"]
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
        return [sys.executable, "-m", "autopilot.cli", "--id", str(a.id), "--port-offset", str(o.port_offset),
                "--bus", self.endpoint, "--swarm", o.swarm_id, "--clock", "lockstep", "--seed", str(seed)]

    def _spawn(self, argv: list[str], name: str) -> Child:
        log_path = self.opts.run_dir / "logs" / f"{name}.log"
        prof = os.environ.get("AIRSHIP_PROFILE_DIR")
        if prof:
            # Benchmarks and performance work: each child writes a cProfile file when it exits.
            Path(prof).mkdir(parents=True, exist_ok=True)
            argv = [argv[0], "-m", "cProfile", "-o", str(Path(prof) / f"{name}.prof"), "-m"] + argv[2:]
        fh = open(log_path, "wb")
        env = dict(os.environ, MAVLINK20="1", PYTHONUNBUFFERED="1")
        proc = subprocess.Popen(argv, stdout=fh, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                preexec_fn=_die_with_parent, env=env)
        fh.close()
        child = Child(name, argv, proc, log_path)
        self.children.append(child)
        return child

    def _run_clock(self) -> None:
        assert self.master is not None
        try:
            while not self._stop_clock.is_set():
                self.master.step()
        except BaseException as exc:  # noqa: BLE001 - reported to the caller via clock_error
            if not self._stop_clock.is_set():
                self.clock_error = exc
                log.error("lockstep clock stopped: %s", exc)

    def check_children(self) -> None:
        """Raise RuntimeError naming the first child that exited, with the tail of its log."""
        for c in self.children:
            if c.proc is not None and c.proc.poll() is not None:
                tail = ""
                if c.log_path and c.log_path.exists():
                    tail = "\n".join(c.log_path.read_text(errors="replace").splitlines()[-15:])
                raise RuntimeError(f"{c.name} exited with status {c.proc.returncode}\n{tail}")

    def sim_time(self) -> float:
        return 0.0 if self.master is None else self.master.sim_time()

    def stop(self) -> None:
        self._stop_clock.set()
        if self._clock_thread is not None:
            self._clock_thread.join(timeout=2.0)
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
        """The endpoint map of the command-line contract (DESIGN.md)."""
        o = self.opts
        out = []
        for a in self.scenario.airships:
            p = default_ports(a.id, o.port_offset)
            out.append({"id": a.id, "sysid": a.id,
                        "mavsdk_url": f"udpin://0.0.0.0:{p.api_remote}",
                        "mavlink_url": f"udpin:127.0.0.1:{p.api_remote}",
                        "companion_url": f"udpin:127.0.0.1:{p.companion_remote}"})
        gcs = default_ports(self.scenario.airships[0].id, o.port_offset).gcs_remote
        return {"airships": out, "gcs_url": f"udpin:0.0.0.0:{gcs}", "zenoh_router": self.endpoint,
                "swarm_id": o.swarm_id}

    def write_endpoints(self, path: Path) -> None:
        path.write_text(json.dumps(self.endpoints(), indent=2) + "\n")
