"""Flight card: `airship-gcs` as a separate process against a real swarm (issue 5).

The `flight` fixture launches tests/scenarios/data/pair_column.yaml in lockstep; the test writes
the swarm's endpoint map and runs `airship-gcs --endpoints FILE ...` as a subprocess, the way a
user on another machine would (MAVLink + Zenoh only). What the ground station claims is checked
against what the airships say themselves: their formation modules' status on Zenoh, their
GCS-link .tlogs, and the mission and HEARTBEAT read back with plain pymavlink.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil

from autopilot.transport import status_key
from ground_station.mission_files import MissionItem, read_mission, read_wpl, write_wpl

REPO = Path(__file__).resolve().parents[2]
PAIR = Path(__file__).parent / "data" / "pair_column.yaml"
GCS = Path(sys.executable).parent / "airship-gcs"
PORT_OFFSET = 26000  # UDP 40550..42154: clear of the integration suite's 20000-24999

pytestmark = pytest.mark.slow


def gcs(endpoints: Path | None, *args: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    where = ["--endpoints", str(endpoints)] if endpoints is not None else []
    p = subprocess.run(
        [str(GCS), *where, *args],
        capture_output=True,
        check=False,
        text=True,
        timeout=timeout,
        cwd=REPO,
    )
    assert "Traceback" not in p.stderr, p.stderr
    return p


def launch(flight, tmp_path: Path):
    f = flight(PAIR, port_offset=PORT_OFFSET)
    ep = tmp_path / "endpoints.json"
    ep.write_text(json.dumps(f.swarm.endpoints()))
    return f, ep


def module_status(f, wall_s: float) -> dict[int, list[dict]]:
    """Every status message each formation module publishes on Zenoh during wall_s."""
    got: dict[int, list[dict]] = {}
    lock = threading.Lock()

    def on(sample) -> None:
        st = json.loads(sample.payload.to_bytes())
        with lock:
            got.setdefault(int(st["id"]), []).append(st)

    sub = f.swarm.bus.session.declare_subscriber(status_key(f.swarm.bus.swarm_id, "*"), on)
    try:
        time.sleep(wall_s)
    finally:
        sub.undeclare()
    return got


def download_mission(url: str, sysid: int, timeout_s: float = 10.0) -> list[MissionItem]:
    """The vehicle's mission, read back with the MAVLink mission protocol (plain pymavlink)."""
    m = mavutil.mavlink_connection(url, source_system=250, source_component=191, dialect="common")
    try:
        deadline = time.monotonic() + timeout_s

        def recv(mtype: str, **match):
            while time.monotonic() < deadline:
                msg = m.recv_match(type=mtype, blocking=True, timeout=0.5)
                if (
                    msg is not None
                    and msg.get_srcSystem() == sysid
                    and all(getattr(msg, k) == v for k, v in match.items())
                ):
                    return msg
            raise AssertionError(f"no {mtype} {match} from airship {sysid}")

        m.recv_match(blocking=True, timeout=timeout_s)  # udpin: learn the vehicle's address
        m.mav.mission_request_list_send(sysid, 1, 0)
        count = recv("MISSION_COUNT").count
        items = []
        for seq in range(count):
            m.mav.mission_request_int_send(sysid, 1, seq, 0)
            items.append(MissionItem.from_mavlink(recv("MISSION_ITEM_INT", seq=seq)))
        m.mav.mission_ack_send(sysid, 1, 0, 0)
        return items
    finally:
        m.close()


def as_sent(items) -> list[MissionItem]:
    """Items as MISSION_ITEM_INT carries them: params and z are float32 on the wire."""
    keys = ("param1", "param2", "param3", "param4", "z")
    return [
        it.model_copy(update={k: float(np.float32(getattr(it, k))) for k in keys}) for it in items
    ]


def heartbeat(url: str, sysid: int, timeout_s: float = 5.0):
    m = mavutil.mavlink_connection(url, source_system=250, source_component=191, dialect="common")
    try:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            msg = m.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)
            if msg is not None and msg.get_srcSystem() == sysid and msg.get_srcComponent() == 1:
                return msg
        raise AssertionError(f"no HEARTBEAT from airship {sysid}")
    finally:
        m.close()


