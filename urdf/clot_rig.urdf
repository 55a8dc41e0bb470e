<?xml version="1.0"?>
<robot name="clot_rig">
  <material name="catheter">
    <color rgba="0.7 0.8 0.9 0.25" />
  </material>
  <material name="north">
    <color rgba="0.8 0.1 0.1 1.0" />
  </material>
  <material name="south">
    <color rgba="0.1 0.2 0.8 1.0" />
  </material>
  <material name="robot">
    <color rgba="0.3 0.3 0.35 1.0" />
  </material>
  <link name="catheter">
    <visual>
      <origin xyz="0.0010250000000000016 0.0 0.0" rpy="0.0 1.5707963267948966 0.0" />
      <geometry>
        <cylinder radius="0.002" length="0.03" />
      </geometry>
      <material name="catheter" />
    </visual>
  </link>
  <link name="magnet_1_base" />
  <joint name="magnet_1_base" type="fixed">
    <parent link="catheter" />
    <child link="magnet_1_base" />
    <origin xyz="0.0 0.06674 0.0" rpy="0.0 0.0 0.0" />
  </joint>
  <link name="magnet_1">
    <visual>
      <origin xyz="0.0 0.00475 0.0" rpy="-1.5707963267948966 0.0 0.0" />
      <geometry>
        <cylinder radius="0.0095" length="0.0095" />
      </geometry>
      <material name="north" />
    </visual>
    <visual>
      <origin xyz="0.0 -0.00475 0.0" rpy="-1.5707963267948966 0.0 0.0" />
      <geometry>
        <cylinder radius="0.0095" length="0.0095" />
      </geometry>
      <material name="south" />
    </visual>
  </link>
  <joint name="magnet_1" type="continuous">
    <parent link="magnet_1_base" />
    <child link="magnet_1" />
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
    <axis xyz="1.0 0.0 0.0" />
  </joint>
  <link name="magnet_2_base" />
  <joint name="magnet_2_base" type="fixed">
    <parent link="catheter" />
    <child link="magnet_2_base" />
    <origin xyz="0.0 -0.06674 0.0" rpy="0.0 0.0 0.0" />
  </joint>
  <link name="magnet_2">
    <visual>
      <origin xyz="0.0 0.00475 0.0" rpy="-1.5707963267948966 0.0 0.0" />
      <geometry>
        <cylinder radius="0.0095" length="0.0095" />
      </geometry>
      <material name="north" />
    </visual>
    <visual>
      <origin xyz="0.0 -0.00475 0.0" rpy="-1.5707963267948966 0.0 0.0" />
      <geometry>
        <cylinder radius="0.0095" length="0.0095" />
      </geometry>
      <material name="south" />
    </visual>
  </link>
  <joint name="magnet_2" type="continuous">
    <parent link="magnet_2_base" />
    <child link="magnet_2" />
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
    <axis xyz="1.0 0.0 0.0" />
  </joint>
  <link name="robot">
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 1.5707963267948966 0.0" />
      <geometry>
        <cylinder radius="0.0005" length="0.001" />
      </geometry>
      <material name="robot" />
    </visual>
    <visual>
      <origin xyz="0.002 0.0 0.0" rpy="0.0 1.5707963267948966 0.0" />
      <geometry>
        <cylinder radius="0.000173" length="0.003" />
      </geometry>
      <material name="robot" />
    </visual>
  </link>
  <joint name="robot_floating" type="floating">
    <parent link="catheter" />
    <child link="robot" />
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
  </joint>
</robot>
