# Indoor 2 m blimp (design point in the 1-3 m class), ../shared/notes/airship_model.md section 4.2.
# Tags: [S] source read, [D] derived, [E] engineering estimate.
name: indoor_blimp
description: Indoor 2 m helium blimp with vectored side motors and a stern motor
hull:
  length_m: 2.0           # [E] design point
  diameter_m: 0.8         # [E] fineness 2.5; V = pi/6 L D^2 = 0.670 m^3 [D]
atmosphere:
  rho_kgm3: 1.20          # [S] air at ~20 C
  g_mps2: 9.80665
mass:
  heaviness: 0.0          # [E] neutral, B = 7.89 N [D]; trim must be better than 2.5 % of B
  r_g_m: [0.0, 0.0, 0.208]  # [D] mass breakdown: envelope 0.25 kg, helium 0.111, fins 4x0.02, gondola 0.363 kg at z = 0.46
  inertia_cb_kgm2:        # [D] from the same breakdown
    Ix: 0.120
    Iy: 0.260
    Iz: 0.183
aero:
  C_DV: 0.08              # [E] bare hull 0.057 at 1 m/s (Re 1.3e5) x 1.4
  C_dc: 1.0               # [E]
  strips: 40
  fins:                   # [E] ~0.13 V^(2/3) each; at 0.04 m^2 the model spins up
    area_each_m2: 0.10
    C_La_per_rad: 3.0
    x_m: -0.85
    alpha_stall_deg: 20.0
  # [E] GT-MAB identified values (Tao et al.) scaled by area (x3.64) and area*L^2 (x24.5); p, q with zeta = 0.05
  linear_damping: [0.0455, 0.0455, 0.175, 0.044, 0.073, 0.021]
  munk_terms: true
thrusters:
  side:                   # [E]
    x_m: 0.19
    y_m: 0.25
    z_m: 0.46
    T_max_n: 0.10
    T_min_n: 0.0
    mu_min_deg: -90.0
    mu_max_deg: 90.0
    tau_T_s: 0.1
    tau_mu_s: 0.1
    mu_rate_deg_s: 120.0
  stern:
    x_m: -0.95
    z_m: 0.0
    T_max_n: 0.03
    tau_T_s: 0.1
control:
  bandwidth:              # [E] note section 6: 0.3-0.7 rad/s indoors, below the 3.7/2.2 rad/s pendulum modes
    speed_radps: 0.4
    heading_radps: 0.4
    altitude_radps: 0.4
  zeta: 1.0
  integral_ratio: 0.1
  yaw_reserve: 0.3
  limits:
    u_max_mps: 1.2        # [D] U_max 1.8 m/s at full thrust; keep margin for altitude and yaw
    u_min_mps: 0.0
    climb_max_mps: 0.25   # [D] full vector-up climb 0.39 m/s
    yaw_rate_max_deg_s: 20.0
    accept_radius_m: 0.5
