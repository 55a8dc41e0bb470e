# Closed loop (issue 13): the rate_controller seeks the frequency of fastest removal from the
# camera alone, starting at 25 Hz within the paper's effective band (20-45 Hz), then the
# protocol holds the optimum it found: the controller is switched off and the driver's set
# point is the controller's last estimated_optimum_hz (/controller/state). Saline at 10 ml/h
# as in the paper. Needs /rate_controller (sim_node runs it once it exists).
name: closed_loop_seek_hold
description: Seek the fastest-removal frequency (at most 15 min), then hold it for 20 min.
steps:
  - kind: set_pump
    name: saline at 10 ml/h
    agent: saline
    flow_rate_ml_per_h: 10.0
    running: true
  - kind: set_magnets
    name: start at 25 Hz
    frequency_hz: 25.0
    enabled: true
  - kind: set_controller
    name: seek
    min_frequency_hz: 20.0
    max_frequency_hz: 45.0
    control_mode: seek
  - kind: wait_converged
    name: until converged
    timeout_s: 900.0
    on_timeout: fail
  - kind: set_controller
    name: controller off
    control_mode: 'off'
  - kind: set_magnets
    name: hold the optimum
    frequency_hz: {controller_state: estimated_optimum_hz}
  - kind: wait
    name: hold for 20 minutes
    duration_s: 1200.0
