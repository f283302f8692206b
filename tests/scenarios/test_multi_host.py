"""Flight card: a swarm spread over two hosts (scenario bus.hosts), flown on this machine the
way its hosts would fly it (issue 5, multi-host form).

Host "base" runs the lead and the clock, host "field" the follower; each has its own launcher
and Zenoh router, field's router connects to base's, and field's airship sends its MAVLink to
the ground station's address 127.0.0.2 (mavlink_to). Only the tlogs and MAVLink judge it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
import zenoh

from airship_common.zenoh_config import client_config, free_tcp_port
from airship_swarm.scenario import REPO_ROOT

PAIR = Path(__file__).parent / "data" / "pair_column.yaml"
PORT_OFFSET = 14000      # UDP 28550..30154: clear of the other cards
GCS_ADDR = "127.0.0.2"   # the ground station's machine, as field's airships see it

pytestmark = pytest.mark.slow


def split_pair(tmp_path: Path, credentials: str | None = None, track_m: float | None = None) -> Path:
    """pair_column with the lead on host base (clock) and the follower on host field; with
    credentials ('user:password' lines) the routers and every session authenticate."""
    d = yaml.safe_load(PAIR.read_text())
    base_port, field_port = free_tcp_port(), free_tcp_port()
    d["bus"] = {"hosts": [
        {"name": "base", "airships": [1], "clock": True,
         "router_listen": [f"tcp/127.0.0.1:{base_port}"]},
        {"name": "field", "airships": [2], "router_listen": [f"tcp/127.0.0.1:{field_port}"],
         "router_connect": [f"tcp/127.0.0.1:{base_port}"], "mavlink_to": GCS_ADDR},
    ]}
    if track_m is not None:    # a shorter flight: the lead's one waypoint track_m north
        d["mission"]["items"][0]["waypoint"]["north_m"] = track_m
    if credentials is not None:
        (tmp_path / "users.txt").write_text(credentials)
        d["bus"]["credentials_file"] = "users.txt"
    for a in d["airships"]:
        a["model"] = str(REPO_ROOT / "configs" / "airships" / a["model"])
    p = tmp_path / "pair_split.yaml"
    p.write_text(yaml.safe_dump(d, sort_keys=False))
    return p


def test_the_follower_on_another_host_holds_its_column_and_the_flight_is_the_one_host_flight(
        flight, tmp_path) -> None:
    f = flight(split_pair(tmp_path), hosts=True, port_offset=PORT_OFFSET, hold_at_s=0.0)
    base, field = f.swarms
    assert (base.part.name, field.part.name) == ("base", "field")
    assert base.master is not None and field.master is None, "one clock, on base"
    assert [c.name for c in field.children] == ["sitl-2", "autopilot-2"]
    # The client listens on 127.0.0.2 alone: its HEARTBEAT came because field sends there.
    c2 = f.client(2)
    assert c2.conn.port.getsockname()[0] == GCS_ADDR and c2.heartbeat.get_srcSystem() == 2

    split = f.fly_mission(120.0)
    assert abs(field.sim_time() - 120.0) < 0.2, "field follows base's clock"
    # Column behind the lead, l_d = 30 m: settled once the start offset (32 m) has closed.
    f.assert_formation_holds(2, window_s=(60.0, 120.0), distance_pct=5.0, bearing_deg=5.0, logs=split)

    one = flight(PAIR, port_offset=PORT_OFFSET + 2000, hold_at_s=0.0)
    whole = one.fly_mission(45.0)   # 40 s of flight: the lead gains speed at 0.05 m/s^2
    for i in (1, 2):
        (ta, pa), (tb, pb) = ((lg.track.t_s, lg.track.p_ned_m) for lg in (split[i], whole[i]))
        common, ia, ib = np.intersect1d(ta[ta <= 45.0], tb, return_indices=True)
        assert len(common) >= 0.95 * len(tb) and common[-1] >= 44.0, (i, len(common), len(tb))
        assert np.linalg.norm(pb[-1, :2] - pb[0, :2]) > 30.0, f"airship {i} hardly moved"
        diff = np.linalg.norm(pa[ia] - pb[ib], axis=1)
        assert diff.max() == 0.0, (f"airship {i}: the split flight parts from the one-host flight by "
                                   f"{diff.max():.3g} m at t = {common[np.argmax(diff)]:.1f} s")


def test_the_other_host_ends_when_the_clock_host_stops(flight, tmp_path) -> None:
    """With a credentials file: the routers authenticate to each other, every process to its
    router, and the clock still spans both hosts."""
    import time

    f = flight(split_pair(tmp_path, "swarm:s3cret\n"), hosts=True, port_offset=PORT_OFFSET, hold_at_s=0.0)
    base, field = f.swarms
    f.run_until(2.0)
    assert field.watcher.ticks_seen > 0
    with pytest.raises(zenoh.ZError):                    # field's router wants them too
        zenoh.open(client_config(field.endpoint, connect_timeout_ms=1500))
    assert not field.finished()
    base.stop()
    deadline = time.monotonic() + 10.0
    while not field.finished() and time.monotonic() < deadline:
        time.sleep(0.1)
    assert field.finished(), "field's processes did not leave when base's clock ended"
    assert not field.clock_vanished, "base said it ended the run"
    assert [c.proc.returncode for c in field.children] == [0, 0]
    field.check_children()   # processes that left with the clock are not a crash


def test_run_from_the_clock_host_reports_on_every_airship_as_a_one_host_run_does(tmp_path) -> None:
    """`airship-swarm run SCENARIO --host base` here, `airship-swarm launch SCENARIO --host
    field` as the other host: the report, built with the follower's .tlog brought over Zenoh
    from field's launcher, is the report of the same scenario flown on one host, figure for
    figure; field ends with the run. (pair_column flown to its end does not hold 5 % in column:
    the follower lags 2 m rms; the card compares, it does not judge the formation.)"""
    import json
    import subprocess
    import sys

    sc = split_pair(tmp_path, track_m=600.0)
    swarm_cli = [sys.executable, "-m", "airship_swarm.cli"]
    field = subprocess.Popen([*swarm_cli, "launch", str(sc), "--host", "field", "--port-offset", str(PORT_OFFSET),
                              "--run-dir", str(tmp_path / "field")],
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, cwd=REPO_ROOT)
    try:
        run = subprocess.run([*swarm_cli, "run", str(sc), "--host", "base", "--out", str(tmp_path / "out"),
                              "--port-offset", str(PORT_OFFSET), "--quiet"],
                             capture_output=True, text=True, timeout=240, cwd=REPO_ROOT)
        assert run.returncode in (0, 1) and "Traceback" not in run.stderr, run.stdout + run.stderr
        assert field.wait(timeout=30) == 0, field.stderr.read().decode()[-2000:]
        one = subprocess.run([*swarm_cli, "run", str(sc), "--out", str(tmp_path / "one"),
                              "--port-offset", str(PORT_OFFSET + 2000), "--quiet"],
                             capture_output=True, text=True, timeout=240, cwd=REPO_ROOT)
        assert one.returncode == run.returncode, one.stdout + one.stderr
        split_m, one_m = (json.loads((tmp_path / d / "metrics.json").read_text()) for d in ("out", "one"))
        # Same flight: the follower's errors over the segment are equal figure for figure; the
        # event times (from the tlogs' wall-clock stamps around them) agree to milliseconds.
        assert split_m["segments"][0]["followers"] == one_m["segments"][0]["followers"]
        assert split_m["segments"][0]["followers"][0]["follower_id"] == 2
        assert split_m["segments"][0]["followers"][0]["samples"] > 1000
        assert [(c["name"], c["passed"]) for c in split_m["criteria"]] == \
            [(c["name"], c["passed"]) for c in one_m["criteria"]]
        for a, b in zip(split_m["criteria"], one_m["criteria"]):
            assert a["measured"] == pytest.approx(b["measured"], rel=1e-3), a["name"]
        fetched = (tmp_path / "out" / "tlogs" / "airship-2.tlog").read_bytes()
        own = (tmp_path / "field" / "tlogs" / "airship-2.tlog").read_bytes()
        assert len(fetched) > 100_000 and own.startswith(fetched), (len(fetched), len(own))
        assert not (tmp_path / "out" / "logs" / "sitl-2.log").exists()    # airship 2 flew on field
    finally:
        if field.poll() is None:
            field.kill()
            field.wait()


def test_run_from_a_host_without_the_clock_is_refused_naming_the_clock_host(tmp_path) -> None:
    import subprocess
    import sys

    p = subprocess.run([sys.executable, "-m", "airship_swarm.cli", "run", str(split_pair(tmp_path)),
                        "--host", "field", "--out", str(tmp_path / "out")],
                       capture_output=True, text=True, timeout=60, cwd=REPO_ROOT)
    assert p.returncode == 2 and "the clock runs on host 'base'" in p.stderr, p.stderr
    seeded = subprocess.run([sys.executable, "-m", "airship_swarm.cli", "run", str(split_pair(tmp_path)),
                             "--host", "base", "--seed", "9", "--out", str(tmp_path / "out")],
                            capture_output=True, text=True, timeout=60, cwd=REPO_ROOT)
    assert seeded.returncode == 2 and "take the scenario's seed (3)" in seeded.stderr, seeded.stderr


def test_across_hosts_the_modules_step_with_their_vehicles(tmp_path) -> None:
    """Each host's launcher decides its modules' clock alone, so across hosts it is always the
    vehicle: the clock's host then waits for every module of the scenario to be present, and
    'master' (which needs them all in one launcher's master) is refused naming the host."""
    from airship_swarm.launcher import Swarm, SwarmOptions
    from airship_swarm.scenario import load_scenario

    sc = load_scenario(split_pair(tmp_path))
    for host in ("base", "field"):
        sw = Swarm(sc, SwarmOptions(run_dir=tmp_path / host, speedup=1.0, host=host))
        assert sw.module_clock == "vehicle"
    with pytest.raises(ValueError, match="host field: module clock 'master' needs the whole swarm"):
        Swarm(sc, SwarmOptions(run_dir=tmp_path / "x", host="field", module_clock="master"))
