<?xml version="1.0"?>
<!-- KUKA IR 361-class 6-DOF arm (robot 2: F/T sensor, probe, camera 2, laser distance sensor), about 1.8 m reach, 60 kg payload.
     Written for this project: dimensions of the class of the robot (the paper gives none).
     Zero pose: upper arm vertical, forearm and flange along +x of base_link, flange z along +x.
     Names are unprefixed; itasc_core.description.cell prefixes them (robot1_, robot2_). -->
<robot name="kuka_ir361">
  <link name="base_link">
    <inertial><origin xyz="0 0 0.1" rpy="0 0 0"/><mass value="300"/><inertia ixx="7.7500" ixy="0" ixz="0" iyy="7.7500" iyz="0" izz="13.5000"/></inertial>
    <visual><origin xyz="0 0 0.05" rpy="0 0 0"/><geometry><box size="0.6 0.6 0.1"/></geometry><material name="dark_grey"><color rgba="0.2 0.2 0.2 1"/></material></visual>
    <collision><origin xyz="0 0 0.05" rpy="0 0 0"/><geometry><box size="0.6 0.6 0.1"/></geometry></collision>
    <visual><origin xyz="0 0 0.250" rpy="0 0 0"/><geometry><cylinder radius="0.192" length="0.30000000000000004"/></geometry><material name="kuka_orange"><color rgba="0.95 0.45 0.05 1"/></material></visual>
    <collision><origin xyz="0 0 0.250" rpy="0 0 0"/><geometry><cylinder radius="0.192" length="0.30000000000000004"/></geometry></collision>
  </link>
  <link name="link_1">
    <inertial><origin xyz="0.125 0 0.525" rpy="0 0 0"/><mass value="180"/><inertia ixx="4.3076" ixy="0" ixz="0" iyy="4.3076" iyz="0" izz="2.5402"/></inertial>
    <visual><origin xyz="0 0 0.450" rpy="0 0 0"/><geometry><cylinder radius="0.16799999999999998" length="0.44999999999999996"/></geometry><material name="kuka_orange"><color rgba="0.95 0.45 0.05 1"/></material></visual>
    <collision><origin xyz="0 0 0.450" rpy="0 0 0"/><geometry><cylinder radius="0.16799999999999998" length="0.44999999999999996"/></geometry></collision>
    <visual><origin xyz="0.125 0 0.750" rpy="0 0 0"/><geometry><box size="0.49 0.24 0.24"/></geometry><material name="kuka_orange"><color rgba="0.95 0.45 0.05 1"/></material></visual>
    <collision><origin xyz="0.125 0 0.750" rpy="0 0 0"/><geometry><box size="0.49 0.24 0.24"/></geometry></collision>
  </link>
  <link name="link_2">
    <inertial><origin xyz="0 0 0.400" rpy="0 0 0"/><mass value="90"/><inertia ixx="5.1240" ixy="0" ixz="0" iyy="5.1240" iyz="0" izz="0.6480"/></inertial>
    <visual><origin xyz="0 0 0.400" rpy="0 0 0"/><geometry><cylinder radius="0.12" length="0.8"/></geometry><material name="kuka_orange"><color rgba="0.95 0.45 0.05 1"/></material></visual>
    <collision><origin xyz="0 0 0.400" rpy="0 0 0"/><geometry><cylinder radius="0.12" length="0.8"/></geometry></collision>
  </link>
  <link name="link_3">
    <inertial><origin xyz="0.05 0 0.150" rpy="0 0 0"/><mass value="60"/><inertia ixx="0.6250" ixy="0" ixz="0" iyy="0.6250" iyz="0" izz="0.3499"/></inertial>
    <visual><origin xyz="0 0 0.150" rpy="1.5708 0 0"/><geometry><cylinder radius="0.108" length="0.316"/></geometry><material name="kuka_orange"><color rgba="0.95 0.45 0.05 1"/></material></visual>
    <collision><origin xyz="0 0 0.150" rpy="1.5708 0 0"/><geometry><cylinder radius="0.108" length="0.316"/></geometry></collision>
  </link>
  <link name="link_4">
    <inertial><origin xyz="0.340 0 0" rpy="0 0 0"/><mass value="25"/><inertia ixx="1.0074" ixy="0" ixz="0" iyy="1.0074" iyz="0" izz="0.0882"/></inertial>
    <visual><origin xyz="-0.340 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.08399999999999999" length="0.68"/></geometry><material name="kuka_orange"><color rgba="0.95 0.45 0.05 1"/></material></visual>
    <collision><origin xyz="-0.340 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.08399999999999999" length="0.68"/></geometry></collision>
  </link>
  <link name="link_5">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="10"/><inertia ixx="0.0210" ixy="0" ixz="0" iyy="0.0210" iyz="0" izz="0.0180"/></inertial>
    <visual><origin xyz="0 0 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.06" length="0.16799999999999998"/></geometry><material name="kuka_orange"><color rgba="0.95 0.45 0.05 1"/></material></visual>
    <collision><origin xyz="0 0 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.06" length="0.16799999999999998"/></geometry></collision>
  </link>
  <link name="link_6">
    <inertial><origin xyz="0.075 0 0" rpy="0 0 0"/><mass value="2"/><inertia ixx="0.0049" ixy="0" ixz="0" iyy="0.0049" iyz="0" izz="0.0023"/></inertial>
    <visual><origin xyz="0.068 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.048" length="0.135"/></geometry><material name="dark_grey"><color rgba="0.2 0.2 0.2 1"/></material></visual>
    <collision><origin xyz="0.068 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.048" length="0.135"/></geometry></collision>
  </link>
  <link name="flange"/>
  <link name="tool0"/>
  <joint name="joint_1" type="revolute">
    <parent link="base_link"/><child link="link_1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.8798" upper="2.8798" velocity="1.571" effort="3000"/>
  </joint>
  <joint name="joint_2" type="revolute">
    <parent link="link_1"/><child link="link_2"/>
    <origin xyz="0.25 0 0.75" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1.6581" upper="2.2689" velocity="1.571" effort="3000"/>
  </joint>
  <joint name="joint_3" type="revolute">
    <parent link="link_2"/><child link="link_3"/>
    <origin xyz="0 0 0.8" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.6180" upper="1.6581" velocity="1.571" effort="2000"/>
  </joint>
  <joint name="joint_4" type="revolute">
    <parent link="link_3"/><child link="link_4"/>
    <origin xyz="0.170 0 0.15" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-6.1087" upper="6.1087" velocity="3.142" effort="600"/>
  </joint>
  <joint name="joint_5" type="revolute">
    <parent link="link_4"/><child link="link_5"/>
    <origin xyz="0.680 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.0944" upper="2.0944" velocity="3.142" effort="600"/>
  </joint>
  <joint name="joint_6" type="revolute">
    <parent link="link_5"/><child link="link_6"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-6.1087" upper="6.1087" velocity="4.712" effort="300"/>
  </joint>
  <joint name="joint_6-flange" type="fixed">
    <parent link="link_6"/><child link="flange"/>
    <origin xyz="0.15 0 0" rpy="0 0 0"/>
  </joint>
  <!-- tool0: ROS-Industrial convention, z out of the flange face -->
  <joint name="flange-tool0" type="fixed">
    <parent link="flange"/><child link="tool0"/>
    <origin xyz="0 0 0" rpy="0 1.5707963267948966 0"/>
  </joint>
</robot>
