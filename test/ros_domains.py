"""ROS domains for the tests: each module takes its own (clot_ros.ros.domains)."""

from clot_ros.ros.domains import reserve_domain

__all__ = ['reserve_domain']
