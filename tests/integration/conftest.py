"""Fixtures that run the real `airship-sitl` process on loopback.

Ports: every SITL a test starts gets its own block of 8 UDP ports from 20000-24999 (this
suite's range), checked free before use, so tests never collide with each other.
"""

from __future__ import annotations

import itertools
import json
import os
import queue
import signal
import socket
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator, Optional

import pytest

REPO = Path(__file__).resolve().parents[2]
VENV_BIN = Path(sys.executable).parent
SITL_EXE = VENV_BIN / "airship-sitl"
AS800 = REPO / "configs" / "airships" / "as800.yaml"
HOME = (47.397742, 8.545594, 488.0)

_BLOCK = 8
_blocks = itertools.count((os.getpid() * 7) % ((25000 - 20000) // _BLOCK))


def _free(port: int) -> bool:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        s.bind(("127.0.0.1", port))
        return True
    except OSError:
        return False
    finally:
        s.close()


def alloc_ports(n: int = _BLOCK) -> list[int]:
    """n consecutive free UDP ports in 20000-24999."""
    n_blocks = (25000 - 20000) // _BLOCK
    for _ in range(n_blocks):
        base = 20000 + (next(_blocks) % n_blocks) * _BLOCK
        ports = list(range(base, base + n))
        if all(_free(p) for p in ports):
            return ports
    raise RuntimeError("no free UDP port block in 20000-24999")


@dataclass
class Sitl:
    """A running airship-sitl process and its ports."""

    proc: subprocess.Popen
    sysid: int
    gcs_port: int           # the vehicle sends GCS traffic here (listen on it)
    gcs_local: int
    api_port: int           # the vehicle sends API traffic here (MAVSDK udpin://127.0.0.1:api_port)
    api_local: int
    companion_port: int
    companion_local: int
    lines: "queue.Queue[str]" = field(default_factory=queue.Queue)
    ready: dict = field(default_factory=dict)
    stopped: Optional[dict] = None
    timeout_s: float = 30.0

    def wait_ready(self) -> "Sitl":
        """Block until the "ready" line (ports bound); raise with the output otherwise."""
        deadline = time.time() + self.timeout_s
        out = []
        while time.time() < deadline:
            try:
                line = self.lines.get(timeout=0.2)
            except queue.Empty:
                if self.proc.poll() is not None:
                    break
                continue
            out.append(line)
            if line.startswith("{") and '"ready"' in line:
                self.ready = json.loads(line)
                links = self.ready["links"]
                if "gcs" in links:
                    self.gcs_port, self.gcs_local = links["gcs"]["remote"], links["gcs"]["local"]
                if "api" in links:
                    self.api_port, self.api_local = links["api"]["remote"], links["api"]["local"]
                if "companion" in links:
                    self.companion_port = links["companion"]["remote"]
                    self.companion_local = links["companion"]["local"]
                return self
        self.stop()
        raise RuntimeError("airship-sitl did not become ready:\n" + "\n".join(out))

    @property
    def mavsdk_url(self) -> str:
        return f"udpin://127.0.0.1:{self.api_port}"

    def stop(self, timeout_s: float = 10.0) -> Optional[dict]:
        """SIGTERM by pid, wait, and return the "stopped" statistics line."""
        if self.proc.poll() is None:
            os.kill(self.proc.pid, signal.SIGTERM)
            try:
                self.proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                os.kill(self.proc.pid, signal.SIGKILL)
                self.proc.wait(5)
        deadline = time.time() + 2.0
        while self.stopped is None and time.time() < deadline:
            try:
                line = self.lines.get(timeout=0.2)
            except queue.Empty:
                continue
            if line.startswith("{") and '"stopped"' in line:
                self.stopped = json.loads(line)
        return self.stopped


def start_sitl(sysid: int = 1, *extra: str, speedup: float = 20.0, ports: Optional[list[int]] = None,
               gcs_port: Optional[int] = None, model: Path = AS800, timeout_s: float = 90.0,
               scheme: bool = False, wait: bool = True) -> Sitl:
    """Start airship-sitl and wait for its "ready" line (at most timeout_s: the first start of a
    fresh checkout compiles the physics, which took over 30 s on a loaded 2-core machine).
    scheme=True: no port overrides, the production scheme (with whatever --port-offset is in
    `extra`) decides."""
    p = ports or ([0] * _BLOCK if scheme else alloc_ports())
    gcs = gcs_port if gcs_port is not None else p[0]
    args = [str(SITL_EXE), "--id", str(sysid), "--model", str(model),
            "--home", f"{HOME[0]},{HOME[1]},{HOME[2]},0", "--speedup", str(speedup)]
    if not scheme:
        args += ["--gcs-port", str(gcs), "--gcs-local-port", str(p[1]),
                 "--api-port", str(p[2]), "--api-local-port", str(p[3]),
                 "--companion-port", str(p[4]), "--companion-local-port", str(p[5])]
    args += list(extra)
    env = dict(os.environ, MAVLINK20="1", PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    s = Sitl(proc, sysid, gcs, p[1], p[2], p[3], p[4], p[5])

    def pump() -> None:
        assert proc.stdout is not None
        for line in proc.stdout:
            s.lines.put(line.rstrip("\n"))

    threading.Thread(target=pump, daemon=True).start()
    s.timeout_s = timeout_s
    if wait:
        s.wait_ready()
    return s


@pytest.fixture
def sitl_factory() -> Iterator:
    started: list[Sitl] = []

    def make(*args, **kwargs) -> Sitl:
        s = start_sitl(*args, **kwargs)
        started.append(s)
        return s

    yield make
    for s in started:
        s.stop()
        tail = []
        while True:
            try:
                tail.append(s.lines.get_nowait())
            except queue.Empty:
                break
        # shown by pytest only when the test failed
        print(f"--- airship-sitl {s.sysid} (pid {s.proc.pid}, exit {s.proc.returncode}) ---")
        print("\n".join(tail[-40:]))


@pytest.fixture
def mavlink_home(tmp_path, monkeypatch) -> Path:
    """A HOME for MAVProxy (it creates ~/.mavproxy)."""
    monkeypatch.setenv("HOME", str(tmp_path))
    return tmp_path


@pytest.fixture
def port_block():
    """alloc_ports, for tests that need the same ports across a restart."""
    return alloc_ports


@pytest.fixture(scope="session")
def home() -> tuple[float, float, float]:
    """Home (lat deg, lon deg, alt m AMSL) every SITL of this suite starts at."""
    return HOME
