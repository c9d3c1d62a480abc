<?xml version="1.0"?>
<!-- Two links whose geometry cannot be loaded: package:// and file:// meshes and a relative mesh that do not
     exist, plus a sensor link that has collision geometry but no inertial (MuJoCo alone would give it the mass
     of its geometry; Pinocchio gives it none). Geometry is dropped, so both engines see the same massless frame. -->
<robot name="meshes">
  <link name="base">
    <visual><geometry><mesh filename="package://no_such_description/meshes/base.dae" scale="0.001 0.001 0.001"/></geometry></visual>
  </link>
  <link name="l1">
    <visual><geometry><mesh filename="file:///no/such/dir/l1.stl"/></geometry></visual>
    <collision><geometry><mesh filename="meshes/missing_l1.stl"/></geometry></collision>
    <collision><geometry><cylinder radius="0.04" length="0.4"/></geometry></collision>
    <inertial><origin xyz="0.2 0 0"/><mass value="1.2"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial>
  </link>
  <link name="l2">
    <visual><geometry><mesh filename="package://no_such_description/meshes/l2.dae"/></geometry></visual>
    <collision><geometry><mesh filename="package://no_such_description/meshes/l2.stl"/></geometry></collision>
    <inertial><origin xyz="0.2 0 0"/><mass value="0.8"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
  </link>
  <link name="camera">
    <collision><geometry><box size="0.1 0.1 0.1"/></geometry></collision>
  </link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="20" velocity="5"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.4 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="10" velocity="5"/></joint>
  <joint name="camera_mount" type="fixed"><parent link="l2"/><child link="camera"/><origin xyz="0.4 0 0.05"/></joint>
</robot>
