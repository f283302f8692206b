"""Same scenario + same seed = same flight: two lockstep runs of a pair of airships, sample by
sample (issue 5).

The ground-station steps happen as `airship-swarm run` does them (airship_swarm.run.start_flight):
the formation set while the ground station steps the clock (the modules only store it), then the mission upload, arming
and modes with the clock held at one sim time, so wall time cannot shift the start of the flight.
Each run's tracks come from its GCS-link .tlogs.

The SITL's obstacle sensor, which sees the other airships, takes the world of the tick before,
which comes with its tick (airship_swarm.world, swarm_io.OtherAirships). When it read whatever
position samples had arrived, it saw another airship one tick older or newer depending on timing
(OBSTACLE_DISTANCE differed between runs from t = 6 s, the tracks of this card by 1.1 cm in 1 run
of 6, of Fig. 7 from t = 10 s).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from airship_swarm.run import START_AT_S

PAIR = Path(__file__).parent / "data" / "pair_column.yaml"
FLY_TO_S = 45.0          # sim s: 40 s of flight (the lead gains speed at 0.05 m/s^2), the follower closing up

pytestmark = pytest.mark.slow


def _fly(flight, port_offset: int, module_clock=None) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    f = flight(PAIR, port_offset=port_offset, hold_at_s=0.0, module_clock=module_clock)
    try:
        f.upload_formations()
        f.run_until(START_AT_S)
        f.upload_mission()
        f.start()
        f.run_until(FLY_TO_S)
        assert module_clock is None or f.swarm.module_clock == module_clock
        if module_clock == "master":
            assert {"autopilot-1", "autopilot-2"} <= f.swarm.master.participants
        logs = f.logs()
        return {i: (lg.track.t_s.copy(), lg.track.p_ned_m.copy()) for i, lg in logs.items()}
    finally:
        f.close()


def _assert_same_tracks(a, b) -> None:
    for i in (1, 2):
        (ta, pa), (tb, pb) = a[i], b[i]
        common, ia, ib = np.intersect1d(ta, tb, return_indices=True)
        # The GCS-link stream may miss a sample in one log; the flight is what is compared.
        assert len(common) >= 0.95 * max(len(ta), len(tb)), (i, len(ta), len(tb), len(common))
        assert common[-1] >= FLY_TO_S - 1.0
        moved = np.linalg.norm(pa[ia][-1, :2] - pa[ia][0, :2])
        assert moved > 30.0, f"airship {i} moved only {moved:.1f} m: nothing was compared"
        diff = np.linalg.norm(pa[ia] - pb[ib], axis=1)
        first = np.flatnonzero(diff > 0.0)
        assert first.size == 0, (
            f"airship {i}: runs part at t = {common[first[0]]:.1f} s, "
            f"by up to {diff.max():.3f} m at t = {common[np.argmax(diff)]:.1f} s")


def test_two_runs_with_the_same_seed_fly_the_same_tracks(flight) -> None:
    _assert_same_tracks(_fly(flight, 0), _fly(flight, 0))


def test_the_flight_is_the_same_whichever_clock_the_modules_step_with(flight) -> None:
    """Modules stepped by their vehicles (the default faster than real time) and modules in the
    master's second phase (the default at real time) fly the same flight: the barrier is the
    same, and the vehicle-clocked module's tick times are the master's floats (--tick-s)."""
    _assert_same_tracks(_fly(flight, 0, "vehicle"), _fly(flight, 0, "master"))
