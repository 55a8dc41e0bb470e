"""Topic names of the rig (../shared/INTERFACE.md, "Topics"), with their message types.

One table shared by the publishers, the recorder's default topic list and the replay node.
``/clot/shape`` and the top camera's two topics are clot_ros's own additions (see
:mod:`clot_ros.ros.messages`). Plain names: offline tools import this without rclpy.

The names below are the rig's names in the default namespace (what a log of a rig without a
namespace holds). Nodes create their publishers and subscriptions with :func:`relative` names,
resolved in the node's namespace (``-r __ns:=/rigA``: ``/rigA/robot/pose``), except the
:data:`GLOBAL_TOPICS`: simulated time, TF, diagnostics and parameter events are domain-wide.
"""

from clot_ros.rig import frames

CLOCK = '/clock'
MAGNETS_FREQUENCY = '/magnets/frequency_hz'
MAGNETS_JOINT_STATES = '/magnets/joint_states'
MAGNETS_FIELD = '/magnets/field'
PUMP_CMD_FLOW_RATE = '/pump/cmd_flow_rate_ml_per_h'
MAGNETS_CMD_FREQUENCY = '/magnets/cmd_frequency_hz'  # rate_controller, Foxglove -> magnet_driver
PUMP_FLOW_RATE = '/pump/flow_rate_ml_per_h'
PUMP_LYTIC_CONCENTRATION = '/pump/lytic_concentration_iu_per_ml'
ROBOT_POSE = '/robot/pose'
ROBOT_TWIST = '/robot/twist'
ROBOT_MAGNETIC_WRENCH = '/robot/magnetic_wrench'
ROBOT_CONTACT_WRENCH = '/robot/contact_wrench'
CLOT_VOLUME = '/clot/volume_mm3'
CLOT_REMOVAL_RATE = '/clot/removal_rate_mm3_per_min'
CLOT_SHAPE = '/clot/shape'
RIG_MARKERS = '/rig/markers'
CAMERA_IMAGE = '/camera/image_raw'
CAMERA_INFO = '/camera/camera_info'
CAMERA_TOP_IMAGE = '/camera/top/image_raw'
CAMERA_TOP_INFO = '/camera/top/camera_info'
CAMERA_VOLUME = '/camera/volume_mm3'
CAMERA_REMOVAL_RATE = '/camera/removal_rate_mm3_per_min'
DIAGNOSTICS = '/diagnostics'
# issue 13: the protocol node's step records; the rate_controller's state (read by protocols).
PROTOCOL_STEP = '/protocol/step'
CONTROLLER_STATE = '/controller/state'
# TF (tf2_ros's topic names) and the rig's URDF (clot_ros.rig.frames, clot_ros.ros.tf).
TF = '/tf'
TF_STATIC = '/tf_static'
ROBOT_DESCRIPTION = '/robot_description'

PARAMETER_EVENTS = '/parameter_events'
# Domain-wide names: not moved by a node's namespace (one rig, one /clock, per ROS domain).
GLOBAL_TOPICS = frozenset((CLOCK, DIAGNOSTICS, '/tf', '/tf_static', PARAMETER_EVENTS))


def relative(name: str) -> str:
    """Return the name a node creates for rig topic ``name``: relative unless global."""
    return name if name in GLOBAL_TOPICS else name.lstrip('/')


def in_namespace(name: str, namespace: str) -> str:
    """Return the resolved name of rig topic ``name`` for a node in ``namespace``."""
    if name in GLOBAL_TOPICS or namespace in ('', '/'):
        return name
    return namespace.rstrip('/') + '/' + name.lstrip('/')


def rig_name(resolved: str, namespace: str) -> str:
    """Return the rig topic of a name resolved in ``namespace`` (the inverse of in_namespace)."""
    prefix = namespace.rstrip('/')
    if prefix and resolved.startswith(prefix + '/') and resolved not in GLOBAL_TOPICS:
        return resolved[len(prefix):]
    return resolved


# topic -> ROS type name, in the order of the contract.
RIG_TOPIC_TYPES: dict[str, str] = {
    CLOCK: 'rosgraph_msgs/msg/Clock',
    MAGNETS_FREQUENCY: 'std_msgs/msg/Float64',
    MAGNETS_JOINT_STATES: 'sensor_msgs/msg/JointState',
    MAGNETS_FIELD: 'geometry_msgs/msg/Vector3Stamped',
    PUMP_CMD_FLOW_RATE: 'std_msgs/msg/Float64',
    PUMP_FLOW_RATE: 'std_msgs/msg/Float64',
    PUMP_LYTIC_CONCENTRATION: 'std_msgs/msg/Float64',
    ROBOT_POSE: 'geometry_msgs/msg/PoseStamped',
    ROBOT_TWIST: 'geometry_msgs/msg/TwistStamped',
    ROBOT_MAGNETIC_WRENCH: 'geometry_msgs/msg/WrenchStamped',
    ROBOT_CONTACT_WRENCH: 'geometry_msgs/msg/WrenchStamped',
    CLOT_VOLUME: 'std_msgs/msg/Float64',
    CLOT_REMOVAL_RATE: 'std_msgs/msg/Float64',
    CLOT_SHAPE: 'sensor_msgs/msg/PointCloud2',
    RIG_MARKERS: 'visualization_msgs/msg/MarkerArray',
    CAMERA_IMAGE: 'sensor_msgs/msg/Image',
    CAMERA_INFO: 'sensor_msgs/msg/CameraInfo',
    CAMERA_TOP_IMAGE: 'sensor_msgs/msg/Image',  # the top view (an addition): recorded too
    CAMERA_TOP_INFO: 'sensor_msgs/msg/CameraInfo',
    CAMERA_VOLUME: 'std_msgs/msg/Float64',
    CAMERA_REMOVAL_RATE: 'std_msgs/msg/Float64',
    DIAGNOSTICS: 'diagnostic_msgs/msg/DiagnosticArray',
    PROTOCOL_STEP: 'diagnostic_msgs/msg/DiagnosticArray',
    TF: 'tf2_msgs/msg/TFMessage',
    TF_STATIC: 'tf2_msgs/msg/TFMessage',
    ROBOT_DESCRIPTION: 'std_msgs/msg/String',
    MAGNETS_CMD_FREQUENCY: 'std_msgs/msg/Float64',
    CONTROLLER_STATE: 'diagnostic_msgs/msg/DiagnosticArray',
}

# The inputs of a run: replaying only these into a fresh robot_sim re-simulates the run.
INPUT_TOPICS = (MAGNETS_FREQUENCY, MAGNETS_JOINT_STATES, PUMP_FLOW_RATE,
                PUMP_LYTIC_CONCENTRATION)
# The frame of every stamped rig message (x along the catheter axis, origin between the
# magnets), and the cameras' optical frames.
FRAME_ID = frames.CATHETER_FRAME
# The joints of /magnets/joint_states: the two magnets, turning in sync.
MAGNET_JOINT_NAMES = frames.MAGNET_NAMES
CAMERA_SIDE_OPTICAL_FRAME = frames.CAMERA_OPTICAL_FRAMES['side']
CAMERA_TOP_OPTICAL_FRAME = frames.CAMERA_OPTICAL_FRAMES['top']
