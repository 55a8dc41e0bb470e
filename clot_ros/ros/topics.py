"""Topic names of the rig (../shared/INTERFACE.md, "Topics"), with their message types.

One table (:data:`RIG_TOPICS`): name, type, QoS kind, publishing nodes and period in ticks,
read by the publishers, the recorder, the replay node, the Foxglove bridge, the offline loop
and the generated reference (docs/topics.md: ``python -m clot_ros.ros.topics > docs/topics.md``;
``test/ros/test_topic_table.py`` fails when it drifts).
``/clot/shape`` and the top camera's two topics are clot_ros's own additions (see
:mod:`clot_ros.ros.messages`). Plain names: offline tools import this without rclpy.

The names below are the rig's names in the default namespace (what a log of a rig without a
namespace holds). Nodes create their publishers and subscriptions with :func:`relative` names,
resolved in the node's namespace (``-r __ns:=/rigA``: ``/rigA/robot/pose``), except the
:data:`GLOBAL_TOPICS`: simulated time, diagnostics and parameter events are domain-wide.

TF moves with the namespace (namespaced TF, the multi-robot practice of ROS 2's navigation
stack; no frame prefix): a rig in ``/rigA`` broadcasts on ``/rigA/tf`` and ``/rigA/tf_static``
with the same frame names as every rig, so two rigs side by side never mix their trees and each
rig's log holds its own TF only. A rig in the default namespace keeps ``/tf`` and
``/tf_static``; a TF tool for a namespaced rig is remapped to it (``rviz2 --ros-args -r
/tf:=/rigA/tf -r /tf_static:=/rigA/tf_static``).
"""

from dataclasses import dataclass

from clot_ros.rig import frames
from clot_ros.rig.lockstep import TICK_HZ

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
# Whether the robot has stepped out (lost the rotating field): robot_sim's typed signal.
ROBOT_STEPPED_OUT = '/robot/stepped_out'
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
# The protocol node's step records; the rate_controller's state (read by protocols).
PROTOCOL_STEP = '/protocol/step'
CONTROLLER_STATE = '/controller/state'
# TF (tf2_ros's topic names) and the rig's URDF (clot_ros.rig.frames, clot_ros.ros.tf).
TF = '/tf'
TF_STATIC = '/tf_static'
ROBOT_DESCRIPTION = '/robot_description'

PARAMETER_EVENTS = '/parameter_events'
# Domain-wide names: not moved by a node's namespace (one rig, one /clock, per ROS domain).
# TF is not among them: it moves with the namespace (module docstring).
GLOBAL_TOPICS = frozenset((CLOCK, DIAGNOSTICS, PARAMETER_EVENTS))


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


# QoS kinds of the table (the profiles: clot_ros.ros.qos).
STATE = 'state'  # simulated state streams: reliable, volatile, depth 50
RELIABLE = 'reliable'  # one message per event (commands, images, /clock, /diagnostics)
LATCHED = 'latched'  # a description late joiners need at once: transient local, depth 1
TF_KIND = 'tf'  # /tf as tf2_ros broadcasts it (depth 100)
QOS_KINDS = (STATE, RELIABLE, LATCHED, TF_KIND)


@dataclass(frozen=True)
class TopicSpec:
    """One rig topic: its name, type, QoS kind, publishing nodes and period.

    ``every_ticks``: the period in ticks of simulated time (TICK_HZ a second); None for a
    topic published on events (a command, a change, a camera frame, once).
    """

    name: str
    type_name: str
    qos: str
    publishers: tuple[str, ...]
    every_ticks: int | None
    rate: str  # the period as the docs state it

    @property
    def rate_hz(self) -> float | None:
        return None if self.every_ticks is None else TICK_HZ / self.every_ticks


