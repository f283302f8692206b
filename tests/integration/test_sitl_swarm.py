"""Several airship-sitl processes: one GCS listener sees every airship of a swarm on one port
with distinct system ids, and two swarms side by side (--port-offset, the production port
scheme) do not see each other."""

from __future__ import annotations

import os
import time

os.environ.setdefault("MAVLINK20", "1")

import pytest
from pymavlink import mavutil

from airship_sitl.links.ports import default_ports

pytestmark = pytest.mark.slow


def sysids_heard(port: int, seconds: float) -> dict[int, int]:
    """Listen on 127.0.0.1:port; HEARTBEAT count per system id."""
    m = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190)
    seen: dict[int, int] = {}
    deadline = time.time() + seconds
    try:
        while time.time() < deadline:
            hb = m.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)
            if hb is not None:
                seen[hb.get_srcSystem()] = seen.get(hb.get_srcSystem(), 0) + 1
    finally:
        m.close()
    return seen


def test_one_gcs_listener_sees_every_airship(sitl_factory, port_block) -> None:
    gcs = port_block()[0]
    for s in [sitl_factory(i, gcs_port=gcs, speedup=1.0, wait=False) for i in (1, 2, 3)]:
        s.wait_ready()
    m = mavutil.mavlink_connection(f"udpin:127.0.0.1:{gcs}", source_system=255, source_component=190)
    try:
        seen: set[int] = set()
        deadline = time.time() + 10
        while time.time() < deadline and seen != {1, 2, 3}:
            hb = m.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)
            if hb is not None:
                seen.add(hb.get_srcSystem())
        assert seen == {1, 2, 3}
        # address one of them by system id through the same shared port
        m.mav.command_long_send(2, 1, 512, 0, 148, 0, 0, 0, 0, 0, 0)
        deadline = time.time() + 3
        ver = None
        while time.time() < deadline and ver is None:
            ver = m.recv_match(type="AUTOPILOT_VERSION", blocking=True, timeout=0.5)
        assert ver is not None and ver.get_srcSystem() == 2
        uids = {ver.uid}
        for sysid in (1, 3):
            m.mav.command_long_send(sysid, 1, 512, 0, 148, 0, 0, 0, 0, 0, 0)
            other = m.recv_match(type="AUTOPILOT_VERSION", blocking=True, timeout=3)
            assert other is not None
            uids.add(other.uid)
        assert len(uids) == 3                             # a unique uid per airship
    finally:
        m.close()


def test_two_swarms_side_by_side_with_port_offset(sitl_factory) -> None:
    # The production scheme shifted into this suite's port range: swarm A at K, swarm B at K + 2000.
    k_a = 20000 - 14550
    k_b = k_a + 2000
    for k in (k_a, k_b):
        for i in (1, 2):
            p = default_ports(i, k)
            assert 20000 <= min(p.all()) and max(p.all()) < 25000
    procs = []
    for k in (k_a, k_b):
        for i in (1, 2):
            procs.append(sitl_factory(i, "--port-offset", str(k), scheme=True, speedup=1.0, wait=False))
    for s in procs:
        s.wait_ready()
        assert s.ready["links"]["gcs"]["remote"] in (20000, 22000)
    a = sysids_heard(20000, 2.0)
    b = sysids_heard(22000, 2.0)
    assert set(a) == {1, 2} and set(b) == {1, 2}
