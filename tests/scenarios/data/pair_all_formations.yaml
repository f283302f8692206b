# Two airships on the full SITL, in wind and Dryden turbulence, flying every basic formation of
# the paper in turn, with the leader turning between segments (issue 4's closed-loop card as a
# process-level flight). Each leg is 360 m at 2.5 m/s; the formation switches at each corner.
name: pair_all_formations
description: Column, oblique right/left, line right/left behind a turning leader, wind 1.5 m/s from 060 with Dryden turbulence.
seed: 7
origin: {lat_deg: 41.4525, lon_deg: -8.2910, alt_m: 200.0, agl_m: 0.0}
airships:
  - {id: 1, model: as800.yaml, start: {north_m: 0.0, east_m: 0.0, h_up_m: 40.0, yaw_deg: 0.0}}
  - {id: 2, model: as800.yaml, start: {north_m: -32.0, east_m: 0.0, h_up_m: 40.0, yaw_deg: 0.0}}
wind: {W20_mps: 1.5, from_deg: 60.0, turbulence: dryden}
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
  - name: oblique_left
    rows:
      - {id: 1, leader: 0, l_d_m: 5.0, dgamma_d_deg: 0.0, dh_m: 40.0}
      - {id: 2, leader: 1, l_d_m: 30.0, dgamma_d_deg: -45.0, dh_m: 0.0}
  - name: line_right
    rows:
      - {id: 1, leader: 0, l_d_m: 5.0, dgamma_d_deg: 0.0, dh_m: 40.0}
      - {id: 2, leader: 1, l_d_m: 30.0, dgamma_d_deg: 90.0, dh_m: 0.0}
  - name: line_left
    rows:
      - {id: 1, leader: 0, l_d_m: 5.0, dgamma_d_deg: 0.0, dh_m: 40.0}
      - {id: 2, leader: 1, l_d_m: 30.0, dgamma_d_deg: -90.0, dh_m: 0.0}
initial_formation: column
mission:
  acceptance_radius_m: 16.0
  cruise_speed_mps: 2.5
  items:
    - waypoint: {north_m: 360.0, east_m: 0.0, h_up_m: 40.0}
    - formation: oblique_right
    - waypoint: {north_m: 360.0, east_m: 360.0, h_up_m: 40.0}
    - formation: oblique_left
    - waypoint: {north_m: 720.0, east_m: 360.0, h_up_m: 40.0}
    - formation: line_right
    - waypoint: {north_m: 720.0, east_m: 720.0, h_up_m: 40.0}
    - formation: line_left
    - waypoint: {north_m: 1080.0, east_m: 720.0, h_up_m: 40.0}
success:
  distance_error_max_pct: 5.0
  bearing_error_max_deg: 5.0
  settle_time_s: 90.0
  min_separation_m: 15.0
  lead_target_radius_m: 10.0
  max_sim_duration_s: 900.0
  ignore_errors_final_approach_m: 110.0
simulation: {physics_dt_s: 0.02, formation_rate_hz: 10.0, default_speedup: 1.0}
# The paper's dynamics on the heading: this card is the regression test of that law. Course
# steering does not hold this wind (2.1 m/s from 060 at 40 m, 61 % of the airspeed ceiling):
# 9.6-18.8 deg of bearing over ground in column and obliques (docs/attractor_dynamics.md 4.3).
controller:
  params: {steer: heading}
