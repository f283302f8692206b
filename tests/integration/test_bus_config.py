"""BusConfig validation and the zenoh.Config it produces (no network)."""

from __future__ import annotations

import json

import pytest
from pydantic import ValidationError

from airship_common.bus import check_swarm_id, formation_set_key, mavlink_key, presence_key
from airship_common.zenoh_config import BusConfig, UserPassword, client_config, router_config


def _get(conf, key):
    return json.loads(conf.get_json(key))


def test_unknown_key_is_rejected_naming_it():
    with pytest.raises(ValidationError, match="listen_endpoints"):
        BusConfig.model_validate({"listen_endpoints": ["tcp/127.0.0.1:7447"]})


def test_bad_endpoint_is_rejected_naming_field_and_value():
    with pytest.raises(ValidationError) as err:
        BusConfig(routers=["10.0.0.2:7447"])
    text = str(err.value)
    assert "routers" in text and "10.0.0.2:7447" in text


def test_credentials_file_needs_auth(tmp_path):
    f = tmp_path / "users.txt"
    f.write_text("a:b\n")
    with pytest.raises(ValidationError, match="needs auth"):
        BusConfig(credentials_file=f)


def test_clients_connect_to_loopback_of_a_wildcard_listen():
    cfg = BusConfig(listen=["tcp/0.0.0.0:7447", "tcp/127.0.0.1:7448"])
    assert cfg.client_endpoints() == ["tcp/127.0.0.1:7447", "tcp/127.0.0.1:7448"]
    assert BusConfig(connect=["tcp/10.1.1.1:7447"]).client_endpoints() == ["tcp/10.1.1.1:7447"]


def test_router_and_client_configs_have_multicast_off_and_the_lease():
    r = router_config("tcp/127.0.0.1:25001", connect_routers=["tcp/127.0.0.1:25002"],
                      lease_ms=1500, auth=UserPassword(user="u", password="p"))
    assert _get(r, "mode") == "router"
    assert _get(r, "scouting/multicast/enabled") is False
    assert _get(r, "listen/endpoints") == ["tcp/127.0.0.1:25001"]
    assert _get(r, "connect/endpoints") == ["tcp/127.0.0.1:25002"]
    assert _get(r, "transport/link/tx/lease") == 1500
    assert _get(r, "transport/auth/usrpwd/user") == "u"
    c = client_config(["tcp/127.0.0.1:25001"], connect_timeout_ms=-1)
    assert _get(c, "mode") == "client"
    assert _get(c, "scouting/multicast/enabled") is False
    assert _get(c, "listen/endpoints") == []
    assert _get(c, "connect/timeout_ms") == -1
    with pytest.raises(ValueError, match="needs at least one"):
        client_config([])


def test_key_space():
    assert mavlink_key("fig7", 3) == "airswarm/fig7/airship/3/mavlink"
    assert formation_set_key("fig7") == "airswarm/fig7/formation/set"
    assert presence_key("fig7", "*") == "airswarm/fig7/presence/*"
    for bad in ("a/b", "", "a*", "x y"):
        with pytest.raises(ValueError):
            check_swarm_id(bad)
    with pytest.raises(ValueError):
        mavlink_key("fig7", 0)
    with pytest.raises(ValueError):
        mavlink_key("fig7", 256)


def test_a_peer_config_listens_on_loopback_connects_to_the_router_and_gossips():
    from airship_common.zenoh_config import peer_config
    p = peer_config(["tcp/127.0.0.1:25001"], lease_ms=1500)
    assert _get(p, "mode") == "peer"
    assert _get(p, "listen/endpoints") == ["tcp/127.0.0.1:0"]
    assert _get(p, "connect/endpoints") == ["tcp/127.0.0.1:25001"]
    assert _get(p, "scouting/multicast/enabled") is False
    assert _get(p, "scouting/gossip/enabled") is True
    assert _get(p, "transport/link/tx/lease") == 1500
    with pytest.raises(ValueError, match="bad Zenoh endpoint"):
        peer_config(["tcp/127.0.0.1:25001"], listen="127.0.0.1:0")
    with pytest.raises(ValueError, match="needs at least one"):
        peer_config([])
