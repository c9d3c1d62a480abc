<?xml version="1.0"?>
<!-- A 3-DoF planar arm (all joints pitch about y, gravity along -z) whose wrist is light and carries an offset
     load, with the joint friction a vendor declares: the light-wrist case of issue 20 (a vendor arm's last links:
     M_ii ~ 2e-4 kg m^2 against 0.04 N m of gravity and 0.2 N m of Coulomb friction). Inertials: solid rods
     (m L^2 / 12 about the transverse axes); the wrist's centre of mass is 0.04 m off its axis. -->
<robot name="light_wrist">
  <link name="base"/>
  <link name="upper">
    <inertial>
      <origin xyz="0 0 0.15"/>
      <mass value="2.0"/>
      <inertia ixx="0.015" ixy="0" ixz="0" iyy="0.015" iyz="0" izz="0.001"/>
    </inertial>
  </link>
  <link name="fore">
    <inertial>
      <origin xyz="0 0 0.125"/>
      <mass value="1.0"/>
      <inertia ixx="0.0052" ixy="0" ixz="0" iyy="0.0052" iyz="0" izz="0.0005"/>
    </inertial>
  </link>
  <link name="hand">
    <inertial>
      <origin xyz="0 0 0.04"/>
      <mass value="0.1"/>
      <inertia ixx="2e-05" ixy="0" ixz="0" iyy="2e-05" iyz="0" izz="5e-06"/>
    </inertial>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="base"/>
    <child link="upper"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="60" velocity="3"/>
    <dynamics damping="0.5" friction="1.0"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="upper"/>
    <child link="fore"/>
    <origin xyz="0 0 0.3"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="30" velocity="3"/>
    <dynamics damping="0.3" friction="0.5"/>
  </joint>
  <joint name="wrist" type="revolute">
    <parent link="fore"/>
    <child link="hand"/>
    <origin xyz="0 0 0.25"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="5" velocity="3"/>
    <dynamics damping="0.1" friction="0.2"/>
  </joint>
</robot>
