"""Run logs: rosbag2-compatible MCAP files (writer, tolerant reader, message definitions).

Pure I/O, no Node: :mod:`clot_ros.nodes.recorder_node` and :mod:`clot_ros.nodes.replay_node`
are the ROS side, :mod:`clot_ros.commands.info` and :mod:`clot_ros.commands.report` the
offline side.
"""
