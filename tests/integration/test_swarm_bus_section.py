"""The scenario's bus section as the launcher applies it, with real Zenoh sessions on loopback:
its router listens where bus.router_listen says, connects to the routers of bus.router_connect
(the multi-host form, here two routers on one host), takes bus.config_file, and the formation
modules of a multi-host swarm stay clients of it."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest
import yaml
import zenoh

from airship_common.zenoh_config import UserPassword, client_config, free_tcp_port, open_router, router_config
from airship_swarm.launcher import Swarm, SwarmOptions
from airship_swarm.scenario import ScenarioError, load_scenario

FIG7 = Path(__file__).resolve().parents[2] / "configs" / "scenarios" / "paper_fig7.yaml"
PAIR = Path(__file__).resolve().parents[2] / "tests" / "scenarios" / "data" / "pair_column.yaml"


def _scenario(tmp_path: Path, bus: dict, base: Path = FIG7):
    d = yaml.safe_load(base.read_text())
    d["bus"] = bus
    p = tmp_path / "sc.yaml"
    p.write_text(yaml.safe_dump(d))
    return p


def _eventually(check, timeout_s: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if check():
            return True
        time.sleep(0.05)
    return False


def test_the_launcher_router_listens_and_connects_where_the_bus_section_says(tmp_path) -> None:
    here, other = free_tcp_port(), free_tcp_port()
    sc = load_scenario(_scenario(tmp_path, {"router_listen": [f"tcp/0.0.0.0:{here}"],
                                            "router_connect": [f"tcp/127.0.0.1:{other}"]}))
    sw = Swarm(sc, SwarmOptions(run_dir=tmp_path))
    assert sw.endpoint == f"tcp/127.0.0.1:{here}"       # this host's processes use loopback
    assert sw.endpoints()["zenoh_router_listen"] == [f"tcp/0.0.0.0:{here}"]
    assert not sc.formation_links_direct                  # peers would not reach the other host
    assert "--peers" not in sw._autopilot_argv(sc.airships[0])
    with open_router(router_config(f"tcp/127.0.0.1:{other}"), store=False) as remote, \
            open_router(sw._router_config(), store=False) as launcher_router:
        assert _eventually(lambda: len(remote.info.routers_zid()) == 1), "the routers never linked"
        assert str(remote.info.routers_zid()[0]) == str(launcher_router.zid())
        got: list[bytes] = []
        with zenoh.open(client_config(f"tcp/127.0.0.1:{other}")) as far, \
                zenoh.open(client_config(sw.endpoint)) as near:
            sub = far.declare_subscriber("t/bus/x", lambda s: got.append(s.payload.to_bytes()))
            assert _eventually(lambda: (near.put("t/bus/x", b"over two routers"), bool(got))[1])
            sub.undeclare()
        assert got[-1] == b"over two routers"


def test_a_config_file_is_merged_under_the_swarm_endpoints(tmp_path) -> None:
    here = free_tcp_port()
    cfg = tmp_path / "router.json5"
    cfg.write_text(json.dumps({"mode": "peer", "listen": {"endpoints": ["tcp/127.0.0.1:1"]},
                               "queries_default_timeout": 4321}))
    sc = load_scenario(_scenario(tmp_path, {"router_listen": [f"tcp/127.0.0.1:{here}"],
                                            "config_file": str(cfg)}))
    conf = Swarm(sc, SwarmOptions(run_dir=tmp_path))._router_config()
    assert json.loads(conf.get_json("queries_default_timeout")) == 4321     # the file's
    assert json.loads(conf.get_json("mode")) == "router"                    # the swarm's
    assert json.loads(conf.get_json("listen/endpoints")) == [f"tcp/127.0.0.1:{here}"]
    assert json.loads(conf.get_json("scouting/multicast/enabled")) is False


def test_a_config_file_that_is_not_zenoh_json5_names_the_file_and_the_key(tmp_path) -> None:
    cfg = tmp_path / "router.json5"
    cfg.write_text("{ this is not json5")
    sc = load_scenario(_scenario(tmp_path, {"config_file": str(cfg)}))
    with pytest.raises(ScenarioError) as e:
        Swarm(sc, SwarmOptions(run_dir=tmp_path))._router_config()
    assert str(cfg) in str(e.value) and "bus.config_file" in str(e.value)


def test_direct_formation_links_across_hosts_are_refused_naming_the_key(tmp_path) -> None:
    p = _scenario(tmp_path, {"router_connect": ["tcp/10.0.0.2:7447"], "formation_links": "direct"})
    with pytest.raises(ScenarioError) as e:
        load_scenario(p)
    assert str(p) in str(e.value) and "formation_links" in str(e.value)


@pytest.mark.slow
def test_a_started_swarm_runs_on_the_router_the_bus_section_describes(tmp_path) -> None:
    """The launcher's start(): every process reaches the router through the listen endpoint
    (every SITL joins the clock there; the modules step with their vehicles), and the router
    links to the other host's router."""
    here, other = free_tcp_port(), free_tcp_port()
    sc = load_scenario(_scenario(tmp_path, {"router_listen": [f"tcp/0.0.0.0:{here}"],
                                            "router_connect": [f"tcp/127.0.0.1:{other}"]}, PAIR))
    with open_router(router_config(f"tcp/127.0.0.1:{other}"), store=False) as remote:
        with Swarm(sc, SwarmOptions(run_dir=tmp_path / "run", port_offset=4300)) as sw:
            sw.start(hold_at_s=0.0)
            assert sw.master is not None and sw.master.participants == {"sitl-1", "sitl-2"}
            assert all(f"tcp/127.0.0.1:{here}" in c.argv for c in sw.children)
            assert not any("--peers" in c.argv for c in sw.children)   # clients across hosts
            zid = str(sw.bus.session.zid())
            assert _eventually(lambda: zid in {str(z) for z in remote.info.routers_zid()}), \
                "the launcher's router never linked to the other host's"


