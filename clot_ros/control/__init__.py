"""Closed-loop rubbing: the rate controller's logic (no rclpy), run by the node and offline."""

from clot_ros.control.controller import ControllerState, RateController

__all__ = ['ControllerState', 'RateController']
