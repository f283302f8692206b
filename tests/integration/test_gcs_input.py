"""What `airship-gcs` reads: bad files, endpoint maps and flags give one clear line naming the
file/key/line/airship and the documented exit status (2 = bad input, 1 = refused or unreachable),
never a traceback; a scenario's mission is read as the launcher flies it. No swarm is needed
for these; the network cases run the real `airship-gcs` process."""

from __future__ import annotations

import contextlib
import io
import json
import subprocess
import sys
from pathlib import Path

import pytest

from airship_common.zenoh_config import free_tcp_port
from ground_station.cli import main

REPO = Path(__file__).resolve().parents[2]
GCS = Path(sys.executable).parent / "airship-gcs"
PAIR = REPO / "tests" / "scenarios" / "data" / "pair_column.yaml"


def gcs_process(*args: str, timeout: float = 30.0) -> subprocess.CompletedProcess:
    """`airship-gcs ARGS` as its own process."""
    return subprocess.run(
        [str(GCS), *args], capture_output=True, check=False, text=True, timeout=timeout, cwd=REPO
    )


def gcs(*args: str) -> subprocess.CompletedProcess:
    """The same entry point in this process (what `airship-gcs` runs), for the many file and flag
    cases that never reach the network: a process start per case would cost more than the test."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = main(list(args))
        except SystemExit as exc:  # argparse
            rc = exc.code
    return subprocess.CompletedProcess(list(args), rc, out.getvalue(), err.getvalue())


def _no_traceback(p: subprocess.CompletedProcess) -> None:
    assert "Traceback" not in p.stderr + p.stdout, p.stderr


def _endpoints(tmp_path: Path, router: str) -> Path:
    ep = tmp_path / "endpoints.json"
    ep.write_text(
        json.dumps(
            {
                "airships": [{"id": 1, "sysid": 1, "mavlink_url": "udpin:127.0.0.1:29901"}],
                "zenoh_router": router,
                "swarm_id": "gcs-errors",
            }
        )
    )
    return ep


def test_formation_file_breaking_a_rule_is_refused_before_anything_is_sent(tmp_path: Path) -> None:
    bad = tmp_path / "cycle.yaml"
    bad.write_text(
        "formations:\n"
        "  - name: ring\n"
        "    rows:\n"
        "      - {id: 1, leader: 0, l_d_m: 5.0, dgamma_d_deg: 0.0, dh_m: 40.0}\n"
        "      - {id: 2, leader: 3, l_d_m: 30.0, dgamma_d_deg: 45.0, dh_m: 0.0}\n"
        "      - {id: 3, leader: 4, l_d_m: 30.0, dgamma_d_deg: -45.0, dh_m: 0.0}\n"
        "      - {id: 4, leader: 2, l_d_m: 30.0, dgamma_d_deg: 0.0, dh_m: 5.0}\n"
    )
    # No router listens here: the file is refused before the bus is needed.
    router = f"tcp/127.0.0.1:{free_tcp_port()}"
    p = gcs(
        "--mavlink",
        "1=udpin:127.0.0.1:29901",
        "--mavlink",
        "2=udpin:127.0.0.1:29902",
        "--mavlink",
        "3=udpin:127.0.0.1:29903",
        "--mavlink",
        "4=udpin:127.0.0.1:29904",
        "--bus",
        router,
        "formations",
        str(bad),
    )
    _no_traceback(p)
    assert p.returncode == 2, p.stderr
    assert (
        f"{bad}: formations[0].rows[1].leader: formation 'ring': airship 2: leader chain 2 -> 3 -> 4 -> 2 "
        "never reaches the lead (rule: every leader chain ends at the lead (no cycles)) (line 5)"
    ) in p.stderr
    assert "nothing uploaded; every airship keeps its current formation set" in p.stderr
    # The swarm's airships are checked too: airship 4 has no row, and a row names no airship of it.
    p = gcs(
        "--mavlink",
        "1=udpin:127.0.0.1:29901",
        "--mavlink",
        "4=udpin:127.0.0.1:29904",
        "--bus",
        router,
        "formations",
        str(PAIR),
    )
    assert p.returncode == 2
    assert "formation 'column': no row for airship 4 (the swarm has airships 1, 4)" in p.stderr
    assert "formations[0].rows[1].id: formation 'column': airship 2 is not in the swarm" in p.stderr
    # With the check off the bus is needed, and an unreachable router is what it says.
    p = gcs_process(
        "--mavlink",
        "1=udpin:127.0.0.1:29901",
        "--bus",
        router,
        "--timeout",
        "1",
        "formations",
        str(bad),
        "--no-local-check",
    )
    _no_traceback(p)
    assert p.returncode == 1 and f"cannot reach the Zenoh router at {router}" in p.stderr, p.stderr


def test_bad_formation_files_name_file_key_and_line(tmp_path: Path) -> None:
    cases = {
        "syntax.yaml": ("formations: [\n", "line 2", "YAML syntax error"),
        "typo.yaml": ("formation:\n  - {name: a, rows: []}\n", "formation", "unknown key"),
        "rows.yaml": ("formations:\n  - name: a\n    rows: 3\n", "formations[0].rows", "line 3"),
        "initial.yaml": (
            (
                "formations:\n  - name: a\n    rows: [{id: 1, leader: 0, l_d_m: 1, dgamma_d_deg: 0, dh_m: 40}]\n"
                "initial_formation: b\n"
            ),
            "initial_formation",
            "unknown formation 'b'",
        ),
    }
    for name, (text, *wanted) in cases.items():
        f = tmp_path / name
        f.write_text(text)
        p = gcs("--mavlink", "1=udpin:127.0.0.1:29901", "formations", str(f))
        _no_traceback(p)
        assert p.returncode == 2, (name, p.stderr)
        assert str(f) in p.stderr and all(w in p.stderr for w in wanted), (name, p.stderr)
    p = gcs("formations", str(PAIR), "--initial", "wedge", "--mavlink", "1=udpin:127.0.0.1:29901")
    assert (
        p.returncode == 2
        and "--initial: unknown formation 'wedge'; known: column, oblique_right" in p.stderr
    )


def test_bad_mission_files_name_file_line_and_field(tmp_path: Path) -> None:
    wpl = tmp_path / "bad.txt"
    wpl.write_text(
        "QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t41.45\t-8.29\t240\t1\n"
        "1\t0\t0\t16\t0\t10\t0\t0\tnorth\t-8.29\t240\t1\n"
    )
    p = gcs("mission", str(wpl), "--airship", "1", "--mavlink", "1=udpin:127.0.0.1:29901")
    _no_traceback(p)
    assert p.returncode == 2
    assert f"{wpl}: field x/latitude: expected a number, got 'north' (line 3)" in p.stderr
    plan = tmp_path / "bad.plan"
    plan.write_text(
        json.dumps(
            {
                "fileType": "Plan",
                "mission": {
                    "version": 2,
                    "items": [{"type": "ComplexItem"}],
                    "plannedHomePosition": [41.45, -8.29, 240],
                },
            }
        )
    )
    p = gcs("mission", str(plan), "--airship", "1", "--mavlink", "1=udpin:127.0.0.1:29901")
    assert p.returncode == 2 and "mission.items[0].type: ComplexItem" in p.stderr, p.stderr


def test_bad_endpoints_and_flags(tmp_path: Path) -> None:
    ep = tmp_path / "ep.json"
    ep.write_text('{"airships": [{"id": 1}]}')
    p = gcs("--endpoints", str(ep), "status")
    _no_traceback(p)
    assert p.returncode == 2 and f"{ep}: airships[0].mavlink_url: missing" in p.stderr
    ep.write_text("{nope")
    p = gcs("status", "--endpoints", str(ep))
    assert p.returncode == 2 and f"{ep}: line 1, column 2: not JSON" in p.stderr
    p = gcs("rtl", "--mavlink", "two=udpin:127.0.0.1:1")
    assert p.returncode == 2 and "--mavlink 'two=udpin:127.0.0.1:1': expected ID=URL" in p.stderr
    p = gcs(
        "hold", "--endpoints", str(_endpoints(tmp_path, "tcp/127.0.0.1:7447")), "--airship", "7"
    )
    assert p.returncode == 2 and "--airship 7: no MAVLink URL known (airships: 1)" in p.stderr
    p = gcs("status", "--bus", "127.0.0.1:7447", "--mavlink", "1=udpin:127.0.0.1:29901")
    assert p.returncode == 2 and "--bus: bad Zenoh endpoint '127.0.0.1:7447'" in p.stderr
    p = gcs("start")
    assert p.returncode == 2 and "no airships known" in p.stderr
    creds = tmp_path / "users.txt"
    creds.write_text("swarm s3cret\n")
    p = gcs("status", "--bus", "tcp/127.0.0.1:7447", "--credentials", str(creds))
    assert p.returncode == 2 and f"--credentials: {creds}: line 1: expected 'user:password'" in p.stderr, p.stderr
    zconf = tmp_path / "zenoh.json5"
    zconf.write_text("{ transport: nope ")
    p = gcs("status", "--bus", "tcp/127.0.0.1:7447", "--zenoh-config", str(zconf))
    assert p.returncode == 2 and f"--zenoh-config: {zconf}: not a Zenoh config" in p.stderr, p.stderr


def test_the_endpoint_maps_of_several_hosts_are_merged(tmp_path: Path) -> None:
    from ground_station.endpoints import resolve

    def host_map(name: str, ships: dict[int, str], router: str, swarm: str = "s") -> Path:
        p = tmp_path / f"{name}.json"
        p.write_text(json.dumps({"airships": [{"id": i, "sysid": i, "mavlink_url": u} for i, u in ships.items()],
                                 "zenoh_router": router, "swarm_id": swarm, "host": name}))
        return p

    base = host_map("base", {1: "udpin:127.0.0.1:15001"}, "tcp/10.0.0.1:7447")
    field = host_map("field", {3: "udpin:10.0.0.1:15003", 2: "udpin:10.0.0.1:15002"}, "tcp/127.0.0.1:7448")
    ep = resolve([str(base), str(field)], None, None, ["2=udpin:10.0.0.9:15002"])
    assert ep.airships == {1: "udpin:127.0.0.1:15001", 2: "udpin:10.0.0.9:15002", 3: "udpin:10.0.0.1:15003"}
    assert ep.bus == ("tcp/10.0.0.1:7447",) and ep.swarm_id == "s"   # the first map's router
    twice = host_map("twice", {1: "udpin:127.0.0.1:15001"}, "tcp/127.0.0.1:7449")
    p = gcs("status", "--endpoints", str(base), "--endpoints", str(twice))
    assert p.returncode == 2 and f"{twice}: airship 1 is also in {base}" in p.stderr, p.stderr
    other = host_map("other", {4: "udpin:127.0.0.1:15004"}, "tcp/127.0.0.1:7449", swarm="t")
    p = gcs("status", "--endpoints", str(base), "--endpoints", str(other))
    assert p.returncode == 2 and f"{other}: swarm_id 't' differs from {base}'s 's'" in p.stderr, p.stderr


@pytest.mark.timeout(60)
def test_silent_airship_is_named_not_waited_for_forever(tmp_path: Path) -> None:
    # A router with nobody behind it, and an airship URL nobody sends to.
    from airship_common.zenoh_config import open_router

    router = f"tcp/127.0.0.1:{free_tcp_port()}"
    with open_router(router):
        p = gcs_process("--endpoints", str(_endpoints(tmp_path, router)), "rtl", "--timeout", "2")
    _no_traceback(p)
    assert p.returncode == 1
    assert "airship 1: no HEARTBEAT within 2 s on udpin:127.0.0.1:29901" in p.stderr, p.stderr


def test_scenario_mission_is_the_one_the_launcher_flies() -> None:
    from airship_swarm.scenario import load_scenario
    from ground_station.scenario_mission import read_scenario_mission

    for path in [PAIR, *sorted((REPO / "configs" / "scenarios").glob("*.yaml"))]:
        assert read_scenario_mission(path) == load_scenario(path).mission_plan(), path


def test_bad_scenario_mission_names_key_and_line(tmp_path: Path) -> None:
    text = PAIR.read_text().replace(
        "cruise_speed_mps: 2.5\n  items:\n",
        "cruise_speed_mps: 2.5\n  items:\n    - formation: wedge\n",
    )
    bad = tmp_path / "scenario.yaml"
    bad.write_text(text)
    line = text.splitlines().index("    - formation: wedge") + 1
    p = gcs("mission", str(bad), "--airship", "1", "--mavlink", "1=udpin:127.0.0.1:29901")
    _no_traceback(p)
    assert p.returncode == 2
    assert (
        f"{bad}: mission.items[0].formation: unknown formation 'wedge'; known: column, oblique_right "
        f"(line {line})"
    ) in p.stderr, p.stderr
