"""Cost of the airship physics: one RK4 step, one closed-loop step, one simulated second.

Prints JSON. Target (issue 2): at most 50 us a physics step on the 2-core reference machine, so
that 50 airships can run at 50 Hz in real time with room left for MAVLink.

    .venv/bin/python benchmarks/bench_physics.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import time
from pathlib import Path

import numpy as np

from airship_sitl.airship import Airship
from airship_sitl.control.references import HeadingSpeedAltitude
from airship_sitl.physics import dynamics as dyn
from airship_sitl.physics.params import load_airship_model

REPO = Path(__file__).resolve().parents[1]


def _best_of(fn, n: int, repeats: int) -> float:
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn(n)
        best = min(best, (time.perf_counter() - t0) / n)
    return best


def bench_model(path: Path, repeats: int, wind=None) -> dict:
    model = load_airship_model(path)
    args = (model.P, model.M_RB, model.M_A, model.Minv, model.D_L, model.strip_x_m, model.strip_Ddx_m2)
    x = np.zeros(dyn.NX)
    x[3] = 1.0
    x[7] = 2.0
    u = np.array([5.0, 4.0, 0.1, 0.5])
    vw = np.array([1.0, -2.0, 0.0])
    tau = np.zeros(6)
    dyn.rk4_step(x, u, vw, tau, 0.02, *args)

    def rk4(n):
        for _ in range(n):
            dyn.rk4_step(x, u, vw, tau, 0.02, *args)

    ship = Airship(model, p0_ned_m=(0.0, 0.0, -50.0), dt_s=0.02, wind=wind)
    ref = HeadingSpeedAltitude(psi_rad=0.5, u_mps=0.5 * model.cfg.control.limits.u_max_mps, h_up_m=55.0)
    ship.step(ref)

    def closed(n):
        for _ in range(n):
            ship.step(ref)

    t_rk4 = _best_of(rk4, 20000, repeats)
    t_closed = _best_of(closed, 5000, repeats)
    return {
        "model": model.cfg.name,
        "rk4_step_us": round(t_rk4 * 1e6, 2),
        "closed_loop_step_us": round(t_closed * 1e6, 2),
        "sim_second_at_50hz_ms": round(t_closed * 50 * 1e3, 3),
        "realtime_airships_at_50hz_one_core": int(1.0 / (t_closed * 50)),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=5)
    a = ap.parse_args()
    results = [bench_model(REPO / "configs/airships" / f, a.repeats) for f in ("as800.yaml", "indoor_blimp.yaml")]
    print(json.dumps({
        "benchmark": "physics",
        "python": platform.python_version(),
        "machine": platform.machine(),
        "target_physics_step_us": 50,
        "results": results,
    }, indent=2))


if __name__ == "__main__":
    main()
