# Three airships line abreast fly a zig-zag of 320 m legs with turns of 60 to 120 deg, left and
# right: the outer follower of a line is 30 m outside the lead's track in every turn.
#
# Where each number comes from: [E] an engineering choice for this simulator; [M] the airship
# model configs/airships/as800.yaml (AS800 class: hull 10.5 m, u_max 4 m/s, 6 deg/s).
# Angles: local NED, clockwise from north; dgamma_d_deg > 0 puts a follower on its leader's RIGHT.
name: line_zigzag
description: >-
  A line of three airships on a zig-zag with 60-120 deg turns: fly-by turns planned for the
  outer follower, legs held over ground, the lead holding its last point.
seed: 13                      # [E] any fixed seed; same seed, same flight

origin:                       # [E] University of Minho, Guimaraes
  lat_deg: 41.4525
  lon_deg: -8.2910
  alt_m: 200.0
  agl_m: 0.0

airships:                     # [M] AS800-class, each at its line slot
  - id: 1                     # the lead
    model: as800.yaml
    start: {north_m: 0.0, east_m: 0.0, h_up_m: 40.0, yaw_deg: 0.0}
  - id: 2                     # 30 m right of the lead
    model: as800.yaml
    start: {north_m: 0.0, east_m: 30.0, h_up_m: 40.0, yaw_deg: 0.0}
  - id: 3                     # 30 m left of the lead
    model: as800.yaml
    start: {north_m: 0.0, east_m: -30.0, h_up_m: 40.0, yaw_deg: 0.0}

wind:                         # [E] calm; the sweep (configs/sweeps/line_zigzag.yaml) flies it in wind
  W20_mps: 0.0
  turbulence: none

obstacles: []

formations:
  - name: line
    rows:
      - {id: 1, leader: 0, l_d_m: 5.0, dgamma_d_deg: 0.0, dh_m: 40.0}
      - {id: 2, leader: 1, l_d_m: 30.0, dgamma_d_deg: 90.0, dh_m: 0.0}    # right of A1
      - {id: 3, leader: 1, l_d_m: 30.0, dgamma_d_deg: -90.0, dh_m: 0.0}   # left of A1

# Legs of 320 m from north; the turns after each waypoint: +100, -120, +60, -110, +80 deg [E].
mission:
  acceptance_radius_m: 10.0
  cruise_speed_mps: 2.5
  items:
    - waypoint: {north_m: 320.0, east_m: 0.0, h_up_m: 40.0}
    - waypoint: {north_m: 264.4, east_m: 315.1, h_up_m: 40.0}
    - waypoint: {north_m: 565.1, east_m: 205.7, h_up_m: 40.0}
    - waypoint: {north_m: 810.3, east_m: 411.4, h_up_m: 40.0}
    - waypoint: {north_m: 919.7, east_m: 110.7, h_up_m: 40.0}
    - waypoint: {north_m: 1234.9, east_m: 166.2, h_up_m: 40.0}

success:
  distance_error_max_pct: 5.0     # [issue 15] on straight legs once settled
  bearing_error_max_deg: 5.0
  settle_time_s: 60.0             # [E] after the start
  min_separation_m: 15.0          # [E] 1.4 hull lengths [M]
  lead_target_radius_m: 10.0      # [E] stop distance 5 m plus 5 m
  max_sim_duration_s: 1300.0      # [E] 1920 m at 1.9-2.5 m/s, turns slowed for the line, and the hold
  ignore_errors_final_approach_m: 110.0  # [E] the lead decelerates over the last ~105 m
  bearing_reference: track         # [issue 15] the shape over ground: bearings against the lead's leg
  lead_cross_track_max_m: 5.0     # [issue 15] the lead on its legs once established (leg_settle_time_s 30 s)
  waypoints_passed: true          # [issue 15] every waypoint passed in order, none orbited
  turn_settle_time_s: 60.0        # [E] after each turn window before the legs are judged again

simulation:
  physics_dt_s: 0.02
  formation_rate_hz: 10.0
  default_speedup: 1.0
