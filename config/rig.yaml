# clot_ros rig model: every value the physics assumes (SI units unless the key says otherwise).
# Sources and reasoning for each value: docs/model.md. The default is the "experiment envelope"
# model (physics v3, docs/model.md): the physical rig, the mechanisms model of the clot contact
# (contact nodes, fretting wear above the clot's strength) and one closure, the head-clot film
# while rubbing, calibrated on the paper's *measurements* (40-minute trials, Table I; never on
# 30 / 40 Hz, which are predictions). Values marked "calibrated" are the output of that fit
# (docs/model.md, "Physics v3: calibration"). Two overlays hold only what differs:
#   rig_paper.yaml       the paper's own simulation model (tail-tip contact, eqs. 11-16;
#                        calibrated on its 8-s simulated curve, Fig. 4)
#   rig_mechanisms.yaml  the pure mechanisms prediction (closure off; physics v2)

fluid:
  viscosity_pa_s: 0.8882          # paper, Section II
  density_kg_per_m3: 995.0        # paper, Section II
  gravity_m_per_s2: 9.80665       # standard gravity, along -z of frame catheter

catheter:
  inner_diameter_m: 4.0e-3        # clot diameter (paper III); v0 = 94.25 mm^3 check

magnets:
  model: cylinder                 # exact Derby-Olbert cylinder ('dipole' for the point dipole)
  diameter_m: 0.019               # R750F, paper III
  length_m: 0.019                 # R750F, paper III
  pole_face_field_t: 0.552        # paper III; gives Br = 1.234 T (docs/model.md)
  target_mean_field_t: 5.5e-3     # paper III: field at the robot
  distance_m: 0.06674             # derived: mean |B| over a turn at the origin = 5.5 mT

robot:
  head_diameter_m: 1.0e-3         # assumption (APL Bioeng. 2019: 1 mm robot)
  head_length_m: 1.0e-3           # assumption
  head_density_kg_per_m3: 7500.0  # sintered NdFeB
  head_remanence_t: 1.3           # N40-N42 grade, assumption
  neck_length_m: 0.8e-3           # makes the total length 4 mm (paper)
  tail_length_m: 2.2e-3           # paper III
  tail_outer_diameter_m: 346.0e-6 # paper III
  tail_pitch_m: 580.0e-6          # paper III
  tail_wire_diameter_m: 50.0e-6   # assumption (research/rft.md: 30-100 um)
  tail_density_kg_per_m3: 2700.0  # aluminium
  tail_handedness: -1             # chirality sign; -1 swims toward +x for positive frequency

hydrodynamics:
  tail_coefficients: lighthill    # Lighthill 1976 (alternatives: gray_hancock, stokeslet,
                                  # stokeslet_with_head; docs/model.md "Tail drag")
  tail_quadrature_points: 256     # Frenet-Serret quadrature nodes along the tail (RFT)
  stokeslet_points_per_blob: 2.0  # regularized Stokeslets: wire points per blob (ds = eps/2);
                                  # convergence table in docs/model.md
  stokeslet_blob_factor: 1.6487212707  # eps / wire radius = sqrt(e): Johnson's (1980) slender-
                                  # body local terms (Cortez & Nicholas 2012; docs/model.md)
  stokeslet_head_points: 600      # surface points on the head (stokeslet_with_head)
  stokeslet_surface_blob_fraction: 0.3  # surface eps / point spacing: sphere drag within 1.2 %
                                  # at 600 points (test_stokeslet; Cortez et al. 2005)
  zeta_x: 0.853953  # eq. 8 tuning, calibrated to step-out 67.3 Hz
  zeta_y: 1.0                     # eq. 8 tuning, assumption zeta_y = zeta_z = 1
  zeta_z: 1.0
  upsilon_x: 1.0                  # eq. 7 interaction terms (Tabak & Yesilyurt): not available
  upsilon_r_theta: 1.0
  interaction_angle_rad: 0.0
  minimum_wall_gap_m: 1.0e-6      # floor of the lubrication gap in the wall factors
  wall_corrections: true          # Haberman-Sayre / Brenner / Goldman-Cox-Brenner head factors
  head_axial_wall_factor: centred # centred: Haberman-Sayre whatever the gap; gap: the larger of
                                  # it and Goldman-Cox-Brenner's -(8/15) ln(g/a) + 0.9588