def test_a_router_started_before_the_one_it_connects_to_links_when_that_one_comes(tmp_path) -> None:
    """Hosts start in any order: the connecting router keeps trying (with a one-shot connect it
    never linked, zenoh 1.x)."""
    here, other = free_tcp_port(), free_tcp_port()
    sc = load_scenario(_scenario(tmp_path, {"router_listen": [f"tcp/127.0.0.1:{here}"],
                                            "router_connect": [f"tcp/127.0.0.1:{other}"]}))
    with open_router(Swarm(sc, SwarmOptions(run_dir=tmp_path))._router_config(), store=False) as first:
        time.sleep(1.0)   # the other host comes later
        with open_router(router_config(f"tcp/127.0.0.1:{other}"), store=False) as later:
            assert _eventually(lambda: str(first.zid()) in {str(z) for z in later.info.routers_zid()}, 10.0), \
                "the router that started first never linked"


def test_a_credentials_file_that_is_not_user_password_lines_names_the_key_and_line(tmp_path) -> None:
    creds = tmp_path / "users.txt"
    creds.write_text("swarm:s3cret\n\nno-colon-here\n")
    p = _scenario(tmp_path, {"credentials_file": str(creds)})
    with pytest.raises(ScenarioError) as e:
        load_scenario(p)
    assert "bus.credentials_file" in str(e.value) and f"{creds}: line 3: expected 'user:password'" in str(e.value)
    # Zenoh's dictionary has no comments: it refused a '#' line without a colon at open, and took
    # one with a colon as a login (user '# format'), so they are refused here.
    creds.write_text("# format: user:password\nswarm:s3cret\n")
    with pytest.raises(ScenarioError, match="line 1: no comments"):
        load_scenario(p)
    creds.write_text("\n\n")
    with pytest.raises(ScenarioError, match="no 'user:password' line"):
        load_scenario(p)


def test_credentials_from_the_users_shell_do_not_reach_a_swarm_without_them(tmp_path, monkeypatch) -> None:
    from airship_common.zenoh_config import CREDENTIALS_ENV

    creds = tmp_path / "users.txt"
    creds.write_text("ops:other\n")
    monkeypatch.setenv(CREDENTIALS_ENV, str(creds))    # exported for airship-gcs
    plain = Swarm(load_scenario(PAIR), SwarmOptions(run_dir=tmp_path))
    assert CREDENTIALS_ENV not in plain.child_env()      # its router has none: they would be refused
    with_creds = Swarm(load_scenario(_scenario(tmp_path, {"credentials_file": str(creds)}, PAIR)),
                       SwarmOptions(run_dir=tmp_path))
    assert with_creds.child_env()[CREDENTIALS_ENV] == str(creds.resolve())


