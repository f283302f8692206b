# Bicho et al., "Airship Formation Control", Sec. 4, Fig. 7: three airships fly a line formation,
# switch to a column after reaching a waypoint, to a V at the next waypoint, and at the last
# waypoint to an oblique formation with the airships at different altitudes.
#
# Where each number comes from:
#   [P] the paper (figure / section named);
#   [E] an engineering choice for this simulator (the paper prints no numbers for Fig. 7);
#   [M] the airship model configs/airships/as800.yaml (AS800 class: hull 10.5 m, u_max 4 m/s).
# Angles: local NED, clockwise from north; dgamma_d_deg > 0 puts a follower on its leader's RIGHT
# (autopilot/formation.py has the picture).
name: paper_fig7
description: >-
  Fig. 7: three airships, line -> column -> V -> oblique at different altitudes,
  switching formation at waypoints.
seed: 7                       # [E] any fixed seed; same seed, same flight

origin:                       # [E] University of Minho, Guimaraes (the authors' campus); any origin works
  lat_deg: 41.4525
  lon_deg: -8.2910
  alt_m: 200.0                # [E] ground elevation there, m AMSL
  agl_m: 0.0                  # [E] the origin is on the ground

airships:                     # [P] Fig. 7: three airships. [M] the outdoor AS800-class model (the paper's vehicle class)
  - id: 1                     # the lead, A1 [P Sec. 2]
    model: as800.yaml
    start: {north_m: 0.0, east_m: 0.0, h_up_m: 40.0, yaw_deg: 0.0}
  - id: 2                     # [E] starts 5 m behind its line slot (30 m right of A1), so the first segment shows settling
    model: as800.yaml
    start: {north_m: -5.0, east_m: 30.0, h_up_m: 40.0, yaw_deg: 0.0}
  - id: 3                     # [E] 5 m behind its line slot (30 m left of A1)
    model: as800.yaml
    start: {north_m: -5.0, east_m: -30.0, h_up_m: 40.0, yaw_deg: 0.0}

wind:                         # [P] Sec. 4: only the Fig. 8 run is said to fly with perturbations; calm here
  W20_mps: 0.0
  turbulence: none

obstacles: []                 # [P] Fig. 7 shows no obstacles

# Formation set, in upload order (the index is param1 of the formation-switch mission item).
# Row fields [P eq. 26, text column order, SI]: leader, l_d_m, dgamma_d_deg, dh_m.
# Lead row: leader 0, l_d_m = stop distance short of the final target, dh_m = formation altitude.
#   l_d_m = 30 m for every follower [E]: about three hull lengths [M], leaves 15 m of safety
#   distance with room for the transients of a formation change.
#   Stop distance 5 m [E]; formation altitude 40 m above the origin [E] (inside the
#   1-300 m range of the shear law, P eq. 14).
formations:
  - name: line                # [P] Fig. 7 A; Fig. 5 c
    rows:
      - {id: 1, leader: 0, l_d_m: 5.0, dgamma_d_deg: 0.0, dh_m: 40.0}
      - {id: 2, leader: 1, l_d_m: 30.0, dgamma_d_deg: 90.0, dh_m: 0.0}    # right of A1
      - {id: 3, leader: 1, l_d_m: 30.0, dgamma_d_deg: -90.0, dh_m: 0.0}   # left of A1
  - name: column              # [P] Fig. 7 B; Fig. 5 a: each straight behind its leader
    rows:
      - {id: 1, leader: 0, l_d_m: 5.0, dgamma_d_deg: 0.0, dh_m: 40.0}
      - {id: 2, leader: 1, l_d_m: 30.0, dgamma_d_deg: 0.0, dh_m: 0.0}
      - {id: 3, leader: 2, l_d_m: 30.0, dgamma_d_deg: 0.0, dh_m: 0.0}
  - name: v                   # [P] Fig. 7 C: two obliques on the lead; 45 deg [E]
    rows:
      - {id: 1, leader: 0, l_d_m: 5.0, dgamma_d_deg: 0.0, dh_m: 40.0}
      - {id: 2, leader: 1, l_d_m: 30.0, dgamma_d_deg: 45.0, dh_m: 0.0}    # behind-right of A1
      - {id: 3, leader: 1, l_d_m: 30.0, dgamma_d_deg: -45.0, dh_m: 0.0}   # behind-left of A1
  - name: oblique_stepped     # [P] Fig. 7 D: oblique "with the airships at different altitudes"
    rows:
      - {id: 1, leader: 0, l_d_m: 5.0, dgamma_d_deg: 0.0, dh_m: 40.0}
      - {id: 2, leader: 1, l_d_m: 30.0, dgamma_d_deg: 45.0, dh_m: 10.0}   # keeps its V slot, 10 m up [E]
      - {id: 3, leader: 2, l_d_m: 30.0, dgamma_d_deg: 45.0, dh_m: 10.0}   # crosses behind A2, 10 m above it [E]: the height steps also separate the crossing
