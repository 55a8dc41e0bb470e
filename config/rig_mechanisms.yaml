# clot_ros rig model "mechanisms": the pure mechanisms prediction (physics v2, issue 10): contact
# nodes along the helix wire and the head's face (Winkler stiffness from the clot's modulus E,
# Kelvin-Voigt damper, Coulomb friction with a mixed-lubrication solid share), fretting wear
# above the clot's strength tau and removal energy eps_r, with the closure of rig.yaml off. An
# overlay: only the keys that differ from rig.yaml. Sources: docs/model.md ("Physics v2").
# Values marked "calibrated" are the output of `clot-ros calibrate --config
# config/rig_mechanisms.yaml --targets config/calibration_targets_measured.yaml --trials 6`
# (8-s trials, 6-trial mean, seeds 0-5). Its removal curve is ~3x wider than the paper's
# (docs/model.md, "Where the paper's mechanisms cannot reach its numbers").
extends: rig.yaml

clot:
  young_modulus_pa: 2108.18  # calibrated within [1, 10] kPa (docs/model.md: clot moduli)
  friction_coefficient: 0.499998  # calibrated within [0.02, 0.5] (wet soft tissue, hydrogels)
  removal_energy_j_per_m3: 1737.15  # calibrated within [1e3, 1e6] (tau ... fracture energy / size)
  surface_roughness_m: 1.47819e-05  # calibrated within [2, 50] um (RBC size ... fibrin bundles)
  removal_sigma: 2.0              # psi of eq. 18: ~uniform (the robot wanders; docs/model.md)
  rubbing_film_gap_m: 0.0         # the closure off

variability:
  stiffness_cv: 0.1               # E: assumption

averaging:
  settle_turns: 4                 # full turns after each jump before measuring

calibration:
  duration_s: 8.0                 # its fit's trials
