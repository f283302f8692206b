"""Flight card: the leader goes silent, the follower holds, then rejoins (issue 4).

Two airships in column (tests/scenarios/data/pair_column.yaml), lockstep at full speed. All
checks read the airships' GCS-link .tlogs.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

PAIR = Path(__file__).parent / "data" / "pair_column.yaml"

pytestmark = pytest.mark.slow


def _speed(log, t0, t1):
    tr = log.track
    w = (tr.t_s >= t0) & (tr.t_s <= t1)
    return np.hypot(tr.v_ned_mps[w, 0], tr.v_ned_mps[w, 1])


def test_follower_holds_when_its_leaders_module_dies_and_rejoins_when_it_returns(flight) -> None:
    f = flight(PAIR)
    f.upload_formations()
    f.upload_mission()
    f.start()
    f.run_until(90.0)
    t_kill = f.t_s
    f.kill("autopilot-1")                     # the leader's position stream stops with it
    f.run_until(t_kill + 120.0)   # drag alone stops an AS800 from 2.5 m/s in about 100 s
    logs = f.logs()
    texts = f.statustexts(2, logs)
    lost = [t for t, s in texts if "leader 1 lost: holding position" in s and t > t_kill]
    assert lost, texts
    t_lost = lost[0]
    assert t_kill < t_lost <= t_kill + 3.0 + 0.5          # the documented 3 s timeout (sim)
    # Holding: it stops on the heading it had (no turn toward the leader's stale position),
    # then stays where it came to rest.
    fol = logs[2].track
    psi_loss = fol.psi_at(np.array([t_lost]))[0]
    coast = (fol.t_s >= t_lost) & (fol.t_s <= t_lost + 20.0)
    assert np.max(np.abs(np.degrees(fol.psi_rad[coast] - psi_loss))) < 20.0
    sp = _speed(logs[2], t_lost, t_kill + 120.0)
    assert sp[-1] < 0.3
    rest = fol.t_s >= t_kill + 100.0
    spread = np.linalg.norm(fol.p_ned_m[rest, :2] - fol.p_ned_m[rest][0, :2], axis=1)
    assert np.max(spread) < 2.0 * f.scenario.mission.acceptance_radius_m
    # The leader flew on: it is now far ahead of the stale position the follower last saw.
    lead = logs[1].track
    assert lead.p_ned_at(np.array([t_kill + 60.0]))[0][0] - lead.p_ned_at(np.array([t_kill]))[0][0] > 60.0

    f.restart("autopilot-1")
    t_back = f.t_s
    f.run_until(t_back + 80.0)
    logs = f.logs()
    back = [t for t, s in f.statustexts(2, logs) if "leader 1 back: rejoining" in s]
    assert back and back[0] >= t_back
    assert np.max(_speed(logs[2], back[0] + 20.0, t_back + 80.0)) > 1.5   # it flies after its leader again


def test_follower_holds_when_its_leaders_vehicle_dies(flight) -> None:
    f = flight(PAIR)
    f.upload_formations()
    f.upload_mission()
    f.start()
    f.run_until(60.0)
    t_kill = f.t_s
    f.kill("sitl-1")
    f.run_until(t_kill + 60.0)
    logs = f.logs()
    lost = [t for t, s in f.statustexts(2, logs) if "leader 1 lost" in s and t > t_kill]
    assert lost and lost[0] <= t_kill + 3.5
    sp = _speed(logs[2], lost[0], t_kill + 60.0)
    assert sp[-1] < 0.5 * sp[0]                  # braking, not chasing
