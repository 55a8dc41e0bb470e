"""Topic names of the rig (../shared/INTERFACE.md, "Topics"), with their message types.

One table shared by the publishers, the recorder's default topic list and the replay node.
``/clot/shape`` and the top camera's two topics are clot_ros's own additions (see
:mod:`clot_ros.ros.messages`). Plain names: offline tools import this without rclpy.
"""

CLOCK = '/clock'
MAGNETS_FREQUENCY = '/magnets/frequency_hz'
MAGNETS_JOINT_STATES = '/magnets/joint_states'
MAGNETS_FIELD = '/magnets/field'
PUMP_CMD_FLOW_RATE = '/pump/cmd_flow_rate_ml_per_h'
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
MAGNETS_CMD_FREQUENCY = '/magnets/cmd_frequency_hz'  # rate_controller -> magnet_driver
CONTROLLER_STATE = '/controller/state'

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
    CAMERA_VOLUME: 'std_msgs/msg/Float64',
    CAMERA_REMOVAL_RATE: 'std_msgs/msg/Float64',
    DIAGNOSTICS: 'diagnostic_msgs/msg/DiagnosticArray',
    MAGNETS_CMD_FREQUENCY: 'std_msgs/msg/Float64',
    CONTROLLER_STATE: 'diagnostic_msgs/msg/DiagnosticArray',
}

# The inputs of a run: replaying only these into a fresh robot_sim re-simulates the run.
INPUT_TOPICS = (MAGNETS_FREQUENCY, MAGNETS_JOINT_STATES, PUMP_FLOW_RATE,
                PUMP_LYTIC_CONCENTRATION)
# The frame of every stamped rig message (x along the catheter axis, origin between the
# magnets), and the cameras' optical frames.
FRAME_ID = 'catheter'
# The joints of /magnets/joint_states: the two magnets, turning in sync.
MAGNET_JOINT_NAMES = ('magnet_1', 'magnet_2')
CAMERA_SIDE_OPTICAL_FRAME = 'camera_side_optical'
CAMERA_TOP_OPTICAL_FRAME = 'camera_top_optical'
