<?xml version="1.0"?>
<robot name="wam4">
  <!-- Barrett WAM 4-DoF, manufacturer's inertial specification (2008), standard DH. URDF link i is DH frame i-1 rotated by theta_i, so joint i+1's origin is Tz(d_i) Tx(a_i) Rx(alpha_i) and the inertials given in DH frame i are mapped through that transform. -->
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="10"/>
      <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/>
    </inertial>
  </link>
  <link name="link_1">
    <inertial>
      <origin xyz="-0.00443 -0.00066 -0.12189" rpy="0 0 0"/>
      <mass value="10.7677"/>
      <inertia ixx="0.13488033" ixy="-0.00012485" ixz="0.00213041" iyy="0.0904633" iyz="-0.00068555" izz="0.11328369"/>
    </inertial>
  </link>
  <joint name="joint_1" type="revolute">
    <parent link="base_link"/>
    <child link="link_1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.6" upper="2.6" effort="25" velocity="4"/>
  </joint>
  <link name="link_2">
    <inertial>
      <origin xyz="-0.00237 -0.01542 0.03106" rpy="0 0 0"/>
      <mass value="3.8749"/>
      <inertia ixx="0.02140958" ixy="-2.461e-05" ixz="0.00027172" iyy="0.01558906" iyz="0.0018192" izz="0.01377875"/>
    </inertial>
  </link>
  <joint name="joint_2" type="revolute">
    <parent link="link_1"/>
    <child link="link_2"/>
    <origin xyz="0 0 0" rpy="-1.57079632679 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="20" velocity="4"/>
  </joint>
  <link name="link_3">
    <inertial>
      <origin xyz="0.00674 3e-05 0.34249" rpy="0 0 0"/>
      <mass value="1.8023"/>
      <inertia ixx="0.05911077" ixy="7.38e-06" ixz="0.00249612" iyy="0.05927043" iyz="1.767e-05" izz="0.0032455"/>
    </inertial>
  </link>
  <joint name="joint_3" type="revolute">
    <parent link="link_2"/>
    <child link="link_3"/>
    <origin xyz="0 0 0" rpy="1.57079632679 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8" upper="2.8" effort="15" velocity="4"/>
  </joint>
  <link name="link_4">
    <inertial>
      <origin xyz="-0.03405 -0.14054 -3e-05" rpy="0 0 0"/>
      <mass value="1.0651"/>
      <inertia ixx="0.01848577" ixy="0.00160868" ixz="2.19e-06" iyy="0.00197517" iyz="-5.15e-06" izz="0.01891658"/>
    </inertial>
  </link>
  <joint name="joint_4" type="revolute">
    <parent link="link_3"/>
    <child link="link_4"/>
    <origin xyz="0.045 0 0.55" rpy="-1.57079632679 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.9" upper="3.2" effort="15" velocity="4"/>
  </joint>
  <link name="ee_link"/>
  <joint name="tool_plate" type="fixed">
    <parent link="link_4"/>
    <child link="ee_link"/>
    <origin xyz="-0.045 -0.36 2.20436423847e-17" rpy="1.57079632679 -0 0"/>
  </joint>
</robot>