initial_formation: line       # [P] Fig. 7 A

# The lead's mission [P Sec. 4: "change ... after reaching a waypoint"]. A straight northbound track
# [E]: the paper's heading-lag in turns would hide the formation-change behaviour the figure is about.
# Leg lengths [E] at 2.5 m/s, from a kinematic run of autopilot.controller on this file (settling
# after a switch took 40-72 s): line 250 m (100 s), column 300 m (120 s: the slowest change, A3
# drops back 60 m), V 250 m (100 s), oblique 400 m (160 s: settling, judged window, and the lead's
# final deceleration over ~110 m). Total 1200 m, about 545 s of sim time.
# The paper switches to the oblique "at the final waypoint"; here a last leg follows that switch
# [E], because a follower of a stopped leader has no defined slot to settle into.
mission:
  acceptance_radius_m: 10.0   # [E] about one hull length
  cruise_speed_mps: 2.5       # [E] <= 4 m/s [M]; leaves 1.5 m/s for followers to catch up
  items:
    - waypoint: {north_m: 250.0, east_m: 0.0, h_up_m: 40.0}
    - formation: column
    - waypoint: {north_m: 550.0, east_m: 0.0, h_up_m: 40.0}
    - formation: v
    - waypoint: {north_m: 800.0, east_m: 0.0, h_up_m: 40.0}
    - formation: oblique_stepped
    - waypoint: {north_m: 1200.0, east_m: 0.0, h_up_m: 40.0}

success:
  distance_error_max_pct: 5.0     # [issue 5] within 5 % of l_d once settled
  bearing_error_max_deg: 5.0      # [issue 5] within 5 deg once settled
  settle_time_s: 80.0             # [E] longest settling seen in the kinematic run (72 s) plus margin
  min_separation_m: 15.0          # [E] safety distance, 3-D between centres: 1.4 hull lengths [M]
  lead_target_radius_m: 10.0      # [E] stop distance 5 m plus 5 m
  max_sim_duration_s: 800.0       # [E] about 545 s needed in calm air, ~690 s in a 1.5 m/s headwind
  ignore_errors_final_approach_m: 110.0  # [E] the lead decelerates over the last ~105 m (t2c_tar 40 s
                                  #     at 2.5 m/s); a follower of a stopping leader has no steady slot
  bearing_reference: track         # [issue 15] the shape over ground: bearings against the lead's leg
  lead_cross_track_max_m: 5.0     # [issue 15] the lead on its legs once established (leg_settle_time_s 30 s)
  waypoints_passed: true          # [issue 15] every waypoint passed in order, none orbited

simulation:
  physics_dt_s: 0.02              # [E] notes/airship_model.md: 0.02-0.05 s is ample for RK4
  formation_rate_hz: 10.0         # [E] notes/attractor_dynamics.md sec. 5: behaviour step 0.05-0.1 s
  default_speedup: 1.0