_DRIVER, _PUMP, _SIM = ('magnet_driver',), ('syringe_pump',), ('robot_sim',)
_CAMERA, _CONTROLLER = ('virtual_camera',), ('rate_controller',)
_EVERY_TICK = 1
_10_HZ, _2_HZ, _1_HZ = TICK_HZ // 10, TICK_HZ // 2, TICK_HZ

# Every topic of the rig, in the order of the contract: the one table that the nodes'
# publishers and subscriptions, the recorder, the Foxglove bridge, the offline loop
# (clot_ros.rig.offline) and docs/topics.md read.
RIG_TOPICS: tuple[TopicSpec, ...] = (
    TopicSpec(CLOCK, 'rosgraph_msgs/msg/Clock', RELIABLE, _SIM, _EVERY_TICK, 'every tick'),
    TopicSpec(MAGNETS_FREQUENCY, 'std_msgs/msg/Float64', STATE, _DRIVER, _10_HZ,
              '10 Hz and on a change of set point'),
    TopicSpec(MAGNETS_JOINT_STATES, 'sensor_msgs/msg/JointState', STATE, _DRIVER, _EVERY_TICK,
              'every tick'),
    TopicSpec(MAGNETS_FIELD, 'geometry_msgs/msg/Vector3Stamped', STATE, _DRIVER, _10_HZ,
              '10 Hz'),
    TopicSpec(PUMP_CMD_FLOW_RATE, 'std_msgs/msg/Float64', RELIABLE, ('foxglove_bridge',),
              None, 'on command (users, Foxglove)'),
    TopicSpec(PUMP_FLOW_RATE, 'std_msgs/msg/Float64', STATE, _PUMP, _EVERY_TICK, 'every tick'),
    TopicSpec(PUMP_LYTIC_CONCENTRATION, 'std_msgs/msg/Float64', STATE, _PUMP, _EVERY_TICK,
              'every tick'),
    TopicSpec(ROBOT_POSE, 'geometry_msgs/msg/PoseStamped', STATE, _SIM, _EVERY_TICK,
              'every tick'),
    TopicSpec(ROBOT_TWIST, 'geometry_msgs/msg/TwistStamped', STATE, _SIM, _EVERY_TICK,
              'every tick'),
    TopicSpec(ROBOT_MAGNETIC_WRENCH, 'geometry_msgs/msg/WrenchStamped', STATE, _SIM,
              _EVERY_TICK, 'every tick'),
    TopicSpec(ROBOT_CONTACT_WRENCH, 'geometry_msgs/msg/WrenchStamped', STATE, _SIM,
              _EVERY_TICK, 'every tick'),
    TopicSpec(ROBOT_STEPPED_OUT, 'std_msgs/msg/Bool', STATE, _SIM, _1_HZ,
              '1 Hz (with its diagnostics) and at the end'),
    TopicSpec(CLOT_VOLUME, 'std_msgs/msg/Float64', STATE, _SIM, _10_HZ, '10 Hz'),
    TopicSpec(CLOT_REMOVAL_RATE, 'std_msgs/msg/Float64', STATE, _SIM, _10_HZ, '10 Hz'),
    TopicSpec(CLOT_SHAPE, 'sensor_msgs/msg/PointCloud2', LATCHED, _SIM, _2_HZ, '2 Hz'),
    TopicSpec(RIG_MARKERS, 'visualization_msgs/msg/MarkerArray', LATCHED, _SIM, _2_HZ, '2 Hz'),
    TopicSpec(CAMERA_IMAGE, 'sensor_msgs/msg/Image', RELIABLE, _CAMERA, None,
              'every frame (frame_rate_hz)'),
    TopicSpec(CAMERA_INFO, 'sensor_msgs/msg/CameraInfo', LATCHED, _CAMERA, None,
              'every frame (frame_rate_hz)'),
    TopicSpec(CAMERA_TOP_IMAGE, 'sensor_msgs/msg/Image', RELIABLE, _CAMERA, None,
              'every frame (frame_rate_hz)'),
    TopicSpec(CAMERA_TOP_INFO, 'sensor_msgs/msg/CameraInfo', LATCHED, _CAMERA, None,
              'every frame (frame_rate_hz)'),
    TopicSpec(CAMERA_VOLUME, 'std_msgs/msg/Float64', STATE, _CAMERA, None,
              'every frame, once calibrated'),
    TopicSpec(CAMERA_REMOVAL_RATE, 'std_msgs/msg/Float64', STATE, _CAMERA, None,
              'every rate_period_s'),
    TopicSpec(DIAGNOSTICS, 'diagnostic_msgs/msg/DiagnosticArray', RELIABLE,
              ('magnet_driver', 'syringe_pump', 'robot_sim', 'virtual_camera', 'recorder',
               'foxglove_bridge', 'rate_controller'), _1_HZ,
              '1 Hz per node, and at once on a problem'),
    TopicSpec(PROTOCOL_STEP, 'diagnostic_msgs/msg/DiagnosticArray', STATE, ('protocol',), None,
              'at each protocol step'),
    TopicSpec(TF, 'tf2_msgs/msg/TFMessage', TF_KIND, _SIM, _EVERY_TICK, 'every tick'),
    TopicSpec(TF_STATIC, 'tf2_msgs/msg/TFMessage', LATCHED, ('robot_sim', 'virtual_camera'),
              None, 'once, and when the camera ROI changes'),
    TopicSpec(ROBOT_DESCRIPTION, 'std_msgs/msg/String', LATCHED, _SIM, None, 'once'),
    TopicSpec(MAGNETS_CMD_FREQUENCY, 'std_msgs/msg/Float64', RELIABLE,
              ('rate_controller', 'foxglove_bridge'), None,
              'on command (rate_controller, users, Foxglove)'),
    TopicSpec(CONTROLLER_STATE, 'diagnostic_msgs/msg/DiagnosticArray', RELIABLE, _CONTROLLER,
              None, 'every update_period_s'),
)
TOPICS: dict[str, TopicSpec] = {spec.name: spec for spec in RIG_TOPICS}
# topic -> ROS type name, in the order of the contract.
RIG_TOPIC_TYPES: dict[str, str] = {spec.name: spec.type_name for spec in RIG_TOPICS}


