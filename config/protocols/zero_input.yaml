# The paper's zero-input response (Section III, Fig. 7): no rubbing, no lytic agent. The
# magnets are off and saline flows at 10 ml/h, as in every trial of the paper ("All
# experimental trials are done in the presence of a flow rate of 10 ml/hr"), for the 40
# minutes of its other trials (Table I). The clot's volume should not change.
name: zero_input
description: Zero-input response, magnets off, saline at 10 ml/h, 40 min (Fig. 7).
steps:
  - kind: set_magnets
    name: magnets off
    enabled: false
  - kind: set_pump
    name: saline at 10 ml/h
    agent: saline
    flow_rate_ml_per_h: 10.0
    running: true
  - kind: wait
    name: 40 minutes
    duration_s: 2400.0