def test_formation_uploads_accepted_and_invalid_sets_rejected_without_change(
    flight, tmp_path: Path
) -> None:
    f, ep = launch(flight, tmp_path)
    # Zenoh only (no endpoint map, no MAVLink): the swarm is whoever is present on the bus.
    bus = ["--bus", f.swarm.endpoint, "--swarm", f.swarm.opts.swarm_id]
    p = gcs(None, *bus, "formations", str(PAIR), "--initial", "oblique_right")
    assert p.returncode == 0, p.stderr
    assert "airship 1: accepted" in p.stdout and "airship 2: accepted" in p.stdout

    missing = tmp_path / "missing_leader.yaml"
    missing.write_text(
        "formations:\n"
        "  - name: broken\n"
        "    rows:\n"
        "      - {id: 1, leader: 0, l_d_m: 5.0, dgamma_d_deg: 0.0, dh_m: 40.0}\n"
        "      - {id: 2, leader: 5, l_d_m: 30.0, dgamma_d_deg: 0.0, dh_m: 0.0}\n"
    )
    # Checked on the ground: refused naming file, row, rule and line; nothing is sent.
    p = gcs(ep, "formations", str(missing))
    assert p.returncode == 2
    assert (
        f"{missing}: formations[0].rows[1].leader: formation 'broken': airship 2: leader 5 has no row "
        "(rule: every leader is an airship of the formation) (line 5)"
    ) in p.stderr, p.stderr
    # Sent as written: every airship judges it, names row and rule, and refuses it.
    p = gcs(ep, "formations", str(missing), "--no-local-check")
    assert p.returncode == 1
    for i in (1, 2):
        assert (
            f"airship {i}: rejected: formation 'broken': formation row of airship 2: leader 5 has no row "
            "(rule: every leader is an airship of the formation)"
        ) in p.stdout, p.stdout
    assert "keeps its previous formation set" in p.stderr
    cycle = tmp_path / "cycle.yaml"
    cycle.write_text(
        "formations:\n"
        "  - name: ring\n"
        "    rows:\n"
        "      - {id: 1, leader: 0, l_d_m: 5.0, dgamma_d_deg: 0.0, dh_m: 40.0}\n"
        "      - {id: 2, leader: 3, l_d_m: 30.0, dgamma_d_deg: 0.0, dh_m: 0.0}\n"
        "      - {id: 3, leader: 2, l_d_m: 30.0, dgamma_d_deg: 0.0, dh_m: 0.0}\n"
    )
    p = gcs(ep, "formations", str(cycle), "--no-local-check")
    assert p.returncode == 1
    assert all(f"airship {i}: rejected: formation 'ring':" in p.stdout for i in (1, 2)), p.stdout
    assert p.stdout.count("rule: every leader chain ends at the lead (no cycles)") == 2, p.stdout

    # An airship of the map that never answers (nobody flies airship 3) fails the upload too.
    p = gcs(
        ep,
        "--mavlink",
        "3=udpin:127.0.0.1:41003",
        "--timeout",
        "2",
        "formations",
        str(PAIR),
        "--initial",
        "oblique_right",
        "--no-local-check",
    )
    assert p.returncode == 1
    assert "airship 3: no answer within 2 s" in p.stdout and "airship 1: accepted" in p.stdout, (
        p.stdout
    )
    assert "not accepted by airship(s) 3" in p.stderr

    # The airships keep what they had: the modules still fly oblique_right, and say they refused.
    status = module_status(f, 2.5)
    for i in (1, 2):
        assert status.get(i), status
        assert {s["formation"] for s in status[i]} == {"oblique_right"}, status[i]
        assert status[i][-1]["sets_rejected"] == 2
    logs = f.logs()
    for i in (1, 2):
        texts = [s for _, s in f.statustexts(i, logs)]
        assert sum(s.startswith("formation set rejected") for s in texts) == 2, texts
    for where in ((ep,), (None, *bus)):  # with MAVLink, and Zenoh only
        p = gcs(*where, "status")
        assert p.returncode == 0, p.stderr
        rows = [ln for ln in p.stdout.splitlines() if re.match(r"^│ [12] ", ln)]
        assert len(rows) == 2 and all("oblique_right" in r for r in rows), p.stdout


