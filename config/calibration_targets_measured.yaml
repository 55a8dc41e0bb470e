# Removal targets of `clot-ros calibrate --targets` from the paper's measurements only
# (clot_ros/physics/paper.py): Table I's 35 Hz mean over n = 6 clots of 40-minute trials,
# and the negligible removal at and below 25 Hz and at and above 45 Hz (Section III, Figs. 8a,
# b, f; the paper finds 25 Hz not significantly different from lysis). Fit with 40-minute
# trials on the calibration clots:
#   clot-ros calibrate --config RIG_YAML --targets config/calibration_targets_measured.yaml \
#       --trials 6 --duration-s 2400
# Not here, on purpose: 30 and 40 Hz (-0.230, -0.315: single representative trials, Fig. 8c-e)
# are predictions that `clot-ros validate` compares with, never targets; -0.834 at 35 Hz is the
# paper's own 8-s simulation (Fig. 4), what config/rig.yaml's `paper` contact model
# reproduces, not a measurement; -0.885 is one trial (Fig. 6). Table I's spread (0.27 / 0.56)
# and the lysis rate (-0.17 +- 0.032) are set by the clot-to-clot variability and the lysis
# section of the config (docs/model.md), and checked by `validate`.
frequencies_hz: [20.0, 25.0, 35.0, 45.0, 50.0]
removal_rate_mm3_per_min: [0.0, 0.0, -0.56, 0.0, 0.0]
weights: [1.0, 1.0, 1.0, 1.0, 1.0]
step_out_hz: 67.3
