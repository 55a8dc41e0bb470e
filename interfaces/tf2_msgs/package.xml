<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <!-- clot_ros's copy of the tf2_msgs/msg/TFMessage interface, built by `make build` only
       where no tf2_msgs is installed (pip-only machines: tf2_msgs has no PyPI wheel). Its
       definition is geometry2's (jazzy) byte for byte, so the type hash (RIHS01) and the
       wire format are upstream's and real ROS tools accept it. On a full ROS 2 install the
       system's tf2_msgs is used instead and this package is never built
       (../COLCON_IGNORE keeps colcon from finding it). -->
  <name>tf2_msgs</name>
  <version>0.36.22</version>
  <description>tf2_msgs/msg/TFMessage (the interface of geometry2's tf2_msgs, jazzy), built for clot_ros on machines without a ROS install.</description>
  <maintainer email="maintainers@clot-ros.org">clot_ros maintainers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <depend>builtin_interfaces</depend>
  <depend>geometry_msgs</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>

  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
