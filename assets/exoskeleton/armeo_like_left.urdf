<?xml version="1.0"?>
<robot name="armeo_like">
  <material name="grey"><color rgba="0.22 0.24 0.27 1"/></material>
  <link name="l0">
    <inertial><mass value="0.1"/><inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.0 0.0 0.03"/><geometry><box size="0.05 0.05 0.05"/></geometry><material name="grey"/></visual>
  </link>
  <link name="l1">
    <inertial><mass value="0.1"/><inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="-0.0275 0.0 0.0"/><geometry><box size="0.075 0.025 0.02"/></geometry><material name="grey"/></visual>
  </link>
  <link name="l2">
    <inertial><mass value="0.1"/><inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.0 0.0 -0.1025"/><geometry><box size="0.02 0.02 0.205"/></geometry><material name="grey"/></visual>
  </link>
  <link name="l3">
    <inertial><mass value="0.1"/><inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.0 0.0 0.0"/><geometry><box size="0.03 0.03 0.03"/></geometry><material name="grey"/></visual>
  </link>
  <link name="l4">
    <inertial><mass value="0.1"/><inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.0 0.0 -0.07"/><geometry><box size="0.02 0.02 0.14"/></geometry><material name="grey"/></visual>
  </link>
  <link name="l5">
    <inertial><mass value="0.1"/><inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.0 0.0 0.06"/><geometry><box size="0.018 0.018 0.12"/></geometry><material name="grey"/></visual>
  </link>
  <link name="l6">
    <inertial><mass value="0.1"/><inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.0 0.06 0.0"/><geometry><box size="0.018 0.12 0.018"/></geometry><material name="grey"/></visual>
  </link>
  <link name="l7">
    <inertial><mass value="0.1"/><inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.0 -0.04 0.0"/><geometry><box size="0.016 0.08 0.016"/></geometry><material name="grey"/></visual>
  </link>
  <link name="l8">
    <inertial><mass value="0.1"/><inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.0 0.0 0.0"/><geometry><box size="0.02 0.02 0.02"/></geometry><material name="grey"/></visual>
  </link>
  <link name="l9">
    <inertial><mass value="0.1"/><inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.0 0.03 -0.02"/><geometry><box size="0.03 0.06 0.03"/></geometry><material name="grey"/></visual>
  </link>
  <joint name="sh_abd1" type="revolute"><parent link="l0"/><child link="l1"/><origin xyz="-0.0 0.0 0.0" rpy="0 0 0"/><axis xyz="0.0 0.0 -1.0"/><limit lower="-3.2" upper="3.2" effort="10" velocity="10"/></joint>
  <joint name="sh_abd2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="-0.055 0.0 0.0" rpy="0 0 0"/><axis xyz="0.0 0.0 -1.0"/><limit lower="-3.2" upper="3.2" effort="10" velocity="10"/></joint>
  <joint name="sh_flex" type="revolute"><parent link="l2"/><child link="l3"/><origin xyz="-0.0 0.0 -0.205" rpy="0 0 0"/><axis xyz="1.0 0.0 0.0"/><limit lower="-3.2" upper="3.2" effort="10" velocity="10"/></joint>
  <joint name="sh_rot" type="revolute"><parent link="l3"/><child link="l4"/><origin xyz="-0.0 0.0 0.0" rpy="0 0 0"/><axis xyz="0.0 0.0 1.0"/><limit lower="-3.2" upper="3.2" effort="10" velocity="10"/></joint>
  <joint name="ua_length" type="prismatic"><parent link="l4"/><child link="l5"/><origin xyz="-0.0 0.0 0.0" rpy="0 0 0"/><axis xyz="0.0 0.0 -1.0"/><limit lower="0" upper="0.6" effort="10" velocity="1"/></joint>
  <joint name="elbow" type="revolute"><parent link="l5"/><child link="l6"/><origin xyz="-0.0 0.0 0.0" rpy="0 0 0"/><axis xyz="1.0 0.0 0.0"/><limit lower="-3.2" upper="3.2" effort="10" velocity="10"/></joint>
  <joint name="fa_length" type="prismatic"><parent link="l6"/><child link="l7"/><origin xyz="-0.0 0.0 0.0" rpy="0 0 0"/><axis xyz="0.0 1.0 0.0"/><limit lower="0" upper="0.6" effort="10" velocity="1"/></joint>
  <joint name="fa_rot" type="revolute"><parent link="l7"/><child link="l8"/><origin xyz="-0.0 0.0 0.0" rpy="0 0 0"/><axis xyz="0.0 -1.0 0.0"/><limit lower="-3.2" upper="3.2" effort="10" velocity="10"/></joint>
  <joint name="wrist" type="revolute"><parent link="l8"/><child link="l9"/><origin xyz="-0.0 0.03 0.0" rpy="0 0 0"/><axis xyz="1.0 0.0 0.0"/><limit lower="-3.2" upper="3.2" effort="10" velocity="10"/></joint>
</robot>