wall_contact:                     # eqs. 9-10 penalty
  weighting_w: 0.5                # spring share of the reaction (0 <= w <= 1)
  reference_penetration_m: 2.0e-6 # penetration at which the spring carries w x robot weight
  reference_speed_m_per_s: 1.0e-3 # approach speed at which the damper carries (1-w) x weight

clot:
  contact_model: mechanisms       # contact nodes and fretting wear (docs/model.md, physics v2);
                                  # paper: the tail tip of eqs. 11-16 (rig_paper.yaml)
  length_m: 7.5e-3                # paper III
  front_x_m: 3.525e-3             # paper Fig. 1a: between the magnets; the tail tip touches it
                                  # with the head centre on the magnets' centre line (x = 0)
  tensile_strength_pa: 1.0e3      # paper III (tau in eqs. 11, 12, 14)
  # contact_model paper only (eqs. 11-16; rig_paper.yaml): calibrated on the paper's 8-s curve
  contact_stiffness_n_per_m: 11.6169  # k_bc of eqs. 13, 16 (calibrated)
  damping_chi0: -27.0173  # chi = chi0 + exp(chi1 |Omega_x|) (calibrated)
  damping_chi1_s: 0.0144596  # (calibrated)
  removal_kappa: 59.4727  # psi weight (calibrated)
  quadrant_weights: [1.0, 1.0, 1.0, 1.0]  # kappa per quadrant of the tip's position
  # both models: eq. 18's spread of the removed volume over the front
  removal_sigma: 20.0             # psi uniform: the worn volume spread evenly over the front
                                  # (the robot wanders); 2.0's 12 % deeper centre fed back into
                                  # a bowl and the 40-min rate rose ~40 % (docs/model.md)
  removal_eta: 0.0                # psi centre: channel centre (paper)
  n_rings: 12                     # clot front grid (area-uniform rings)
  n_sectors: 24                   # multiple of 4 (quadrants)
  # contact_model mechanisms only (physics v2, docs/model.md). The onset of fretting is the
  # contact-stress threshold (mu phi_s p > tau) reached by the helix's own thrust: E, mu and
  # sigma set where (docs/model.md, "Physics v3: calibration")
  young_modulus_pa: 6000.0        # calibrated within [1, 10] kPa (docs/model.md: clot moduli)
  poisson_ratio: 0.45             # nearly incompressible gel (docs/model.md)
  winkler_factor: 1.0             # Winkler stiffness per wire length k' = factor x E* (docs)
  retardation_time_s: 0.024       # Kelvin-Voigt: tan(delta) = 0.15 at 1 Hz (clot rheometry)
  friction_coefficient: 0.1       # calibrated within [0.02, 0.5] (wet soft tissue, hydrogels)
  strength_stiffening_ratio: 0.0  # rate-dependent strength (SLS E1/E0) off: rejected (docs)
  strength_relaxation_time_s: 2.0e-3  # SLS t_s (used only with a ratio > 0)
  removal_energy_j_per_m3: 1058.0  # calibrated within [1e3, 1e6]: Table I's 35 Hz mean on the
                                  # calibration clots (seeds 0-5)
  surface_roughness_m: 50.0e-6    # calibrated, at the upper bound of [2, 50] um (RBC size ...
                                  # fibrin bundles): the sharpest onset
  friction_slip_speed_m_per_s: 1.0e-4  # regularisation: << the wire's sliding speed (~30 mm/s)
  tail_contact_nodes: 48          # along the wire (87 um apart: ~4 in contact while rubbing)
  head_contact_nodes: 8           # on the head's front face
  # closure (mechanisms only): while rubbing, the medium sheared between the head's face and
  # the clot resists the turn, pi mu a_h^4 Omega / (2 h_eff): the rubbing step-out
  # (docs/model.md, "Physics v3: closures"); 0 = off, the pure mechanisms prediction
  rubbing_film_gap_m: 11.3e-6     # calibrated within [2, 50] um

