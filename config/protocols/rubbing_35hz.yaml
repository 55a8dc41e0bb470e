# The paper's Group 2 (Section III-B, Fig. 6, Table I): mechanical rubbing at 35 Hz against a
# flow of 10 ml/h of saline (phosphate buffered saline) for 40 minutes. Paper: -0.885 mm3/min
# in the representative trial, -0.56 +/- 0.27 mm3/min over 6 trials, v(tf)/v0 = 0.85.
name: rubbing_35hz
description: Rubbing at 35 Hz, saline at 10 ml/h, 40 min (Fig. 6, Table I).
steps:
  - kind: set_pump
    name: saline at 10 ml/h
    agent: saline
    flow_rate_ml_per_h: 10.0
    running: true
  - kind: set_magnets
    name: rub at 35 Hz
    frequency_hz: 35.0
    enabled: true
  - kind: wait
    name: 40 minutes of rubbing
    duration_s: 2400.0
