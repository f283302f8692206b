"""Formation modules as Zenoh peers: real sessions behind a real router on loopback.

A peer connected to the router is told of the other peers by the router's gossip and links to
them directly; its samples then reach them in one hop. Clients of the router still reach it
through the router. `wait_for_peers` is what a module uses before it joins the clock."""

from __future__ import annotations

import queue
import time

import pytest
import zenoh

from airship_common.zenoh_config import (
    client_config,
    free_tcp_port,
    open_router,
    peer_config,
    router_config,
    wait_for_peers,
)
from autopilot import cli as autopilot_cli


@pytest.fixture
def router_ep():
    for _ in range(5):
        ep = f"tcp/127.0.0.1:{free_tcp_port()}"
        try:
            with open_router(router_config(ep), store=False):
                yield ep
            return
        except zenoh.ZError:  # port taken between the probe and the listen
            continue
    pytest.fail("could not start a router")


def test_two_peers_behind_the_router_link_directly_and_a_client_still_hears_them(router_ep) -> None:
    with zenoh.open(peer_config(router_ep)) as a, zenoh.open(peer_config(router_ep)) as b, \
            zenoh.open(client_config(router_ep)) as c:
        wait_for_peers(a, 1, timeout_s=5.0)
        wait_for_peers(b, 1, timeout_s=5.0)
        assert str(a.zid()) in {str(z) for z in b.info.peers_zid()}
        assert [str(z) for z in c.info.peers_zid()] == []        # a client links to the router only
        got_b: queue.Queue[bytes] = queue.Queue()
        got_c: queue.Queue[bytes] = queue.Queue()
        sb = b.declare_subscriber("t/peers/sample", lambda s: got_b.put(s.payload.to_bytes()))
        sc = c.declare_subscriber("t/peers/sample", lambda s: got_c.put(s.payload.to_bytes()))
        pub = a.declare_publisher("t/peers/sample")
        deadline = time.monotonic() + 3.0
        while got_b.empty() or got_c.empty():            # declarations travel asynchronously
            pub.put(b"probe")
            time.sleep(0.05)
            assert time.monotonic() < deadline, "the peer's samples never arrived"
        pub.put(b"frame-1")
        assert _came(got_b, b"frame-1") and _came(got_c, b"frame-1")
        sb.undeclare()
        sc.undeclare()


def _came(q: "queue.Queue[bytes]", want: bytes, timeout_s: float = 3.0) -> bool:
    """Whether `want` arrives on q within timeout_s (what came before it is skipped)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            if q.get(timeout=0.1) == want:
                return True
        except queue.Empty:
            pass
    return False


def test_waiting_for_a_peer_that_never_comes_names_the_count(router_ep) -> None:
    with zenoh.open(peer_config(router_ep)) as a:
        with pytest.raises(TimeoutError, match="0 of 1 peers linked after 0.3 s"):
            wait_for_peers(a, 1, timeout_s=0.3)


def test_a_module_that_does_not_get_its_peers_exits_with_the_reason(router_ep, capsys) -> None:
    rc = autopilot_cli.main(["--id", "7", "--bus", router_ep, "--swarm", "t-peers", "--clock", "lockstep",
                             "--peers", "2", "--peers-wait-s", "0.3", "--port-offset", "9400"])
    assert rc == 1
    assert "airship-autopilot 7: Zenoh peer session: 0 of 2 peers linked" in capsys.readouterr().err


def test_a_negative_peer_count_is_refused() -> None:
    assert autopilot_cli.main(["--id", "7", "--peers", "-1"]) == 2
