<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>clot_ros</name>
  <version>0.1.0</version>
  <description>Digital twin of a magnetic actuation rig: a helical robot spun by two rotating permanent magnets rubs a blood clot in a catheter segment while a syringe pump delivers saline or streptokinase.</description>
  <maintainer email="maintainers@clot-ros.org">clot_ros maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <!-- /tf, /tf_static (clot_ros/ros/tf.py). On a pip-only machine `make build` builds the
       project's copy of its interface (interfaces/tf2_msgs, never found by a workspace build) -->
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <!-- launch/rig.launch.py -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <!-- the stand-in ros2 front end (message YAML) -->
  <exec_depend>rosidl_parser</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-skimage</exec_depend>
  <!-- clot-ros sweep/validate/calibrate/study run their trials on Dask (dask==2026.8.0,
       distributed==2026.8.0, requirements.txt). rosdistro's rosdep/python.yaml has no key
       python3-dask nor python3-distributed (checked: no "dask" anywhere in rosdep/, rosdistro
       master of 22 Aug 2026), so they cannot be declared here yet: on a ROS install,
       `pip install dask==2026.8.0 distributed==2026.8.0` (Debian/Ubuntu: python3-dask,
       python3-distributed, once rosdistro maps them). -->
  <!-- pip keys of rosdistro: mcap-ros2-support brings mcap, and mcap brings zstandard (the
       recorder's default zstd chunk compression; rosdistro has no key for zstandard itself) -->
  <exec_depend>mcap-ros2-support</exec_depend>
  <!-- foxglove_bridge needs the PyPI package foxglove-sdk (==0.30.3, requirements.txt). rosdistro
       has no rosdep key for it (rosdep/python.yaml: none; jazzy's foxglove_bridge and
       foxglove_msgs are the C++ bridge's packages, not this Python SDK), so it cannot be
       declared here: on a ROS install, `pip install foxglove-sdk==0.30.3`. -->

  <test_depend>python3-pytest</test_depend>
  <!-- make test: the test files on two processes -->
  <test_depend>python3-pytest-xdist</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <!-- a ROS domain of its own for each test module (test/ros_domains.py) -->
  <test_depend>domain_coordinator</test_depend>
  <!-- test/log: other readers of the logs -->
  <test_depend>python3-rosbags-pip</test_depend>
  <!-- test/rig/test_urdf.py: the URDF read by ROS's Python URDF parser (urdf_parser_py) -->
  <test_depend>urdfdom_py</test_depend>
  <!-- test/nodes/test_foxglove_bridge.py: a real Foxglove WebSocket client -->
  <test_depend>python3-websockets</test_depend>
  <!-- test/test_lint.py: ruff (ament_flake8 + ament_pep257 rules) and mypy -->
  <test_depend>python3-ruff-pip</test_depend>
  <test_depend>python3-mypy</test_depend>
  <!-- mypy.ini: the PyYAML stubs -->
  <test_depend>python3-types-pyyaml</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