lysis:                            # Group 1 of paper III
  reference_rate_mm3_per_min: -0.17
  reference_dose_iu: 1.5e6
  reference_dose_volume_ml: 10.0
  reference_flow_rate_ml_per_h: 10.0
  half_saturation_concentration_iu_per_ml: 1.5e5  # assumption: half rate at 1/2 ... see docs
  half_saturation_flow_rate_ml_per_h: 1.0         # assumption
  rubbing_synergy: 0.0            # combined therapy: rubbed front lyses (1 + this) x faster;
                                  # 0 = additive (no data: paper's future work, docs/model.md)

variability:                      # clot-to-clot, lognormal multipliers (mean 1); the wear
                                  # threshold amplifies them (docs/model.md)
  stiffness_cv: 0.05              # E: calibrated to Table I's 35 Hz spread (SD/|mean| 0.27 /
                                  # 0.56 = 0.48) on seeds 0-5 (0.10: 64 %, held out 79 %)
  damping_cv: 0.2                 # t_r: assumption
  removal_cv: 0.2                 # wear coefficient 1 / eps_r: assumption
  strength_cv: 0.05               # tau: assumption
  surface_roughness_cv: 0.05      # sigma (mechanisms only): assumption
  film_gap_cv: 0.0                # h_eff of the rubbing film (mechanisms closure): off
  lysis_cv: 0.188                 # paper: 0.032 / 0.17
  front_roughness_m: 20.0e-6

simulation:
  steps_per_revolution: 64
  max_time_step_s: 5.0e-4
  front_update_interval_steps: 16
  field_harmonics: 8
  field_cache_tolerance_m: 2.0e-5
  initial_gap_m: 2.0e-4           # tail tip to clot front at t = 0
  removal_rate_time_constant_s: 5.0
  step_out_time_constant_s: 0.2
  step_out_tolerance: 0.05

averaging:                        # two-timescale integrator of long trials (docs/model.md)
  settle_turns: 16                # full turns after each jump before measuring: near the cliff
                                  # the rubbing robot needs ~16 to re-lock after a jump (4: 38 Hz
                                  # 7 % below full integration; docs/model.md)
  measure_turns: 12               # full turns of each orbit average
  slip_measure_turns: 96          # ... when the settled robot phase-slips (past its step-out:
                                  # its orbit repeats only every few turns; docs/model.md)
  max_front_step_m: 80.0e-6       # no front cell moves more in one jump (bench: 2 % agreement)
  max_drift_m: 80.0e-6            # the robot follows the front by at most this per jump
  max_jump_s: 60.0                # re-solve the orbit at least every minute
  still_period_s: 0.05            # magnets at rest: the "turn" of the averaging (lysis only)
  full_start_s: 8.0               # approach and first impact (no orbit yet) in full; = the
                                  # validation/calibration trials, identical under both schemes

