<?xml version="1.0"?>
<!-- LBR-class 7-DOF arm (KUKA LBR iiwa 7 R800-like public dimensions: 0.34 + 0.40 + 0.40 + 0.126 m),
     written for this project (the second task of itasc_core.tasks.camera_pointing).
     Zero pose: straight up, tool0 z along +z of base_link. Names are unprefixed. -->
<robot name="lbr7">
  <link name="base_link">
    <inertial><origin xyz="0 0 0.05" rpy="0 0 0"/><mass value="4"/><inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial>
    <visual><origin xyz="0 0 0.075" rpy="0 0 0"/><geometry><cylinder radius="0.08" length="0.15"/></geometry></visual>
  </link>
  <link name="link_1">
    <inertial><origin xyz="0 0 0.1" rpy="0 0 0"/><mass value="3.4"/><inertia ixx="0.01550" ixy="0" ixz="0" iyy="0.01550" iyz="0" izz="0.00833"/></inertial>
    <visual><origin xyz="0 0 0.100" rpy="0 0 0"/><geometry><cylinder radius="0.07" length="0.2"/></geometry></visual>
    <collision><origin xyz="0 0 0.100" rpy="0 0 0"/><geometry><cylinder radius="0.07" length="0.2"/></geometry></collision>
  </link>
  <link name="link_2">
    <inertial><origin xyz="0 0 0.05" rpy="0 0 0"/><mass value="3.4"/><inertia ixx="0.01335" ixy="0" ixz="0" iyy="0.01335" iyz="0" izz="0.00833"/></inertial>
    <visual><origin xyz="0 0 0.090" rpy="0 0 0"/><geometry><cylinder radius="0.07" length="0.18"/></geometry></visual>
    <collision><origin xyz="0 0 0.090" rpy="0 0 0"/><geometry><cylinder radius="0.07" length="0.18"/></geometry></collision>
  </link>
  <link name="link_3">
    <inertial><origin xyz="0 0 0.1" rpy="0 0 0"/><mass value="2.8"/><inertia ixx="0.01229" ixy="0" ixz="0" iyy="0.01229" iyz="0" izz="0.00592"/></inertial>
    <visual><origin xyz="0 0 0.100" rpy="0 0 0"/><geometry><cylinder radius="0.065" length="0.2"/></geometry></visual>
    <collision><origin xyz="0 0 0.100" rpy="0 0 0"/><geometry><cylinder radius="0.065" length="0.2"/></geometry></collision>
  </link>
  <link name="link_4">
    <inertial><origin xyz="0 0 0.05" rpy="0 0 0"/><mass value="2.7"/><inertia ixx="0.01014" ixy="0" ixz="0" iyy="0.01014" iyz="0" izz="0.00570"/></inertial>
    <visual><origin xyz="0 0 0.090" rpy="0 0 0"/><geometry><cylinder radius="0.065" length="0.18"/></geometry></visual>
    <collision><origin xyz="0 0 0.090" rpy="0 0 0"/><geometry><cylinder radius="0.065" length="0.18"/></geometry></collision>
  </link>
  <link name="link_5">
    <inertial><origin xyz="0 0 0.1" rpy="0 0 0"/><mass value="1.7"/><inertia ixx="0.00720" ixy="0" ixz="0" iyy="0.00720" iyz="0" izz="0.00306"/></inertial>
    <visual><origin xyz="0 0 0.100" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.2"/></geometry></visual>
    <collision><origin xyz="0 0 0.100" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.2"/></geometry></collision>
  </link>
  <link name="link_6">
    <inertial><origin xyz="0 0 0.0" rpy="0 0 0"/><mass value="1.8"/><inertia ixx="0.00378" ixy="0" ixz="0" iyy="0.00378" iyz="0" izz="0.00324"/></inertial>
    <visual><origin xyz="0 0 0.060" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.12"/></geometry></visual>
    <collision><origin xyz="0 0 0.060" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.12"/></geometry></collision>
  </link>
  <link name="link_7">
    <inertial><origin xyz="0 0 0.02" rpy="0 0 0"/><mass value="0.3"/><inertia ixx="0.00018" ixy="0" ixz="0" iyy="0.00018" iyz="0" izz="0.00024"/></inertial>
    <visual><origin xyz="0 0 0.025" rpy="0 0 0"/><geometry><cylinder radius="0.04" length="0.05"/></geometry></visual>
    <collision><origin xyz="0 0 0.025" rpy="0 0 0"/><geometry><cylinder radius="0.04" length="0.05"/></geometry></collision>
  </link>
  <link name="flange"/>
  <link name="tool0"/>
  <joint name="joint_1" type="revolute">
    <parent link="base_link"/><child link="link_1"/>
    <origin xyz="0 0 0.15" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.9671" upper="2.9671" velocity="1.7104" effort="176"/>
  </joint>
  <joint name="joint_2" type="revolute">
    <parent link="link_1"/><child link="link_2"/>
    <origin xyz="0 0 0.19" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.0944" upper="2.0944" velocity="1.7104" effort="176"/>
  </joint>
  <joint name="joint_3" type="revolute">
    <parent link="link_2"/><child link="link_3"/>
    <origin xyz="0 0 0.21" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.9671" upper="2.9671" velocity="1.7453" effort="176"/>
  </joint>
  <joint name="joint_4" type="revolute">
    <parent link="link_3"/><child link="link_4"/>
    <origin xyz="0 0 0.19" rpy="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="-2.0944" upper="2.0944" velocity="2.2689" effort="176"/>
  </joint>
  <joint name="joint_5" type="revolute">
    <parent link="link_4"/><child link="link_5"/>
    <origin xyz="0 0 0.21" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.9671" upper="2.9671" velocity="2.4435" effort="176"/>
  </joint>
  <joint name="joint_6" type="revolute">
    <parent link="link_5"/><child link="link_6"/>
    <origin xyz="0 0 0.19" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.0944" upper="2.0944" velocity="3.1416" effort="176"/>
  </joint>
  <joint name="joint_7" type="revolute">
    <parent link="link_6"/><child link="link_7"/>
    <origin xyz="0 0 0.081" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.0543" upper="3.0543" velocity="3.1416" effort="176"/>
  </joint>
  <joint name="joint_7-flange" type="fixed">
    <parent link="link_7"/><child link="flange"/>
    <origin xyz="0 0 0.045" rpy="0 0 0"/>
  </joint>
  <joint name="flange-tool0" type="fixed">
    <parent link="flange"/><child link="tool0"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
</robot>
