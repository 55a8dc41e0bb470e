"""Protocols run by the rig: a YAML file of timed and conditional steps (no rclpy).

:mod:`~clot_ros.protocol.steps` the step types and the keys each takes,
:mod:`~clot_ros.protocol.parse` reads and validates a protocol file (one-line errors naming
the step and the key), :mod:`~clot_ros.protocol.sequencer` runs the steps against time and
the rig's observations. The ``protocol`` node (:mod:`clot_ros.nodes.protocol_node`) wires it
to the rig's parameter services.
"""
