"""Pure numpy/scipy/numba physics of the rig. Nothing in this package imports rclpy."""
