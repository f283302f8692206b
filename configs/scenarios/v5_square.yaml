# Five airships in a V (two obliques on the lead, one oblique behind each) fly once around a 500 m
# square: four 90 deg turns, the outer second-rank follower 42 m outside the lead's track.
#
# Where each number comes from: [E] an engineering choice for this simulator; [M] the airship
# model configs/airships/as800.yaml (AS800 class: hull 10.5 m, u_max 4 m/s, 6 deg/s).
# Angles: local NED, clockwise from north; dgamma_d_deg > 0 puts a follower on its leader's RIGHT.
name: v5_square
description: >-
  Five airships in a V around a 500 m square: turns planned for the formation, legs held over
  ground.
seed: 11                      # [E] any fixed seed; same seed, same flight

origin:                       # [E] University of Minho, Guimaraes
  lat_deg: 41.4525
  lon_deg: -8.2910
  alt_m: 200.0
  agl_m: 0.0

airships:                     # [M] AS800-class, each near its place of the V (l_d 30 m, 45 deg)
  - id: 1                     # the lead, at the square's south-west corner heading north
    model: as800.yaml
    start: {north_m: 0.0, east_m: 0.0, h_up_m: 50.0, yaw_deg: 0.0}
  - id: 2                     # behind-left of 1: (-21.2, -21.2)
    model: as800.yaml
    start: {north_m: -21.2, east_m: -21.2, h_up_m: 50.0, yaw_deg: 0.0}
  - id: 3                     # behind-right of 1: (-21.2, +21.2)
    model: as800.yaml
    start: {north_m: -21.2, east_m: 21.2, h_up_m: 50.0, yaw_deg: 0.0}
  - id: 4                     # behind-left of 2: (-42.4, -42.4)
    model: as800.yaml
    start: {north_m: -42.4, east_m: -42.4, h_up_m: 50.0, yaw_deg: 0.0}
  - id: 5                     # behind-right of 3: (-42.4, +42.4)
    model: as800.yaml
    start: {north_m: -42.4, east_m: 42.4, h_up_m: 50.0, yaw_deg: 0.0}

wind:                         # [E] calm; the sweep (configs/sweeps/v5_square.yaml) flies it in wind
  W20_mps: 0.0
  turbulence: none

obstacles: []

formations:
  - name: v5
    rows:
      - {id: 1, leader: 0, l_d_m: 5.0, dgamma_d_deg: 0.0, dh_m: 50.0}     # lead: stop 5 m short, 50 m up
      - {id: 2, leader: 1, l_d_m: 30.0, dgamma_d_deg: -45.0, dh_m: 0.0}   # left arm, first rank
      - {id: 3, leader: 1, l_d_m: 30.0, dgamma_d_deg: 45.0, dh_m: 0.0}    # right arm, first rank
      - {id: 4, leader: 2, l_d_m: 30.0, dgamma_d_deg: -45.0, dh_m: 0.0}   # left arm, second rank
      - {id: 5, leader: 3, l_d_m: 30.0, dgamma_d_deg: 45.0, dh_m: 0.0}    # right arm, second rank

# Clockwise round the square: north, east, south, west; the last leg ends 250 m along the west
# side so the lead stops on a straight leg [E].
mission:
  acceptance_radius_m: 10.0   # [E] about one hull length
  cruise_speed_mps: 2.5       # [E] leaves the followers 1.5 m/s of airspeed in calm air [M]
  items:
    - waypoint: {north_m: 500.0, east_m: 0.0, h_up_m: 50.0}
    - waypoint: {north_m: 500.0, east_m: 500.0, h_up_m: 50.0}
    - waypoint: {north_m: 0.0, east_m: 500.0, h_up_m: 50.0}
    - waypoint: {north_m: 0.0, east_m: 0.0, h_up_m: 50.0}
    - waypoint: {north_m: 250.0, east_m: 0.0, h_up_m: 50.0}

success:
  distance_error_max_pct: 5.0     # [issue 15] on straight legs once settled
  bearing_error_max_deg: 5.0
  settle_time_s: 60.0             # [E] after the start
  min_separation_m: 15.0          # [E] 1.4 hull lengths [M], 3-D between centres
  lead_target_radius_m: 10.0      # [E] stop distance 5 m plus 5 m
  max_sim_duration_s: 1400.0      # [E] 2250 m at 1.9-2.5 m/s over ground, turns slowed for the V
  ignore_errors_final_approach_m: 110.0  # [E] the lead decelerates over the last ~105 m
  bearing_reference: track         # [issue 15] the shape over ground: bearings against the lead's leg
  lead_cross_track_max_m: 5.0     # [issue 15] the lead on its legs once established (leg_settle_time_s 30 s)
  waypoints_passed: true          # [issue 15] every waypoint passed in order, none orbited
  turn_settle_time_s: 60.0        # [E] after each turn window before the legs are judged again

simulation:
  physics_dt_s: 0.02
  formation_rate_hz: 10.0
  default_speedup: 1.0
