"""The rig's devices and simulated time, as plain Python (no rclpy).

- :mod:`~clot_ros.rig.devices`: the magnet motor controller and the syringe pump;
- :mod:`~clot_ros.rig.lockstep`: the tick, and robot_sim's lock-step with its inputs
  (:class:`~clot_ros.rig.lockstep.LockstepScheduler`, with an injected clock);
- :mod:`~clot_ros.rig.scene`: what ``/rig/markers`` draws (catheter, clot, robot, field).
"""
