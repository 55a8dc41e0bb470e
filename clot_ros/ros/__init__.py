"""The one place that knows rclpy's conventions and quirks; the nodes are wiring on top of it.

- :mod:`~clot_ros.ros.runner`: the ``main()`` of every executable (signals, exit codes,
  one-line start-up errors, the EventsExecutor);
- :mod:`~clot_ros.ros.parameters`: ROS parameters derived from the settings schema;
- :mod:`~clot_ros.ros.qos`, :mod:`~clot_ros.ros.topics`: the rig's QoS profiles and topics;
- :mod:`~clot_ros.ros.messages`: message builders and readers (clot shape, markers, camera
  info, images, stamps);
- :mod:`~clot_ros.ros.cdr`: serialised-message templates and readers (the 50 Hz fast path);
- :mod:`~clot_ros.ros.rclpy_internals`: every use of a private rclpy attribute.

Importing this package imports no rclpy (``topics`` is plain names, used by offline tools).
"""
