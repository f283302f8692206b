"""Cost of one WindField.wind_ned call (what the physics pays per step per airship).

Prints JSON: microseconds per call (best of several repeats, and the median) for calm air, the
mean shear, and the Dryden field at a layer height and between layers, plus the paper-mode
body disturbance. Usage: python benchmarks/bench_wind.py [--calls N] [--repeats R]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np

from airship_sitl.environment import (
    CalmAir,
    DrydenWind,
    PaperModeDisturbance,
    ShearWind,
    WindConfig,
    build_environment,
)


def _per_call_us(fn, calls: int, repeats: int) -> dict[str, float]:
    fn(0)
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for i in range(calls):
            fn(i)
        runs.append((time.perf_counter() - t0) / calls * 1e6)
    return {"best_us": round(min(runs), 3), "median_us": round(statistics.median(runs), 3)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=20000)
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()

    t0 = time.perf_counter()
    cfg = WindConfig(W20_mps=5.0, from_deg=30.0, turbulence="dryden", seed=1)
    dryden, _ = build_environment(cfg, 1, np.ones(6))
    build_s = time.perf_counter() - t0
    assert isinstance(dryden, DrydenWind)
    shear = dryden.shear
    calm = CalmAir()
    paper = PaperModeDisturbance(
        1, 1, np.array([60.0, 5.0, 60.0, 30.0, 113.0, 55.0]), ShearWind(5.0, 30.0, law="paper_eq14")
    )
    dt = 0.02
    p_layer = np.array([12.0, -3.0, -float(dryden.layer_h_m[7])])
    p_between = np.array([12.0, -3.0, -60.0])
    R = np.eye(3)
    v = np.array([2.0, 0.1, 0.0])

    out = {
        "n_modes_per_component_and_layer": cfg.n_modes,
        "build_environment_s": round(build_s, 3),
        "calm_air": _per_call_us(
            lambda i: calm.wind_ned(p_between, i * dt), args.calls, args.repeats
        ),
        "shear": _per_call_us(
            lambda i: shear.wind_ned(p_between, i * dt), args.calls, args.repeats
        ),
        "dryden_at_layer_height": _per_call_us(
            lambda i: dryden.wind_ned(p_layer, i * dt), args.calls, args.repeats
        ),
        "dryden_between_layers": _per_call_us(
            lambda i: dryden.wind_ned(p_between, i * dt), args.calls, args.repeats
        ),
        "paper_mode_tau_body": _per_call_us(
            lambda i: paper.tau_body(i * dt, R, v, p_between), args.calls, args.repeats
        ),
    }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
