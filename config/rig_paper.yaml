# clot_ros rig model "paper": the paper's own simulation model (Khalil et al., eqs. 11-16: the
# tail tip against the clot), calibrated on its simulated 8-s removal curve (Fig. 4, -0.834
# mm^3/min at 35 Hz) and the measured step-out. A reproduction of the paper's model, not the
# twin's target: over the experiment's 40-minute trials its curve is too wide (docs/model.md,
# "Physics v3"). An overlay: only the keys that differ from rig.yaml.
# Values marked "calibrated" in rig.yaml's "contact_model paper only" block are its fit:
#   clot-ros calibrate --config config/rig_paper.yaml --trials 6
extends: rig.yaml

clot:
  contact_model: paper            # the tail tip of eqs. 11-16
  front_x_m: 0.0260115            # clot front position along x (calibrated placement)
  removal_sigma: 0.5              # psi of eq. 18, assumption

variability:
  stiffness_cv: 0.1               # assumption
  damping_cv: 0.03                # chi1: assumption
  removal_cv: 0.3                 # kappa: assumption
  strength_cv: 0.0                # tau: fixed (paper III)

averaging:
  settle_turns: 4                 # full turns after each jump before measuring

calibration:                      # the paper's simulated curve (Fig. 4), 8-s trials
  duration_s: 8.0
  target_frequencies_hz: [20.0, 25.0, 30.0, 35.0, 40.0, 45.0, 50.0]
  target_removal_mm3_per_min: [0.0, 0.0, -0.230, -0.834, -0.315, 0.0, 0.0]
  target_step_out_hz: 67.3
  target_weights: [1.0, 1.0, 1.0, 1.0, 3.0, 3.0, 3.0]  # 40 Hz and "negligible" >= 45 Hz weighted up
