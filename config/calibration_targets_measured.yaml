# Removal targets of `clot-ros calibrate --targets` used for config/rig_mechanisms.yaml (the
# mechanisms model of the clot contact): the paper's measured rates (Section III, Fig. 8: 30
# and 40 Hz; 35 Hz: its simulation, Fig. 4). The "negligible" removal at <= 20 Hz and >= 45 Hz
# is checked by `validate`, not fitted: no curve of the mechanisms with parameters in their
# physical ranges is as narrow as the paper's (docs/model.md, "Where the paper's mechanisms
# cannot reach ...").
frequencies_hz: [30.0, 35.0, 40.0]
removal_rate_mm3_per_min: [-0.230, -0.834, -0.315]
weights: [1.0, 1.0, 1.0]
step_out_hz: 67.3
