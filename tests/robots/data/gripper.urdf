<?xml version="1.0"?>
<!-- A 3-DoF arm ending in a hand with two prismatic fingers (no mimic tag: each finger is its own joint).
     The fingers are a branch off the main chain base -> hand. Axes and origins are deliberately not aligned
     with the parent frames, so a wrong locked placement shows up in the dynamics. -->
<robot name="gripper">
  <link name="base"/>
  <link name="l1">
    <inertial><origin xyz="0 0 0.15"/><mass value="2.0"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.004"/></inertial>
  </link>
  <link name="l2">
    <inertial><origin xyz="0.15 0 0" rpy="0.2 0 0"/><mass value="1.5"/>
      <inertia ixx="0.002" ixy="0" ixz="0" iyy="0.012" iyz="0" izz="0.012"/></inertial>
  </link>
  <link name="l3">
    <inertial><origin xyz="0.1 0.01 0"/><mass value="1.0"/>
      <inertia ixx="0.001" ixy="0.0001" ixz="0" iyy="0.004" iyz="0" izz="0.004"/></inertial>
  </link>
  <link name="hand">
    <inertial><origin xyz="0 0 0.02"/><mass value="0.6"/>
      <inertia ixx="0.0012" ixy="0" ixz="0" iyy="0.0004" iyz="0" izz="0.0013"/></inertial>
  </link>
  <link name="finger_left">
    <inertial><origin xyz="0 0.01 0.03"/><mass value="0.1"/>
      <inertia ixx="3e-5" ixy="0" ixz="0" iyy="3e-5" iyz="0" izz="1e-5"/></inertial>
  </link>
  <link name="finger_right">
    <inertial><origin xyz="0 -0.01 0.03"/><mass value="0.1"/>
      <inertia ixx="3e-5" ixy="0" ixz="0" iyy="3e-5" iyz="0" izz="1e-5"/></inertial>
  </link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="40" velocity="3"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0 0 0.3"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="30" velocity="3"/></joint>
  <joint name="j3" type="revolute"><parent link="l2"/><child link="l3"/><origin xyz="0.3 0 0" rpy="0 0.3 0"/>
    <axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="20" velocity="3"/></joint>
  <joint name="wrist_hand" type="fixed"><parent link="l3"/><child link="hand"/><origin xyz="0.2 0 0" rpy="0 1.5707963267948966 0"/></joint>
  <joint name="finger_joint1" type="prismatic"><parent link="hand"/><child link="finger_left"/>
    <origin xyz="0 0.005 0.05" rpy="0.1 0 0.2"/><axis xyz="0 1 0.1"/>
    <limit lower="0" upper="0.04" effort="20" velocity="0.2"/></joint>
  <joint name="finger_joint2" type="prismatic"><parent link="hand"/><child link="finger_right"/>
    <origin xyz="0 -0.005 0.05"/><axis xyz="0 -1 0"/>
    <limit lower="0.01" upper="0.04" effort="20" velocity="0.2"/></joint>
</robot>