@pytest.mark.slow
def test_with_a_credentials_file_the_swarm_flies_and_a_session_without_them_is_refused(tmp_path) -> None:
    """The router accepts only the file's users; the launcher's children (SITL clients, formation
    modules linked to each other as peers) present its first line and step the clock; the ground
    station gets in with --credentials and is refused without."""
    import subprocess
    import sys

    creds = tmp_path / "users.txt"
    creds.write_text("swarm:s3cret\nops:other\n")
    here = free_tcp_port()
    sc = load_scenario(_scenario(tmp_path, {"router_listen": [f"tcp/127.0.0.1:{here}"],
                                            "credentials_file": str(creds)}, PAIR))
    assert sc.formation_links_direct                      # the modules' mesh authenticates too
    with Swarm(sc, SwarmOptions(run_dir=tmp_path / "run", port_offset=4300)) as sw:
        sw.start(hold_at_s=0.0)
        assert sw.run_until(1.0) >= 1.0                   # every process of the swarm got in
        with pytest.raises(zenoh.ZError):
            zenoh.open(client_config(sw.endpoint, connect_timeout_ms=1500))
        with zenoh.open(client_config(sw.endpoint, connect_timeout_ms=1500,
                                      auth=UserPassword(user="ops", password="other"))):
            pass
        sw.run_free()
        gcs = [str(Path(sys.executable).parent / "airship-gcs"), "--bus", sw.endpoint, "--timeout", "3",
               "formations", str(PAIR)]
        ok = subprocess.run([*gcs[:1], "--credentials", str(creds), *gcs[1:]], capture_output=True, text=True,
                            timeout=60)
        assert ok.returncode == 0 and "accepted by every airship" in ok.stdout, ok.stdout + ok.stderr
        refused = subprocess.run(gcs, capture_output=True, text=True, timeout=60)
        assert refused.returncode == 1 and "cannot reach the Zenoh router" in refused.stderr, refused.stderr


@pytest.mark.slow
def test_over_tls_the_ground_station_needs_the_ca_and_the_children_stay_on_loopback(tmp_path) -> None:
    """A router listening only on tls/ (bus.router_listen, TLS settings in bus.config_file):
    the launcher's own processes reach it over plain TCP on loopback, a ground station over TLS
    with the CA (airship-gcs --zenoh-config) and not without it."""
    import subprocess
    import sys

    import trustme

    ca = trustme.CA()
    cert = ca.issue_cert("localhost", "127.0.0.1")
    ca.cert_pem.write_to_path(str(tmp_path / "ca.pem"))
    cert.private_key_pem.write_to_path(str(tmp_path / "key.pem"))
    cert.cert_chain_pems[0].write_to_path(str(tmp_path / "cert.pem"))
    (tmp_path / "router.json5").write_text(json.dumps({"transport": {"link": {"tls": {
        "root_ca_certificate": str(tmp_path / "ca.pem"), "listen_private_key": str(tmp_path / "key.pem"),
        "listen_certificate": str(tmp_path / "cert.pem")}}}}))
    (tmp_path / "client.json5").write_text(json.dumps(
        {"transport": {"link": {"tls": {"root_ca_certificate": str(tmp_path / "ca.pem")}}}}))
    tls = f"tls/localhost:{free_tcp_port()}"
    sc = load_scenario(_scenario(tmp_path, {"router_listen": [tls], "config_file": str(tmp_path / "router.json5")},
                                 PAIR))
    with Swarm(sc, SwarmOptions(run_dir=tmp_path / "run", port_offset=4300)) as sw:
        assert sw.endpoint.startswith("tcp/127.0.0.1:") and sw.endpoints()["zenoh_router_listen"] == [tls]
        sw.start(hold_at_s=0.0)
        assert sw.run_until(1.0) >= 1.0                   # every process got in over loopback TCP
        other_host = router_config(f"tcp/127.0.0.1:{free_tcp_port()}", connect_routers=[tls])
        other_host.insert_json5("transport/link/tls/root_ca_certificate", json.dumps(str(tmp_path / "ca.pem")))
        with open_router(other_host, store=False) as remote:   # another host's router, over TLS
            zid = str(sw.bus.session.zid())
            assert _eventually(lambda: zid in {str(z) for z in remote.info.routers_zid()}, 10.0)
        sw.run_free()
        gcs = [str(Path(sys.executable).parent / "airship-gcs"), "--bus", tls, "--timeout", "3",
               "formations", str(PAIR)]
        ok = subprocess.run([*gcs[:1], "--zenoh-config", str(tmp_path / "client.json5"), *gcs[1:]],
                            capture_output=True, text=True, timeout=60)
        assert ok.returncode == 0 and "accepted by every airship" in ok.stdout, ok.stdout + ok.stderr
        refused = subprocess.run(gcs, capture_output=True, text=True, timeout=60)
        assert refused.returncode == 1 and "cannot reach the Zenoh router" in refused.stderr, refused.stderr
