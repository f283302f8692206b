# Bicho et al., "Airship Formation Control", Sec. 3.4, Fig. 6: five airships. A2 follows A1 on the
# left in an oblique formation, A3 follows A1 on the right in an oblique formation, A4 follows A2
# in a column, A5 follows A3 in a column (two obliques and two columns behind them).
#
# Where each number comes from:
#   [P] the paper (figure / section named);
#   [E] an engineering choice for this simulator (Fig. 6 is a diagram; the paper prints no numbers);
#   [M] the airship model configs/airships/as800.yaml (AS800 class: hull 10.5 m, u_max 4 m/s).
# Angles: local NED, clockwise from north; dgamma_d_deg > 0 puts a follower on its leader's RIGHT.
name: paper_fig6
description: >-
  Fig. 6: five airships, two obliques on the lead and a column behind each of them.
seed: 6                       # [E]

origin:                       # [E] University of Minho, Guimaraes (the authors' campus)
  lat_deg: 41.4525
  lon_deg: -8.2910
  alt_m: 200.0
  agl_m: 0.0

# [P] Fig. 6: five airships. [M] outdoor AS800-class model. Start poses [E]: a few metres off their
# slots (slots: A2 -21.2 N -21.2 E, A3 -21.2 N +21.2 E, A4 -51.2 N -21.2 E, A5 -51.2 N +21.2 E),
# so the run shows the formation settle.
airships:
  - id: 1
    model: as800.yaml
    start: {north_m: 0.0, east_m: 0.0, h_up_m: 40.0, yaw_deg: 0.0}
  - id: 2
    model: as800.yaml
    start: {north_m: -25.0, east_m: -25.0, h_up_m: 40.0, yaw_deg: 0.0}
  - id: 3
    model: as800.yaml
    start: {north_m: -25.0, east_m: 25.0, h_up_m: 40.0, yaw_deg: 0.0}
  - id: 4
    model: as800.yaml
    start: {north_m: -57.0, east_m: -18.0, h_up_m: 40.0, yaw_deg: 0.0}
  - id: 5
    model: as800.yaml
    start: {north_m: -57.0, east_m: 18.0, h_up_m: 40.0, yaw_deg: 0.0}

wind:                         # [E] calm: Fig. 6 is about the formation structure
  W20_mps: 0.0
  turbulence: none

obstacles: []

formations:
  # [P] Fig. 6 (rows in the eq. 26 text order). l_d 30 m [E] (about three hull lengths),
  # obliques at 45 deg [E], stop distance 5 m [E], formation altitude 40 m [E].
  - name: fig6
    rows:
      - {id: 1, leader: 0, l_d_m: 5.0, dgamma_d_deg: 0.0, dh_m: 40.0}
      - {id: 2, leader: 1, l_d_m: 30.0, dgamma_d_deg: -45.0, dh_m: 0.0}   # oblique, left of A1
      - {id: 3, leader: 1, l_d_m: 30.0, dgamma_d_deg: 45.0, dh_m: 0.0}    # oblique, right of A1
      - {id: 4, leader: 2, l_d_m: 30.0, dgamma_d_deg: 0.0, dh_m: 0.0}     # column behind A2
      - {id: 5, leader: 3, l_d_m: 30.0, dgamma_d_deg: 0.0, dh_m: 0.0}     # column behind A3

mission:
  acceptance_radius_m: 10.0   # [E]
  cruise_speed_mps: 2.5       # [E] <= 4 m/s [M]
  items:                      # [E] straight north, 600 m: about 305 s of sim time with the final deceleration
    - waypoint: {north_m: 300.0, east_m: 0.0, h_up_m: 40.0}
    - waypoint: {north_m: 600.0, east_m: 0.0, h_up_m: 40.0}

success:
  distance_error_max_pct: 5.0     # [issue 5]
  bearing_error_max_deg: 5.0      # [issue 5]
  settle_time_s: 90.0             # [E] the column airships settle after their oblique leaders
  min_separation_m: 15.0          # [E] safety distance, 3-D between centres: 1.4 hull lengths [M]
  lead_target_radius_m: 10.0      # [E] stop distance 5 m plus 5 m
  max_sim_duration_s: 500.0       # [E] about 305 s needed in calm air, ~380 s in a 1.5 m/s headwind
  ignore_errors_final_approach_m: 110.0  # [E] the lead decelerates over the last ~105 m
  bearing_reference: track         # [issue 15] the shape over ground: bearings against the lead's leg
  lead_cross_track_max_m: 5.0     # [issue 15] the lead on its legs once established (leg_settle_time_s 30 s)
  waypoints_passed: true          # [issue 15] every waypoint passed in order, none orbited

simulation:
  physics_dt_s: 0.02
  formation_rate_hz: 10.0
  default_speedup: 1.0
