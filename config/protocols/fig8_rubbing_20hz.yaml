# One trial of the paper's Fig. 8 series (rubbing frequency 20-45 Hz, one fresh clot per
# frequency: run each file with its own -p seed:=N): rubbing at 20 Hz against 10 ml/h of
# saline for the 40 minutes of the paper's trials. Paper: negligible removal at <= 20 Hz and
# >= 45 Hz; -0.230, -0.885 and -0.315 mm3/min at 30, 35 and 40 Hz.
name: fig8_rubbing_20hz
description: Fig. 8 series, rubbing at 20 Hz, saline at 10 ml/h, 40 min.
steps:
  - kind: set_pump
    name: saline at 10 ml/h
    agent: saline
    flow_rate_ml_per_h: 10.0
    running: true
  - kind: set_magnets
    name: rub at 20 Hz
    frequency_hz: 20.0
    enabled: true
  - kind: wait
    name: 40 minutes of rubbing
    duration_s: 2400.0
