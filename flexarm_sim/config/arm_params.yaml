# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
#
# Physical parameters of the simplified two-link flexible arm (Fig. 2) of
# Sawada, Kondo, Watanabe, section 6 and Table 1. SI units throughout.
# Read by flexarm_sim.core.params.load_params(), which checks every key
# (missing, unknown, non-numeric, non-finite, non-positive and physically
# impossible values raise ParameterError naming the key). See docs/design.md
# for the decisions on what the paper leaves open.

# --- geometry (Table 1) ---
link_length1: 0.30          # l1, m: length of beam 1 (Table 1)
link_length2: 0.28          # l2, m: length of beam 2 (Table 1)
tip_offset1: 0.04           # h1, m: beam-1 end to the joint-2 axis O2, L1 = l1 + h1 = 0.34 m (Table 1)
tip_offset2: 0.01           # h2, m: beam-2 end to the tool point, L2 = l2 + h2 = 0.29 m (Table 1)

# --- beams: phosphor bronze ---
youngs_modulus: 1.1e+11     # E, Pa: 1.1e5 MPa (Table 1)
density: 8.8e+3             # rho, kg/m^3: Table 1 prints kg/m^2, a typo; 8.8e3 kg/m^3 is phosphor bronze (design.md)
cross_section1: 4.0e-5      # S1, m^2 (Table 1)
cross_section2: 8.0e-6      # S2, m^2 (Table 1)
# The paper gives no second moment I. Chosen: 1 mm strips (common stock), width b = S / h, so
# 40 mm x 1 mm and 8 mm x 1 mm reproduce S1, S2 exactly; in-plane bending uses the thin dimension,
# I = b h^3 / 12 (link 1: 3.33e-12 m^4, EI = 0.367 N m^2; link 2: 6.67e-13 m^4, EI = 0.0733 N m^2) (design.md)
beam_thickness1: 1.0e-3     # h_b1, m: in-plane (bending) dimension of beam 1 (chosen, design.md)
beam_width1: 4.0e-2         # b1, m: out-of-plane dimension of beam 1, b1 * h_b1 = S1 (chosen, design.md)
beam_thickness2: 1.0e-3     # h_b2, m: in-plane (bending) dimension of beam 2 (chosen, design.md)
beam_width2: 8.0e-3         # b2, m: out-of-plane dimension of beam 2, b2 * h_b2 = S2 (chosen, design.md)
kelvin_voigt_damping: 4.84e+4   # c_D, Pa s: Table 1 (N s/m^2); 0 switches the damping off

# --- hubs and tip units (Table 1); placement per design.md ---
hub_inertia1: 0.01          # J1, kg m^2: hub 1 at O1, turns with theta1 (Table 1)
hub_inertia2: 0.035         # J2, kg m^2: hub 2 at O2, turns with theta2 (Table 1)
tip_inertia1: 0.035         # J3, kg m^2: tip unit 1 about O2, turns with theta1 (phi'(l) = 0) (Table 1)
tip_inertia2: 0.002         # J4, kg m^2: tip unit 2 about the tool point, turns with theta2 (Table 1)
tip_mass1: 0.3              # m1, kg: tip unit 1 (with motor 2 and hub 2), centred on O2 at x1 = L1 (Table 1; placement design.md)
tip_mass2: 0.02             # m2, kg: tip unit 2, centred on the tool point x2 = L2 (Table 1; placement design.md)

# --- sensors (section 6) ---
sensor_position: 3.0e-3     # xi_i, m: start of each piezo film on its beam, both links (section 6)
sensor_length: 3.0e-2       # b_s, m: piezo film length (section 6)
sensor_width: 1.2e-2        # m: piezo film width (section 6; not used by the model)
sensor_gain1: 1.0           # a1, -: strain sensor of link 1, eq. (6) (section 6)
sensor_gain2: 1.0           # a2, -: strain sensor of link 2, eq. (6) (section 6)
sensor_gain3: 1.0           # a3, -: potentiometer theta1, eq. (7) (section 6)
sensor_gain4: 1.0           # a4, -: potentiometer theta2, eq. (7) (section 6)

# --- noise (section 6); b_i = g_i = 1 (Table 1), so E = I and G = I ---
# W is the intensity of continuous white noise on every state (G = I): per sample the plant
# adds w ~ N(0, W dt) and the UKF uses Q_d = W dt (design.md); 0 switches it off.
process_noise_intensity: 1.0e-5   # W, (state unit)^2 / s, W = 1e-5 I_{4N+4} (section 6)
observation_noise: 1.0e-8         # V, (output unit)^2 per sample, V = 1e-8 I_4 (section 6); 0 switches it off

# --- discretisation (section 6) ---
dt: 1.0e-3                  # Delta t, s: sample period (section 6)
n_modes: 2                  # N: assumed modes per link, eq. (8) (section 6)

# --- collision (eq. 5) ---
collision_impulse: 1.0      # s_i0, N s: default impulse; the paper gives none (design.md: 1 kg at 1 m/s; the paper's r(k) detector needs >~0.5 N s)

# --- validity range of the model ---
# Yield stress of the beams (0.2 % proof stress). The paper gives none. Phosphor bronze strip
# (CuSn6 / C51900) yields at roughly 0.2-0.6 GPa from soft to spring temper; 4.0e8 Pa is a
# half-hard strip. The plant reports the surface bending stress E (h_i / 2) max |u_i''| per beam
# (ArmState.bending_stress) and the launcher warns when a run passed it: past yield the linear
# elastic Euler-Bernoulli beams of eqs. (1)-(2) are no longer the physics.
yield_stress: 4.0e+8        # sigma_y, Pa (chosen: half-hard phosphor bronze)
