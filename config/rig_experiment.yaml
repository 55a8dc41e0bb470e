# clot_ros rig model "experiment envelope" (physics v3, issue 21): the mechanisms model
# (config/rig_mechanisms.yaml: contact nodes, fretting wear above the clot's strength) with the
# rubbing-film closure on, calibrated against the paper's *experiment* (40-minute trials,
# Table I's 35 Hz mean, negligible removal at <= 25 and >= 45 Hz), never against 30 / 40 Hz
# (predictions). A grey-box model: each closure is a named assumption beyond the paper
# (docs/model.md, "Physics v3"). An overlay: only the keys that differ from its base.
extends: rig_mechanisms.yaml

clot:
  # onset: the contact-stress threshold of the fretting wear (mu phi_s p > tau) reached by the
  # helix's own thrust; these three set where (docs/model.md, "Physics v3: calibration")
  young_modulus_pa: 6000.0        # calibrated within [1, 10] kPa
  friction_coefficient: 0.1       # calibrated within [0.02, 0.5]
  surface_roughness_m: 50.0e-6    # calibrated, at the upper bound of [2, 50] um
  removal_sigma: 20.0             # psi of eq. 18 uniform: the worn volume spread evenly over
                                  # the front (the robot wanders); 2.0's 12 % deeper centre fed
                                  # back into a bowl and the 40-min rate rose ~40 % (docs)
  removal_energy_j_per_m3: 1132.0  # calibrated within [1e3, 1e6]: the 35 Hz mean of seeds 0-5
  # closure: the head-clot film while rubbing, pi mu a_h^4 Omega / (2 h_eff): the rubbing
  # step-out (docs/model.md, "Physics v3: closures")
  rubbing_film_gap_m: 11.3e-6     # calibrated within [2, 50] um

averaging:
  settle_turns: 16                # near the cliff the rubbing robot needs ~16 turns to re-lock
                                  # after a jump (4: 38 Hz 7 % below full integration; docs)
