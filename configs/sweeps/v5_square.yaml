# Five airships in a V round a 500 m square over turbulence seeds and wind: 3 seeds, from 8
# directions at 0.5 and 1.0 m/s at formation altitude, plus calm (51 runs).
# airship-swarm sweep configs/sweeps/v5_square.yaml (docs/sweep.md).
scenario: ../scenarios/v5_square.yaml
seeds: [1, 2, 3]
wind:
  speeds_mps: [0.5, 1.0]
  from_deg: [0, 45, 90, 135, 180, 225, 270, 315]
run_timeout_s: 1500
