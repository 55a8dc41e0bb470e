"""QoS profiles of the rig's streams: each topic's is its kind in the rig table (``of``).

The kinds are named in :data:`clot_ros.ros.topics.RIG_TOPICS` (plain strings, no rclpy); this
module turns them into rclpy profiles, so that publishers, subscriptions, the recorder and the
Foxglove bridge agree.
"""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from clot_ros.ros import topics

# Queue depth of subscriptions that must not lose a burst: robot_sim's inputs during a fast
# replay, the recorder's topics while the rig runs as fast as it can in the same process.
DEEP_QUEUE_DEPTH = 1000

# Simulated state streams (pose, twist, wrenches, frequencies, volumes, pump values). Reliable
# so that a recorder in the same process loses nothing at full speed; volatile like a sensor.
STATE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)
# Everything else that is sent once per event: user commands (/pump/cmd_flow_rate_ml_per_h),
# camera images (a log of a simulated rig should hold every frame), /clock (as gazebo and
# rosbag2 publish it; rclpy's TimeSource subscribes best effort, depth 1) and /diagnostics.
RELIABLE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
# Slowly changing description of the scene that late joiners need at once
# (/rig/markers, /clot/shape, /camera/camera_info): latched.
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
# robot_sim's inputs (joint states, pump values): reliable, deep (a fast replay is never
# overwritten).
INPUT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=DEEP_QUEUE_DEPTH,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)
# tf2_ros.TransformBroadcaster's default: QoSProfile(depth=100).
TF_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                    reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.VOLATILE)

PROFILES: dict[str, QoSProfile] = {topics.STATE: STATE_QOS, topics.RELIABLE: RELIABLE_QOS,
                                   topics.LATCHED: LATCHED_QOS, topics.TF_KIND: TF_QOS}


def of(name: str) -> QoSProfile:
    """Return the QoS profile of rig topic ``name`` (its kind in the rig table)."""
    return PROFILES[topics.TOPICS[name].qos]
