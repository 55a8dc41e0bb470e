"""The paper's figures (Khalil et al., /work/shared/paper/), each declared once.

Three kinds of number, kept apart because only the first may be fitted:

- measurements with their statistics (Table I, Section III): what the twin calibrates on;
- representative single trials (Figs. 6-8): what the twin predicts (30 and 40 Hz) or
  reproduces as one draw (35 Hz), never fitted;
- the paper's own 8-second simulation (Fig. 4, Section II): what the ``paper`` contact model
  reproduces, not a measurement.

Every command, bench and test takes the paper's numbers from here.
"""

# ---- the rig (Section III) ------------------------------------------------------------------
MEAN_FIELD_T = 5.5e-3                 # "the resultant magnetic field at the robot"
STEP_OUT_HZ = 67.3                    # measured step-out of the free robot
SWIM_FREQUENCY_HZ = 35.0              # the swimming speed below is measured at this frequency
SWIM_SPEED_M_PER_S = 15e-3
FLOW_RATE_ML_PER_H = 10.0             # every trial
TRIAL_DURATION_S = 2400.0             # the experiment's trials: 40 minutes
INITIAL_VOLUME_MM3 = 94.24            # Table I's v0

# ---- measurements with statistics (Table I, n = 6 each) -------------------------------------
RUBBING_FREQUENCY_HZ = 35.0
RUBBING_MEAN_MM3_PER_MIN = -0.56
RUBBING_SD_MM3_PER_MIN = 0.27
LYSIS_MEAN_MM3_PER_MIN = -0.17
LYSIS_SD_MM3_PER_MIN = 0.032
TABLE_I_TRIALS = 6
# v(t_f) / v0 after 40 min; these do not follow from the rates above (1 - 0.56 x 40 / 94.24
# = 0.762, 1 - 0.17 x 40 / 94.24 = 0.928): reported beside the model's, never fitted
RUBBING_VOLUME_RATIO = 0.85
RUBBING_VOLUME_RATIO_SD = 0.042
LYSIS_VOLUME_RATIO = 0.94
LYSIS_VOLUME_RATIO_SD = 0.011
# "almost negligible at frequencies below 20 Hz", "at and above 45 Hz ... negligible"
NEGLIGIBLE_AT_OR_BELOW_HZ = 20.0
NEGLIGIBLE_AT_OR_ABOVE_HZ = 45.0
# "no significant difference ... between chemical lysis and rubbing at 20, 25, 30 and 45 Hz"
NOT_ABOVE_LYSIS_HZ = (20.0, 25.0, 30.0, 45.0)
PEAK_HZ = 35.0                        # "maximum removal rate is observed at 35 Hz"

# ---- representative single trials (Figs. 6-8): predictions, never targets --------------------
REPRESENTATIVE_TRIALS_MM3_PER_MIN = {30.0: -0.230, 35.0: -0.885, 40.0: -0.315}
REPRESENTATIVE_LYSIS_MM3_PER_MIN = -0.19    # Fig. 5 (94.24 -> 91.99 mm3 in 40 min)

# ---- the paper's own simulation (Fig. 4, Section II): 26 frequencies -------------------------
# The paper does not state its simulated duration; the ``paper`` contact model reproduces
# Fig. 4 with trials of this length (its calibration and pinned curves, docs/model.md).
SIMULATION_TRIAL_S = 8.0
SIMULATION_PEAK_HZ = 35.0
SIMULATION_PEAK_MM3_PER_MIN = -0.834
