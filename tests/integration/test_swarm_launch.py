"""`airship-swarm launch`: endpoints for real clients, a clean stop, no orphans, ports freed."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from pymavlink import mavutil

REPO = Path(__file__).resolve().parents[2]
PAIR = REPO / "tests" / "scenarios" / "data" / "pair_column.yaml"
OFFSET = 4000   # keep clear of the scenario tests' default ports

pytestmark = pytest.mark.slow


def _children(pid: int) -> set[int]:
    out = subprocess.run(["ps", "-o", "pid=", "--ppid", str(pid)], capture_output=True, text=True).stdout
    return {int(x) for x in out.split()}


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    stat = Path(f"/proc/{pid}/stat")
    return stat.exists() and stat.read_text().split()[2] != "Z"


def _launch(tmp_path: Path, *extra: str) -> tuple[subprocess.Popen, dict, set[int]]:
    eps = tmp_path / "endpoints.json"
    proc = subprocess.Popen(
        [sys.executable, "-m", "airship_swarm.cli", "launch", str(PAIR), "--speedup", "5",
         "--endpoints", str(eps), "--port-offset", str(OFFSET), "--run-dir", str(tmp_path / "run"), *extra],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=REPO)
    deadline = time.time() + 90
    while not eps.exists():
        assert proc.poll() is None, proc.stderr.read().decode()[-2000:]
        assert time.time() < deadline, "no endpoints file"
        time.sleep(0.2)
    time.sleep(0.2)
    return proc, json.loads(eps.read_text()), _children(proc.pid)


def test_launch_serves_clients_and_stops_everything_on_sigterm(tmp_path) -> None:
    proc, eps, kids = _launch(tmp_path)
    try:
        assert len(kids) == 4       # a SITL and a formation module per airship
        assert [a["sysid"] for a in eps["airships"]] == [1, 2]
        for a in eps["airships"]:
            m = mavutil.mavlink_connection(a["mavlink_url"], source_system=250)
            hb = m.wait_heartbeat(timeout=20)
            assert hb is not None and m.target_system == a["sysid"]
            m.close()
    finally:
        proc.send_signal(signal.SIGTERM)
        rc = proc.wait(timeout=30)
    assert rc == 0
    assert not any(_alive(p) for p in kids)
    # Every UDP port of the scheme is free again.
    for a in eps["airships"]:
        for port in (15300 + OFFSET + a["id"], 15900 + OFFSET + a["id"], 14550 + OFFSET + a["id"]):
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
                s.bind(("127.0.0.1", port))


def test_a_crashed_child_stops_the_whole_swarm(tmp_path) -> None:
    proc, eps, kids = _launch(tmp_path)
    victim = sorted(kids)[0]
    os.kill(victim, signal.SIGKILL)
    rc = proc.wait(timeout=30)
    assert rc != 0
    assert "exited" in proc.stderr.read().decode()
    assert not any(_alive(p) for p in kids)
