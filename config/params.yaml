# Default parameters of the rig's nodes (ros2 launch clot_ros rig.launch.py uses this file;
# sim_node takes the same with --ros-args --params-file config/params.yaml).
# Ranges, units and meaning: README.md "Nodes" and ../shared/INTERFACE.md.
# magnet_distance_m is left out on purpose: its default is the calibrated distance of
# config/rig.yaml (mean |B| of 5.5 mT at the origin); set it here to override it.
# Keys are /**/<node>: they apply in any namespace (rig.launch.py namespace:=rigA, -r __ns:=...).
/**/magnet_driver:
  ros__parameters:
    frequency_hz: 35.0        # set point (Hz), [-100, 100], sign = direction
    ramp_hz_per_s: 20.0       # [0, 1000], 0 = step change
    enabled: true

/**/syringe_pump:
  ros__parameters:
    flow_rate_ml_per_h: 10.0  # [0, 500]; the paper's trials all ran at 10 ml/h
    agent: saline             # saline | streptokinase
    running: true
    syringe_volume_ml: 10.0   # (0, 60]
    dose_iu: 1500000.0        # streptokinase in a full syringe (the paper's full dose)

/**/robot_sim:
  ros__parameters:
    real_time_factor: 1.0     # [0, 1e6], 0 = as fast as possible
    duration_s: 0.0           # simulated seconds, 0 = until shut down
    seed: 0
    input_timeout_s: 2.0      # wall seconds to wait for an input of a tick
    wait_for_timeout_s: 60.0  # wall seconds to wait for the wait_for nodes (the launch file's)

/**/recorder:
  ros__parameters:
    output_dir: runs

/**/rate_controller:
  ros__parameters:
    control_mode: 'off'       # off | seek | track (README "rate_controller")
    target_rate_mm3_per_min: -0.4  # track's target, negative = shrinking
    min_frequency_hz: 20.0
    max_frequency_hz: 50.0
    stop_at_volume_ratio: 0.0  # 0 = never stop