validation:                       # clot-ros validate (docs/model.md, "Validation")
  duration_s: 2400.0              # the experiment's trials: 40 minutes (paper III, Table I)
  trials: 6
  seed: 0                         # calibration clots: seeds 0-5 (calibrate --trials 6 fits them)
  heldout_seed: 100               # held-out clots, never fitted (issue 10): seeds 100-123
  heldout_trials: 24              # issue 10: at least 24 held-out clots
  flow_rate_ml_per_h: 10.0        # paper: every trial at 10 ml/h
  sweep_start_hz: 20.0            # the peak is searched within 20-45 Hz (paper Fig. 8)
  sweep_stop_hz: 45.0
  sweep_step_hz: 5.0              # the paper's experimental grid ...
  peak_frequencies_hz: [33.0, 34.0, 36.0, 37.0]  # ... and 1 Hz steps within 35 +- 2 Hz
  swim_duration_s: 1.0
  swim_settle_speed_m_per_s: 1.0e-5  # settled on the wall: |vertical speed| over a turn below
                                     # 10 um/s (0.5 % of the swimming speed; docs/model.md)
  swim_settle_max_s: 5.0          # settling from the axis takes ~2 s at 35 Hz (docs/model.md)
  lysis_duration_s: 60.0          # the lysis front recedes uniformly: the 40-min rate
  steady_window_s: 600.0          # first / last 10 min of a 40-min trial: steady rate
  field_tolerance_t: 0.275e-3     # issue 10: within 5 % of the paper's 5.5 mT at the robot
  step_out_tolerance_hz: 2.0
  swim_speed_tolerance_m_per_s: 2.0e-3
  removal_tolerance_mm3_per_min: 0.1   # 30 / 40 Hz against the representative trials
  peak_tolerance_hz: 2.0               # largest removal of 20-45 Hz at 33-37 Hz
  negligible_removal_mm3_per_min: 0.05 # <= 20 Hz and >= 45 Hz ("negligible")
  lysis_tolerance_mm3_per_min: 0.032   # Table I's SD (calibrate's lysis target)
  removal_25hz_tolerance_mm3_per_min: 0.10  # 25 Hz: not significantly above lysis
  removal_ratio_bounds: [0.10, 0.50]   # 30/35, 40/35 Hz: a narrow curve (trials: 0.26, 0.36)
  removal_spread_bounds: [0.25, 0.75]  # SD/|mean| at 35 Hz (Table I: 0.27 / 0.56 = 0.48)
  lysis_spread_bounds: [0.10, 0.30]    # SD/|mean| of lysis (Table I: 0.032 / 0.17 = 0.19)
  steady_rate_tolerance: 0.25          # last / first 10 min within 25 % (Fig. 7: constant)

calibration:                      # the measurements only (config/calibration_targets_measured.yaml)
  duration_s: 2400.0              # the experiment's trials: 40 minutes (Table I)
  target_frequencies_hz: [20.0, 25.0, 35.0, 45.0, 50.0]
  target_removal_mm3_per_min: [0.0, 0.0, -0.56, 0.0, 0.0]  # Table I's 35 Hz mean; negligible
                                  # at <= 25 and >= 45 Hz; 30 / 40 Hz are predictions, never here
  target_step_out_hz: 67.3
  target_weights: [1.0, 1.0, 1.0, 1.0, 1.0]
  max_contact_stiffness_n_per_m: 20.0  # keeps the clot spring resolved: k / drag << 1 / dt
  # contact_model mechanisms: the fit of E, mu, sigma, eps_r stays in these physical ranges
  young_modulus_bounds_pa: [1.0e3, 1.0e4]          # whole-blood clots (docs/model.md)
  friction_bounds: [0.02, 0.5]                      # wet soft tissue / hydrogels
  removal_energy_bounds_j_per_m3: [1.0e3, 1.0e6]    # tau (eq. 11's balance) ... Gamma / 10 um
  surface_roughness_bounds_m: [2.0e-6, 50.0e-6]     # RBC (8 um) ... fibrin/RBC aggregates
  rubbing_film_gap_bounds_m: [2.0e-6, 50.0e-6]      # h_eff, fitted when the closure is on:
                                                    # the clot's roughness range (docs/model.md)
  max_evaluations: 200
  negligible_target_mm3_per_min: 0.025  # |rate| above this at the zero targets is penalised
  negligible_weight: 100.0              # (half the validation's "negligible" 0.05)
  peak_weight: 30.0                     # frequencies beyond validation.peak_tolerance_hz of the
                                        # peak removing faster than it
  peak_margin_fraction: 0.03            # ... or slower by less than 3 %
  search_points: 0                      # global stage: Halton starting points before the simplex
