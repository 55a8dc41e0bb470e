# The paper's Group 1 (Section III-A, Fig. 5, Table I): chemical lysis with the full dose of
# streptokinase, 1,500,000 IU, at 10 ml/h for 40 minutes, no rubbing. The pump model holds
# dose_iu in a syringe of syringe_volume_ml, so the delivered concentration is
# 1.5e6 IU / 10 ml = 150,000 IU/ml (the paper: "10 ml of Streptokinase is usually given
# intravenously in a 1-hour infusion"); setting syringe_volume_ml puts in a full syringe.
# 40 minutes at 10 ml/h deliver 6.67 ml, i.e. 1.0e6 IU of the dose. Paper: -0.17 +/- 0.032
# mm3/min, v(tf)/v0 = 0.94 +/- 0.011.
name: lysis_streptokinase
description: Lysis with streptokinase 1,500,000 IU in 10 ml at 10 ml/h for 40 min (Fig. 5).
steps:
  - kind: set_magnets
    name: magnets off
    enabled: false
  - kind: set_pump
    name: full dose of streptokinase
    agent: streptokinase
    dose_iu: 1500000.0
    syringe_volume_ml: 10.0
    flow_rate_ml_per_h: 10.0
    running: true
  - kind: wait
    name: 40 minutes of lysis
    duration_s: 2400.0
