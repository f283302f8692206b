"""`airship-swarm launch`: endpoints for real clients, a clean stop, no orphans, ports freed."""

from __future__ import annotations

import contextlib
import io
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


def _split_launches(tmp_path: Path):
    """Start `launch --host field` (first: its airship waits for the clock) and `launch --host
    base` of pair_column split over two hosts; returns (scenario, field, base, their endpoint
    maps, field's children)."""
    import yaml

    from airship_common.zenoh_config import free_tcp_port

    d = yaml.safe_load(PAIR.read_text())
    base_port, field_port = free_tcp_port(), free_tcp_port()
    d["bus"] = {"hosts": [
        {"name": "base", "airships": [1], "router_listen": [f"tcp/127.0.0.1:{base_port}"]},
        {"name": "field", "airships": [2], "router_listen": [f"tcp/127.0.0.1:{field_port}"],
         "router_connect": [f"tcp/127.0.0.1:{base_port}"]}]}
    for a in d["airships"]:
        a["model"] = str(REPO / "configs" / "airships" / a["model"])
    sc = tmp_path / "split.yaml"
    sc.write_text(yaml.safe_dump(d, sort_keys=False))

    def launch(host: str) -> tuple[subprocess.Popen, Path]:
        eps = tmp_path / f"{host}.json"
        proc = subprocess.Popen(
            [sys.executable, "-m", "airship_swarm.cli", "launch", str(sc), "--host", host, "--speedup", "5",
             "--endpoints", str(eps), "--port-offset", str(OFFSET), "--run-dir", str(tmp_path / host)],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=REPO)
        return proc, eps

    def wait_up(proc: subprocess.Popen, eps: Path, deadline: float) -> None:
        while not eps.exists():
            assert proc.poll() is None, proc.stderr.read().decode()[-2000:]
            assert time.time() < deadline, f"{eps.stem} never came up"
            time.sleep(0.2)

    deadline = time.time() + 60
    field, field_eps = launch("field")
    wait_up(field, field_eps, deadline)
    field_kids = _children(field.pid)
    base, base_eps = launch("base")
    wait_up(base, base_eps, deadline)
    return sc, field, base, base_eps, field_eps, field_kids


def _kill(*procs: subprocess.Popen) -> None:
    for p in procs:
        if p.poll() is None:
            p.kill()
            p.wait()


def test_a_swarm_over_two_hosts_is_two_launches_under_one_clock(tmp_path) -> None:
    """`launch --host` on each host (here both on this machine): the field host first, its
    airship waits for the clock; the ground station sees the whole swarm through both endpoint
    maps; when the clock's host stops, the other ends by itself (exit 0), leaving no process."""
    from ground_station.cli import main as gcs_main

    sc, field, base, base_eps, field_eps, field_kids = _split_launches(tmp_path)
    try:
        refused = subprocess.run([sys.executable, "-m", "airship_swarm.cli", "launch", str(sc)],
                                 capture_output=True, text=True, cwd=REPO, timeout=60)
        assert refused.returncode == 2 and "give --host NAME" in refused.stderr and "base, field" in refused.stderr
        assert len(field_kids) == 2
        assert json.loads(field_eps.read_text())["clock_host"] == "base"
        out = io.StringIO()
        with contextlib.redirect_stdout(out):
            rc = gcs_main(["--endpoints", str(base_eps), "--endpoints", str(field_eps), "formations", str(sc)])
        assert rc == 0 and "accepted by every airship" in out.getvalue(), out.getvalue()
        base.send_signal(signal.SIGINT)
        assert base.wait(timeout=30) == 0
        assert field.wait(timeout=30) == 0, field.stderr.read().decode()[-2000:]
        assert "host 'base' ended the run" in field.stderr.read().decode()
        assert not any(_alive(p) for p in field_kids)
    finally:
        _kill(field, base)


def test_the_other_host_exits_1_when_the_clock_host_is_killed(tmp_path) -> None:
    _sc, field, base, _be, _fe, field_kids = _split_launches(tmp_path)
    try:
        base.kill()                     # SIGKILL: no stop is said; its children die with it
        base.wait()
        assert field.wait(timeout=30) == 1
        assert "the clock of host 'base' vanished" in field.stderr.read().decode()
        assert not any(_alive(p) for p in field_kids)
    finally:
        _kill(field, base)


def test_a_crash_on_the_clock_host_ends_the_other_host_with_1(tmp_path) -> None:
    """base's launcher stops on its child's death without saying stop: field does not take a
    failed run for a finished one."""
    _sc, field, base, _be, _fe, field_kids = _split_launches(tmp_path)
    try:
        victim = next(p for p in _children(base.pid) if "airship_sitl" in Path(f"/proc/{p}/cmdline").read_text())
        os.kill(victim, signal.SIGKILL)
        assert base.wait(timeout=30) == 1
        assert field.wait(timeout=30) == 1
        assert "the clock of host 'base' vanished" in field.stderr.read().decode()
        assert not any(_alive(p) for p in field_kids)
    finally:
        _kill(field, base)
