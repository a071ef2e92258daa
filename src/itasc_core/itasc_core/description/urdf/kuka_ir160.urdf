<?xml version="1.0"?>
<!-- KUKA IR 160-class 6-DOF arm (robot 1: workpiece and camera 1), about 1.4 m reach, 15 kg payload.
     Written for this project: dimensions of the class of the robot (the paper gives none).
     Zero pose: upper arm vertical, forearm and flange along +x of base_link, flange z along +x.
     Names are unprefixed; itasc_core.description.cell prefixes them (robot1_, robot2_). -->
<robot name="kuka_ir160">
  <link name="base_link">
    <inertial><origin xyz="0 0 0.1" rpy="0 0 0"/><mass value="150"/><inertia ixx="3.8750" ixy="0" ixz="0" iyy="3.8750" iyz="0" izz="6.7500"/></inertial>
    <visual><origin xyz="0 0 0.05" rpy="0 0 0"/><geometry><box size="0.6 0.6 0.1"/></geometry><material name="dark_grey"><color rgba="0.2 0.2 0.2 1"/></material></visual>
    <collision><origin xyz="0 0 0.05" rpy="0 0 0"/><geometry><box size="0.6 0.6 0.1"/></geometry></collision>
    <visual><origin xyz="0 0 0.220" rpy="0 0 0"/><geometry><cylinder radius="0.144" length="0.24"/></geometry><material name="kuka_orange"><color rgba="0.95 0.45 0.05 1"/></material></visual>
    <collision><origin xyz="0 0 0.220" rpy="0 0 0"/><geometry><cylinder radius="0.144" length="0.24"/></geometry></collision>
  </link>
  <link name="link_1">
    <inertial><origin xyz="0.075 0 0.420" rpy="0 0 0"/><mass value="90"/><inertia ixx="1.3292" ixy="0" ixz="0" iyy="1.3292" iyz="0" izz="0.7144"/></inertial>
    <visual><origin xyz="0 0 0.360" rpy="0 0 0"/><geometry><cylinder radius="0.126" length="0.36"/></geometry><material name="kuka_orange"><color rgba="0.95 0.45 0.05 1"/></material></visual>
    <collision><origin xyz="0 0 0.360" rpy="0 0 0"/><geometry><cylinder radius="0.126" length="0.36"/></geometry></collision>
    <visual><origin xyz="0.075 0 0.600" rpy="0 0 0"/><geometry><box size="0.32999999999999996 0.18 0.18"/></geometry><material name="kuka_orange"><color rgba="0.95 0.45 0.05 1"/></material></visual>
    <collision><origin xyz="0.075 0 0.600" rpy="0 0 0"/><geometry><box size="0.32999999999999996 0.18 0.18"/></geometry></collision>
  </link>
  <link name="link_2">
    <inertial><origin xyz="0 0 0.300" rpy="0 0 0"/><mass value="45"/><inertia ixx="1.4411" ixy="0" ixz="0" iyy="1.4411" iyz="0" izz="0.1822"/></inertial>
    <visual><origin xyz="0 0 0.300" rpy="0 0 0"/><geometry><cylinder radius="0.09" length="0.6"/></geometry><material name="kuka_orange"><color rgba="0.95 0.45 0.05 1"/></material></visual>
    <collision><origin xyz="0 0 0.300" rpy="0 0 0"/><geometry><cylinder radius="0.09" length="0.6"/></geometry></collision>
  </link>
  <link name="link_3">
    <inertial><origin xyz="0.05 0 0.120" rpy="0 0 0"/><mass value="35"/><inertia ixx="0.3199" ixy="0" ixz="0" iyy="0.3199" iyz="0" izz="0.1148"/></inertial>
    <visual><origin xyz="0 0 0.120" rpy="1.5708 0 0"/><geometry><cylinder radius="0.081" length="0.262"/></geometry><material name="kuka_orange"><color rgba="0.95 0.45 0.05 1"/></material></visual>
    <collision><origin xyz="0 0 0.120" rpy="1.5708 0 0"/><geometry><cylinder radius="0.081" length="0.262"/></geometry></collision>
  </link>
  <link name="link_4">
    <inertial><origin xyz="0.248 0 0" rpy="0 0 0"/><mass value="14"/><inertia ixx="0.3009" ixy="0" ixz="0" iyy="0.3009" iyz="0" izz="0.0278"/></inertial>
    <visual><origin xyz="-0.248 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.063" length="0.496"/></geometry><material name="kuka_orange"><color rgba="0.95 0.45 0.05 1"/></material></visual>
    <collision><origin xyz="-0.248 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.063" length="0.496"/></geometry></collision>
  </link>
  <link name="link_5">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="5"/><inertia ixx="0.0059" ixy="0" ixz="0" iyy="0.0059" iyz="0" izz="0.0051"/></inertial>
    <visual><origin xyz="0 0 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.045" length="0.126"/></geometry><material name="kuka_orange"><color rgba="0.95 0.45 0.05 1"/></material></visual>
    <collision><origin xyz="0 0 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.045" length="0.126"/></geometry></collision>
  </link>
  <link name="link_6">
    <inertial><origin xyz="0.060 0 0" rpy="0 0 0"/><mass value="1"/><inertia ixx="0.0015" ixy="0" ixz="0" iyy="0.0015" iyz="0" izz="0.0006"/></inertial>
    <visual><origin xyz="0.054 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.036" length="0.108"/></geometry><material name="dark_grey"><color rgba="0.2 0.2 0.2 1"/></material></visual>
    <collision><origin xyz="0.054 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.036" length="0.108"/></geometry></collision>
  </link>
  <link name="flange"/>
  <link name="tool0"/>
  <joint name="joint_1" type="revolute">
    <parent link="base_link"/><child link="link_1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.9671" upper="2.9671" velocity="1.920" effort="3000"/>
  </joint>
  <joint name="joint_2" type="revolute">
    <parent link="link_1"/><child link="link_2"/>
    <origin xyz="0.15 0 0.6" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1.7453" upper="2.3562" velocity="1.920" effort="3000"/>
  </joint>
  <joint name="joint_3" type="revolute">
    <parent link="link_2"/><child link="link_3"/>
    <origin xyz="0 0 0.6" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.7053" upper="1.7453" velocity="1.920" effort="2000"/>
  </joint>
  <joint name="joint_4" type="revolute">
    <parent link="link_3"/><child link="link_4"/>
    <origin xyz="0.124 0 0.12" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-6.1087" upper="6.1087" velocity="4.014" effort="600"/>
  </joint>
  <joint name="joint_5" type="revolute">
    <parent link="link_4"/><child link="link_5"/>
    <origin xyz="0.496 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.1817" upper="2.1817" velocity="4.014" effort="600"/>
  </joint>
  <joint name="joint_6" type="revolute">
    <parent link="link_5"/><child link="link_6"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-6.1087" upper="6.1087" velocity="6.109" effort="300"/>
  </joint>
  <joint name="joint_6-flange" type="fixed">
    <parent link="link_6"/><child link="flange"/>
    <origin xyz="0.12 0 0" rpy="0 0 0"/>
  </joint>
  <!-- tool0: ROS-Industrial convention, z out of the flange face -->
  <joint name="flange-tool0" type="fixed">
    <parent link="flange"/><child link="tool0"/>
    <origin xyz="0 0 0" rpy="0 1.5707963267948966 0"/>
  </joint>
</robot>
