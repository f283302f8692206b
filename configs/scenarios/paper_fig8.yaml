# Bicho et al., "Airship Formation Control", Sec. 4, Fig. 8 (and Fig. 1, which it resembles):
# the lead travels to a target placed behind an obstacle; the followers keep an oblique formation
# "as close as possible" while avoiding the obstacle; wind and turbulence act on all airships
# (Sec. 2.3; Fig. 4 plots the perturbations of this run).
#
# Where each number comes from:
#   [P] the paper (figure / section named);
#   [E] an engineering choice for this simulator (the paper prints no numbers for Fig. 8);
#   [M] the airship model configs/airships/as800.yaml (AS800 class: hull 10.5 m, u_max 4 m/s).
# Angles: local NED, clockwise from north; dgamma_d_deg > 0 puts a follower on its leader's RIGHT.
name: paper_fig8
description: >-
  Fig. 8: three airships in an oblique formation fly to a target behind an obstacle,
  with wind and turbulence on.
seed: 8                       # [E] fixes the turbulence realisation

origin:                       # [E] University of Minho, Guimaraes (the authors' campus)
  lat_deg: 41.4525
  lon_deg: -8.2910
  alt_m: 200.0
  agl_m: 0.0                  # [E] origin on the ground: shear height = h_up

airships:                     # [P] Fig. 1 / Fig. 8: three airships. [M] outdoor AS800-class model
  - id: 1                     # the lead, A1
    model: as800.yaml
    start: {north_m: 0.0, east_m: 0.0, h_up_m: 30.0, yaw_deg: 0.0}
  - id: 2                     # [E] near its slot (30 m behind-right of A1, i.e. -21.2 N, +21.2 E)
    model: as800.yaml
    start: {north_m: -25.0, east_m: 20.0, h_up_m: 30.0, yaw_deg: 0.0}
  - id: 3                     # [E] near its slot (60 m behind-right of A1, i.e. -42.4 N, +42.4 E)
    model: as800.yaml
    start: {north_m: -45.0, east_m: 40.0, h_up_m: 30.0, yaw_deg: 0.0}

wind:                         # [P] Sec. 2.3: a log-shear mean wind (eq. 14) plus stochastic turbulence
                              # (airship_sitl.environment.WindConfig; seed and origin height come from
                              # the scenario's seed and origin.agl_m)
  W20_mps: 0.5                # [E] light air at 6.1 m; 0.66 m/s at the 30 m formation altitude
  from_deg: 0.0               # [E] from the north: a headwind along the track. Along-track so the lead's
                              #     heading-to-target attractor does not curve downwind (a kinematic run
                              #     with a 1.3 m/s crosswind took the lead 90 m off the obstacle); weak so
                              #     the followers keep 0.8 m/s of catch-up speed (u_max 4 m/s airspeed [M])
  law: mil                    # [E] the SI-consistent MIL-F-8785C form; notes/airship_model.md 3.1 shows
                              #     the printed eq. 14 mixes feet and metres ("paper_eq14" reproduces it)
  z0_category: C              # [P] Sec. 2.3: Category C (terminal flight) chosen for a slow airship
  turbulence: dryden          # [E] MIL-F-8785C Dryden (a physical wind in the airspeed) for the paper's
                              #     "stochastic white noise"; turbulence "paper" gives the paper's
                              #     body force capped at 1/4 of the thrusters' reach instead
  turbulence_W20_mps: 1.0     # [E] light turbulence: sigma_w = 0.1 m/s, sigma_u ~ 0.18 m/s at 30 m

obstacles:                    # [P] Fig. 8: one obstacle between the formation and the target
  - name: tower
    north_m: 250.0            # [E] 250 m ahead: the formation is settled before it gets there
    east_m: 5.0               # [E] 5 m right of the track, so the lead turns left (defined side) and
                              #     A2's slot line (+21 m) grazes it: a follower must avoid it too
    radius_m: 15.0            # [E] wider than a hull length
    # no top_h_up_m: unbounded, avoided by heading as in the paper

formations:
  # [P] Fig. 1 caption: "A2 and A3 follow A1 in an oblique formation": both rows name A1 as leader.
  # l_d 30 m and 60 m at 45 deg [E] (three and six hull lengths); stop distance 5 m [E];
  # formation altitude 30 m [E].
  - name: oblique
    rows:
      - {id: 1, leader: 0, l_d_m: 5.0, dgamma_d_deg: 0.0, dh_m: 30.0}
      - {id: 2, leader: 1, l_d_m: 30.0, dgamma_d_deg: 45.0, dh_m: 0.0}
      - {id: 3, leader: 1, l_d_m: 60.0, dgamma_d_deg: 45.0, dh_m: 0.0}

mission:
  acceptance_radius_m: 10.0   # [E] about one hull length
  cruise_speed_mps: 2.5       # [E] <= 4 m/s [M], with 1.5 m/s for the followers to catch up
  items:
    # [P] Fig. 8: "The target is placed behind an obstacle": 500 m behind it [E], so the
    # formation re-settles and is judged before the lead's final deceleration. 750 m, about
    # 350 s of sim time.
    - waypoint: {north_m: 750.0, east_m: 0.0, h_up_m: 30.0}

success:
  distance_error_max_pct: 5.0       # [issue 5]
  bearing_error_max_deg: 5.0        # [issue 5]
  settle_time_s: 60.0               # [E] after the start and after leaving the obstacle range below
                                    #     (a kinematic run settled in ~30 s and ~10 s respectively)
  min_separation_m: 15.0            # [E] safety distance, 3-D between centres: 1.4 hull lengths [M]
  lead_target_radius_m: 10.0        # [E] stop distance 5 m plus 5 m
  max_sim_duration_s: 560.0         # [E] about 350 s needed in calm air, ~450 s in a 1.5 m/s headwind
  min_obstacle_clearance_m: 6.0     # [E] centre at least half a hull length (5.25 m) plus margin outside the surface
  ignore_errors_near_obstacles_m: 100.0 # [P] Sec. 4 "maintaining formation (as close as possible)"
                                    #     while avoiding: not judged within obstacle_range_m = 100 m of
                                    #     clearance, where the repellers act and the lead, keeping its
                                    #     formation clear, begins its detour
  ignore_errors_final_approach_m: 110.0  # [E] the lead decelerates over the last ~105 m
  bearing_reference: track         # [issue 15] the shape over ground: bearings against the lead's leg
  lead_cross_track_max_m: 5.0     # [issue 15] the lead on its legs once established (leg_settle_time_s 30 s)
  waypoints_passed: true          # [issue 15] every waypoint passed in order, none orbited

simulation:
  physics_dt_s: 0.02
  formation_rate_hz: 10.0
  default_speedup: 1.0