def every_ticks(name: str) -> int:
    """Return the period in ticks of the periodic rig topic ``name``."""
    period = TOPICS[name].every_ticks
    if period is None:
        raise ValueError(f'{name} is not published periodically')
    return period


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


# What each QoS kind is, as docs/topics.md states it (test_topic_table checks the profiles).
QOS_TEXT = {STATE: 'reliable, volatile, depth 50',
            RELIABLE: 'reliable, volatile, depth 10',
            LATCHED: 'reliable, transient local, depth 1',
            TF_KIND: 'reliable, volatile, depth 100'}


def reference_markdown() -> str:
    """Return docs/topics.md: the rig table as a Markdown page."""
    lines = ['# Rig topics', '',
             'Generated from `clot_ros/ros/topics.py` (`RIG_TOPICS`) by',
             '`python -m clot_ros.ros.topics > docs/topics.md`; `test/ros/test_topic_table.py`',
             'fails when this page and the table differ. Names are those of a rig in the default',
             "namespace; every topic but `/clock`, `/diagnostics` moves with a node's namespace",
             '(`/tf`, `/tf_static` too: namespaced TF, the same frame names in every rig).', '',
             '| topic | type | QoS | published by | rate |', '|---|---|---|---|---|']
    for spec in RIG_TOPICS:
        lines.append(f'| `{spec.name}` | `{spec.type_name}` | {spec.qos} ({QOS_TEXT[spec.qos]}) '
                     f'| {", ".join(spec.publishers)} | {spec.rate} |')
    return '\n'.join(lines) + '\n'


if __name__ == '__main__':
    print(reference_markdown(), end='')
