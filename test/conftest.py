"""Settings of every test process: DDS on this host only, a ROS domain of its own.

The default ``ROS_DOMAIN_ID`` of this process (what a node or a child process without an
explicit domain uses) is reserved for it (:mod:`ros_domains`); modules that start nodes take
further domains of their own with :func:`ros_domains.reserve_domain`.
"""

import os
import warnings

from ros_domains import reserve_domain

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ['ROS_DOMAIN_ID'] = str(reserve_domain())

with warnings.catch_warnings():
    # rosidl_generator_py imports lark, which imports the deprecated sre_parse, the first time
    # a message type's support is loaded outside rclpy (pytest.ini makes warnings errors).
    warnings.simplefilter('ignore', DeprecationWarning)
    import rosidl_generator_py  # noqa: F401
