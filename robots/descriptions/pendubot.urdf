<?xml version="1.0"?>
<robot name="pendubot">
  <!-- Pendubot (benchmark design C.1). Plane x-z, gravity -z, both joints rotate about +y. Angles from the DOWNWARD vertical: q = (0, 0) hangs down (down-down); q2 is RELATIVE to link 1. up-up = (pi, 0), down-up = (0, pi). Joint 2 is passive (effort 0). -->
  <!-- Inertias about the joint axes I1=0.03189, I2=0.05087 converted to the COM (I - m r^2); the in-plane moments are chosen as a slender rod along the link (Ixx = Izz... see generator). -->
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/>
    </inertial>
  </link>
  <link name="link_1">
    <inertial>
      <origin xyz="0 0 -0.2" rpy="0 0 0"/>
      <mass value="0.5235"/>
      <inertia ixx="0.01095" ixy="0" ixz="0" iyy="0.01095" iyz="0" izz="0.0001"/>
    </inertial>
  </link>
  <joint name="joint_1" type="revolute">
    <parent link="base_link"/>
    <child link="link_1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.28318530718" upper="6.28318530718" effort="6" velocity="30"/>
  </joint>
  <link name="link_2">
    <inertial>
      <origin xyz="0 0 -0.2557" rpy="0 0 0"/>
      <mass value="0.6256"/>
      <inertia ixx="0.009966714256" ixy="0" ixz="0" iyy="0.009966714256" iyz="0" izz="0.0001"/>
    </inertial>
  </link>
  <joint name="joint_2" type="revolute">
    <parent link="link_1"/>
    <child link="link_2"/>
    <origin xyz="0 0 -0.2" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.28318530718" upper="6.28318530718" effort="0" velocity="30"/>
  </joint>
  <link name="ee_link"/>
  <joint name="tip" type="fixed">
    <parent link="link_2"/>
    <child link="ee_link"/>
    <origin xyz="0 0 -0.3" rpy="0 0 0"/>
  </joint>
</robot>
