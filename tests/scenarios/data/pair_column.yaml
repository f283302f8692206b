# Two airships in column behind each other on a straight northbound track: the smallest swarm
# the scenario tests fly (leader loss, formation uploads). Numbers as in paper_fig7.yaml [E].
name: pair_column
description: Two AS800-class airships, column, 1.5 km north.
seed: 3
origin: {lat_deg: 41.4525, lon_deg: -8.2910, alt_m: 200.0, agl_m: 0.0}
airships:
  - {id: 1, model: as800.yaml, start: {north_m: 0.0, east_m: 0.0, h_up_m: 40.0, yaw_deg: 0.0}}
  - {id: 2, model: as800.yaml, start: {north_m: -32.0, east_m: 0.0, h_up_m: 40.0, yaw_deg: 0.0}}
wind: {W20_mps: 0.0}
obstacles: []
formations:
  - name: column
    rows:
      - {id: 1, leader: 0, l_d_m: 5.0, dgamma_d_deg: 0.0, dh_m: 40.0}
      - {id: 2, leader: 1, l_d_m: 30.0, dgamma_d_deg: 0.0, dh_m: 0.0}
  - name: oblique_right
    rows:
      - {id: 1, leader: 0, l_d_m: 5.0, dgamma_d_deg: 0.0, dh_m: 40.0}
      - {id: 2, leader: 1, l_d_m: 30.0, dgamma_d_deg: 45.0, dh_m: 0.0}
initial_formation: column
mission:
  acceptance_radius_m: 10.0
  cruise_speed_mps: 2.5
  items:
    - waypoint: {north_m: 1500.0, east_m: 0.0, h_up_m: 40.0}
success:
  distance_error_max_pct: 5.0
  bearing_error_max_deg: 5.0
  settle_time_s: 80.0
  min_separation_m: 15.0
  lead_target_radius_m: 10.0
  max_sim_duration_s: 700.0
  ignore_errors_final_approach_m: 110.0  # as paper_fig7.yaml: a follower of a stopping leader has no
                                         # steady slot (the as800 brakes by drag alone)
simulation: {physics_dt_s: 0.02, formation_rate_hz: 10.0, default_speedup: 1.0}
