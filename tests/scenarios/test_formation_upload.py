"""Flight card: the ground station uploads formation sets; a bad one changes nothing (issues 4, 5)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from autopilot.formation_set import SCHEMA
from ground_station.formations import upload_formation_payload

PAIR = Path(__file__).parent / "data" / "pair_column.yaml"

pytestmark = pytest.mark.slow


def _payload(upload_id: str, rows) -> bytes:
    return json.dumps({"schema": SCHEMA, "upload_id": upload_id, "initial": 0,
                       "formations": [{"name": "broken", "rows": rows}]}).encode()


def test_invalid_formation_sets_are_refused_by_every_airship_and_change_nothing(flight) -> None:
    f = flight(PAIR)
    first = f.upload_formations()
    assert set(first.accepted) == {1, 2}
    f.upload_mission()
    f.start()
    f.run_until(60.0)
    f.swarm.run_free()
    bus = f.swarm.bus
    cycle = [{"id": 1, "leader": 0, "l_d_m": 5, "dgamma_d_deg": 0, "dh_m": 40},
             {"id": 2, "leader": 2, "l_d_m": 30, "dgamma_d_deg": 0, "dh_m": 0}]
    res = upload_formation_payload(bus, _payload("bad-cycle", cycle), "bad-cycle", [1, 2], timeout_s=20.0)
    assert set(res.rejected) == {1, 2} and not res.accepted
    assert all("airship 2" in why and "leader" in why for why in res.rejected.values()), res.rejected
    nan_row = [{"id": 1, "leader": 0, "l_d_m": 5, "dgamma_d_deg": 0, "dh_m": 40},
               {"id": 2, "leader": 1, "l_d_m": float("nan"), "dgamma_d_deg": 0, "dh_m": 0}]
    res = upload_formation_payload(bus, _payload("bad-nan", nan_row), "bad-nan",
                                   [1, 2], timeout_s=20.0)
    assert set(res.rejected) == {1, 2}
    assert all("l_d_m" in why for why in res.rejected.values()), res.rejected
    res = upload_formation_payload(bus, b"{not json", "", [1, 2], timeout_s=5.0)
    assert not res.accepted
    # Nothing changed: the follower still flies the column it had (tlog), and says why it refused.
    f.run_until(f.t_s + 60.0)
    logs = f.logs()
    texts = [s for _, s in f.statustexts(2, logs)]
    assert any(s.startswith("formation set rejected") for s in texts), texts
    e = f.errors(2, "column", logs)
    late = e.t_s > f.t_s - 30.0
    assert np.all(np.abs(e.bearing_deg[late]) < 30.0)      # behind its leader, not orbiting a new slot
    assert np.all(e.distance_m[late] < 30.0)
