"""Virtual camera of the rig: rendering, segmentation, volume and removal-rate estimation.

Pure numpy/scipy modules (no rclpy); the node is :mod:`clot_ros.nodes.virtual_camera_node`.
"""
