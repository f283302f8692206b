# Three airships line abreast on a zig-zag (turns of 60-120 deg) over turbulence seeds and wind:
# 3 seeds, from 8 directions at 0.7 m/s at formation altitude, plus calm (27 runs).
# airship-swarm sweep configs/sweeps/line_zigzag.yaml (docs/sweep.md).
scenario: ../scenarios/line_zigzag.yaml
seeds: [1, 2, 3]
wind:
  speeds_mps: [0.7]
  from_deg: [0, 45, 90, 135, 180, 225, 270, 315]
run_timeout_s: 1500
