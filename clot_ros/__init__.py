"""clot_ros: a ROS 2 digital twin of a magnetic rig that rubs blood clots with a helical robot."""

__version__ = '0.1.0'