def test_missions_round_trip_start_shows_progress_and_rtl_reaches_every_airship(
    flight, tmp_path: Path
) -> None:
    f, ep = launch(flight, tmp_path)
    urls = {a["id"]: a["mavlink_url"] for a in json.loads(ep.read_text())["airships"]}
    assert gcs(ep, "formations", str(PAIR)).returncode == 0
    # Start without a mission on the lead: refused before anything is armed.
    p = gcs(ep, "start")
    assert p.returncode == 1 and "the lead, airship 1, has no mission" in p.stderr, p.stderr
    assert not any(heartbeat(url, i).base_mode & 128 for i, url in urls.items())  # SAFETY_ARMED

    # .plan: uploaded to the lead (found from the formation set), read back item for item.
    plan = REPO / "configs" / "missions" / "paper_fig7.plan"
    p = gcs(ep, "mission", str(plan))
    assert p.returncode == 0, p.stderr
    assert "airship 1: mission of 8 item(s)" in p.stdout
    assert download_mission(urls[1], 1) == as_sent(read_mission(plan).items)

    # WPL 110 (a shorter mission, so the read-back tells the two uploads apart).
    fig7 = read_wpl(REPO / "configs" / "missions" / "paper_fig7.txt")
    wpl = tmp_path / "short.txt"
    write_wpl(wpl, fig7.model_copy(update={"items": fig7.items[:4]}))
    p = gcs(ep, "mission", str(wpl), "--airship", "1")
    assert p.returncode == 0, p.stderr
    short = as_sent(read_wpl(wpl).items)
    assert len(short) == 4 and download_mission(urls[1], 1) == short

    # A mission the vehicle refuses: the answer names the MAV_MISSION_RESULT, the old one stays.
    lines = wpl.read_text().splitlines()
    cols = lines[3].split("\t")
    assert cols[0] == "2" and cols[3] == "16"
    cols[2] = "1"  # a waypoint in MAV_FRAME_LOCAL_NED: nav items need global frames
    cols[8], cols[9] = "10.0", "0.0"
    lines[3] = "\t".join(cols)
    bad = tmp_path / "local_frame.txt"
    bad.write_text("\n".join(lines) + "\n")
    p = gcs(ep, "mission", str(bad), "--airship", "1")
    assert p.returncode == 1
    assert (
        "airship 1: mission refused: MAV_MISSION_UNSUPPORTED_FRAME (item 1: frame 1 unsupported"
        in p.stderr
    ), p.stderr
    assert f"; in {bad} that is line 4 (seq 2)" in p.stderr, p.stderr
    assert download_mission(urls[1], 1) == short

    # Start: arm all, the follower OFFBOARD, the lead flies the mission.
    assert gcs(ep, "mission", str(plan)).returncode == 0
    p = gcs(ep, "start")
    assert p.returncode == 0, p.stderr
    assert "airship 2: OFFBOARD" in p.stdout and "airship 1: MISSION, mission started" in p.stdout
    p = gcs(ep, "status")  # the clock runs free: this look comes well before the first waypoint
    assert p.returncode == 0, p.stderr
    progress = r"item (\d+)/8 (?:ACTIVE|COMPLETE), (\d+) of 8 done"
    first = re.search(progress, p.stdout)
    assert first and "ACTIVE" in first.group(0), p.stdout
    assert "━" in p.stdout  # the progress bar
    later = None
    step = 130.0  # the first waypoint is 250 m on, at 2.5 m/s from rest
    for _ in range(6):
        f.run_until(f.t_s + step)
        f.swarm.run_free()
        p = gcs(ep, "status")
        later = re.search(progress, p.stdout)
        assert later, p.stdout
        if int(later.group(2)) > int(first.group(2)):
            break
        step = 30.0
    assert int(later.group(2)) > int(first.group(2)), p.stdout
    lead = next(ln for ln in p.stdout.splitlines() if ln.startswith("│ 1 "))
    assert "MISSION" in lead and "yes" in lead

    # RTL for all: every vehicle's own HEARTBEAT shows RTL (PX4 custom_mode main 4, sub 5).
    # The clock is held from here: at full speed the few wall seconds of the commands below are
    # minutes of sim time, enough for the lead to get home and land (RTL's end) before the check.
    f.run_until(f.t_s)
    p = gcs(ep, "rtl")
    assert p.returncode == 0, p.stderr
    assert (
        "airship 1: RTL (was MISSION)" in p.stdout and "airship 2: RTL (was OFFBOARD)" in p.stdout
    )
    for i, url in urls.items():
        hb = heartbeat(url, i)
        assert ((hb.custom_mode >> 16) & 0xFF, (hb.custom_mode >> 24) & 0xFF) == (4, 5), hb
    p = gcs(ep, "hold", "--airship", "2")
    assert p.returncode == 0 and "airship 2: HOLD (was RTL)" in p.stdout, p.stdout + p.stderr
    hb = heartbeat(urls[2], 2)
    assert ((hb.custom_mode >> 16) & 0xFF, (hb.custom_mode >> 24) & 0xFF) == (4, 3)
    assert ((heartbeat(urls[1], 1).custom_mode >> 24) & 0xFF) == 5  # the lead stays in RTL
