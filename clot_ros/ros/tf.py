"""TF the way tf2_ros broadcasts it: ``/tf``, ``/tf_static`` and ``/robot_description``.

The frames themselves are :mod:`clot_ros.rig.frames`; this module turns them into
tf2_msgs/TFMessage and publishes them with tf2_ros's QoS (geometry2 jazzy,
``tf2_ros_py``): ``/tf`` reliable, volatile, keep-last 100 (``TransformBroadcaster``);
``/tf_static`` reliable, transient local, keep-last 1 (``StaticTransformBroadcaster``; one
message holding every static transform of the node, sent again whole when one changes, so
that a late subscriber gets them all). ``/robot_description`` (std_msgs/String) is latched
like robot_state_publisher's.

tf2_msgs has no PyPI wheel: on a pip-only machine `make build` builds it
(``interfaces/tf2_msgs``); where it is missing anyway, :func:`tf_message_class` is None and
the nodes publish no TF (one warning).
"""

from collections.abc import Sequence
from typing import Any

from geometry_msgs.msg import TransformStamped
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from clot_ros.rig.frames import CATHETER_FRAME, ROBOT_FRAME, FrameTransform
from clot_ros.ros import topics
from clot_ros.ros.cdr import CdrTemplate
from clot_ros.ros.messages import time_msg
from clot_ros.ros.qos import LATCHED_QOS

# tf2_ros.StaticTransformBroadcaster's default (depth 1, transient local, reliable).
TF_STATIC_QOS = LATCHED_QOS
# tf2_ros.StaticListenerQoS: a subscriber keeps up to 100 latched messages, one per publisher
# of /tf_static (here robot_sim's and virtual_camera's), where depth 1 would keep only one.
TF_STATIC_LISTENER_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                                    reliability=ReliabilityPolicy.RELIABLE,
                                    durability=DurabilityPolicy.TRANSIENT_LOCAL)
MISSING_TF2_MSGS = ('tf2_msgs is not installed: no /tf and /tf_static (on a pip-only machine '
                    '`make build` builds it; then source install/setup.bash)')


def tf_message_class() -> Any | None:
    """Return tf2_msgs.msg.TFMessage, or None where tf2_msgs is not installed."""
    try:
        from tf2_msgs.msg import TFMessage
    except ImportError:
        return None
    return TFMessage


def transform_stamped(transform: FrameTransform, t_ns: int) -> TransformStamped:
    """Return the geometry_msgs/TransformStamped of ``transform`` stamped ``t_ns``."""
    msg = TransformStamped()
    msg.header.stamp = time_msg(t_ns)
    msg.header.frame_id = transform.parent
    msg.child_frame_id = transform.child
    t, q = msg.transform.translation, msg.transform.rotation
    t.x, t.y, t.z = transform.translation_m
    q.x, q.y, q.z, q.w = transform.rotation_xyzw
    return msg


def from_transform_stamped(msg: TransformStamped) -> FrameTransform:
    """Return the :class:`FrameTransform` of a geometry_msgs/TransformStamped."""
    t, q = msg.transform.translation, msg.transform.rotation
    return FrameTransform(msg.header.frame_id, msg.child_frame_id, (t.x, t.y, t.z),
                          (q.x, q.y, q.z, q.w))


def _set_robot_transform(msg: Any, v: Sequence[float]) -> None:
    tr = msg.transforms[0].transform
    t, q = tr.translation, tr.rotation
    t.x, t.y, t.z, q.x, q.y, q.z, q.w = v


def robot_tf_template() -> CdrTemplate | None:
    """Return the template of ``/tf``'s catheter → robot TFMessage (None: no tf2_msgs).

    ``pack(t_ns, (x, y, z, qx, qy, qz, qw))``; the stamp lies after the sequence length.
    """
    cls = tf_message_class()
    if cls is None:
        return None
    msg = cls(transforms=[transform_stamped(
        FrameTransform(CATHETER_FRAME, ROBOT_FRAME, (0.0, 0.0, 0.0)), 0)])
    return CdrTemplate(msg, _set_robot_transform, 7, stamp_offset=8)


class StaticFrames:
    """A node's ``/tf_static`` publisher: sends all of its static transforms in one message.

    :meth:`send` replaces transforms of the same child frame and publishes the whole set (as
    tf2_ros.StaticTransformBroadcaster does). Without tf2_msgs it sends nothing.
    """

    def __init__(self, node: Node) -> None:
        self._cls = tf_message_class()
        self._pub: Publisher | None = None
        self._transforms: dict[str, TransformStamped] = {}
        if self._cls is None:
            node.get_logger().warning(MISSING_TF2_MSGS)
        else:
            self._pub = node.create_publisher(self._cls, topics.relative(topics.TF_STATIC),
                                              TF_STATIC_QOS)

    @property
    def publisher(self) -> Publisher | None:
        return self._pub

    def send(self, transforms: Sequence[FrameTransform], t_ns: int) -> None:
        if self._pub is None or self._cls is None:
            return
        for transform in transforms:
            self._transforms[transform.child] = transform_stamped(transform, t_ns)
        self._pub.publish(self._cls(transforms=list(self._transforms.values())))


def create_robot_description_publisher(node: Node, urdf: str) -> Publisher:
    """Publish ``urdf`` once on latched ``/robot_description`` (std_msgs/String)."""
    pub = node.create_publisher(String, topics.relative(topics.ROBOT_DESCRIPTION), LATCHED_QOS)
    pub.publish(String(data=urdf))
    return pub
