"""A development aid: a small stand-in for ros2cli on machines with only the PyPI ROS wheels.

``make venv`` installs it as ``.venv/bin/ros2`` (``python -m clot_ros.ros2cli_standin
--install DIR``). It implements ``ros2 run``, ``param set/get/list`` and ``topic list/echo``
with ros2cli's arguments and output, and hands over to the real ``ros2`` whenever ros2cli is
importable. Not part of the rig: nothing else in clot_ros imports it.
"""
