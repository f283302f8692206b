# Outdoor AS800-class robotic airship (Project AURORA I class), the paper's vehicle class.
# Tags: [S] from a source read for ../shared/notes/airship_model.md section 4.1, [D] derived from
# [S] values with the formula given, [E] engineering estimate (a tunable default, not a fact).
name: as800
description: Outdoor AS800-class robotic airship, thrust-vectored side propellers and a stern thruster
hull:
  length_m: 10.5          # [S] AURORA literature (AS800)
  volume_m3: 34.0         # [S] AURORA literature; D = sqrt(6V/(pi L)) = 2.49 m equivalent ellipsoid [D]
atmosphere:
  rho_kgm3: 1.225         # [S] ISA sea level
  g_mps2: 9.80665
mass:
  heaviness: 0.0          # [E] neutral, W = B = rho g V = 408.6 N [D]; set 0..0.03 for a heavy ship
  r_g_m: [0.0, 0.0, 0.73] # [D] CG below CB from the mass breakdown in the note (envelope, helium, ballonet, fins, gondola)
  inertia_cb_kgm2:        # [D] about the CB from the same mass breakdown
    Ix: 71.3
    Iy: 261.0
    Iz: 214.8
aero:
  C_DV: 0.040             # [E] bare hull 0.0257 at 8 m/s (Re 5.7e6, empirical C_DV formula) x 1.5 for gondola, engines, fins
  C_dc: 0.8               # [E] hull cross-flow drag coefficient
  strips: 40              # strip-theory integration of the cross-flow (20-200 is enough)
  fins:                   # [E] four fins in X; ~0.105 V^(2/3) each keeps the Munk-unstable hull mildly divergent at most
    area_each_m2: 1.1
    C_La_per_rad: 3.0
    x_m: -4.4
    alpha_stall_deg: 20.0
  # [E] D_L = diag(M11/60, M22/60, M33/60, 2 zeta w_phi M44, 2 zeta w_theta M55, M66/60), zeta = 0.1
  linear_damping: [0.75, 1.30, 1.30, 29.2, 70.5, 6.1]
  munk_terms: true        # full C_A(nu_r): the Munk moment dominates airship yaw/pitch stability
thrusters:
  side:                   # [E] port at (x, -y, z), starboard at (x, +y, z); T_max sized for U_max ~ 14 m/s
    x_m: 1.0
    y_m: 1.0
    z_m: 1.6
    T_max_n: 30.0
    T_min_n: 0.0
    mu_min_deg: -90.0     # [E] down to -90 deg is needed for thrust-only altitude hold above ~4 m/s
    mu_max_deg: 120.0
    tau_T_s: 0.5
    tau_mu_s: 0.2
    mu_rate_deg_s: 45.0
  stern:                  # [E] lateral thruster at the tail
    x_m: -5.0
    z_m: 0.0
    T_max_n: 5.0
    tau_T_s: 0.3
control:
  bandwidth:              # [E] note section 6: 0.1-0.3 rad/s outdoors, well below 1/tau_T and the pendulum modes
    speed_radps: 0.2
    heading_radps: 0.3    # [E] was 0.15: its -32 deg lag at 0.15 rad/s left the line formation's distance loop no margin in turbulence (docs/attractor_dynamics.md section 7)
    altitude_radps: 0.15
  zeta: 1.0
  integral_ratio: 0.1     # Ki = 0.1 wn Kp; an integral gain comparable to Kp gave a +-140 deg heading limit cycle
  yaw_reserve: 0.3
  limits:
    u_max_mps: 4.0        # [D] thruster-only altitude control saturates near 5.3 m/s (note section 6)
    u_min_mps: 0.0
    climb_max_mps: 1.5    # [D] full vector-up climb is 2.15 m/s
    yaw_rate_max_deg_s: 6.0
    accept_radius_m: 8.0
