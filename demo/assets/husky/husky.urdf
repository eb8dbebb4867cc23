<?xml version="1.0"?>
<!--
  Clearpath Husky, cleaned for pignav_demo (plain URDF: no xacro namespace, no $(optenv ...), no gazebo or
  transmission tags, so that any URDF parser accepts it) and scaled by 0.6 so that it fits an apartment
  (footprint about 0.62 m x 0.41 m). Meshes are the originals from pybullet_data with mesh scale 0.6.
  A camera mast and a `camera_link` (x forward, y left, z up; 0.2 m ahead of base_footprint, 0.55 m above
  the floor) are added. Original: pybullet_data/husky/husky.urdf, Copyright (c) 2015 Clearpath Robotics,
  BSD licence (see the original file's header).
-->
<robot name="husky">
  <material name="Black"><color rgba="0.1 0.1 0.1 1.0"/></material>
  <material name="DarkGrey"><color rgba="0.3 0.3 0.3 1.0"/></material>
  <material name="Yellow"><color rgba="0.8 0.8 0.0 1.0"/></material>
  <link name="base_footprint"><inertial><mass value="0.01"/><origin xyz="0 0 0"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial></link>
  <joint name="chassis_joint" type="fixed">
    <origin rpy="0 0 0" xyz="0 0 0.086958"/>
    <parent link="base_footprint"/>
    <child link="base_link"/>
  </joint>
  <link name="base_link">
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="meshes/base_link.stl" scale="0.6 0.6 0.6"/></geometry>
      <material name="Black"/>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0.074988"/>
      <geometry><box size="0.60444 0.34254 0.1605"/></geometry>
    </collision>
    <inertial>
      <mass value="7.2263"/>
      <origin xyz="-0.052488 -0.00051 0.059682"/>
      <inertia ixx="0.046827" ixy="-0.001838" ixz="-0.009308" iyy="0.135194" iyz="-0.00012" izz="0.157822"/>
    </inertial>
  </link>
  <link name="front_left_wheel_link">
    <inertial><mass value="0.5696"/><origin xyz="0 0 0"/>
      <inertia ixx="0.0019184" ixy="0" ixz="0" iyy="0.0019184" iyz="0" izz="0.00343"/></inertial>
    <visual><origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="meshes/wheel.stl" scale="0.6 0.6 0.6"/></geometry><material name="DarkGrey"/></visual>
    <collision><origin rpy="1.570795 0 0" xyz="0 0 0"/>
      <geometry><cylinder length="0.06858" radius="0.10665"/></geometry></collision>
  </link>
  <joint name="front_left_wheel" type="continuous">
    <parent link="base_link"/><child link="front_left_wheel_link"/>
    <origin rpy="0 0 0" xyz="0.1536 0.17124 0.019692"/><axis xyz="0 1 0"/>
  </joint>
  <link name="front_right_wheel_link">
    <inertial><mass value="0.5696"/><origin xyz="0 0 0"/>
      <inertia ixx="0.0019184" ixy="0" ixz="0" iyy="0.0019184" iyz="0" izz="0.00343"/></inertial>
    <visual><origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="meshes/wheel.stl" scale="0.6 0.6 0.6"/></geometry><material name="DarkGrey"/></visual>
    <collision><origin rpy="1.570795 0 0" xyz="0 0 0"/>
      <geometry><cylinder length="0.06858" radius="0.10665"/></geometry></collision>
  </link>
  <joint name="front_right_wheel" type="continuous">
    <parent link="base_link"/><child link="front_right_wheel_link"/>
    <origin rpy="0 0 0" xyz="0.1536 -0.17124 0.019692"/><axis xyz="0 1 0"/>
  </joint>
  <link name="rear_left_wheel_link">
    <inertial><mass value="0.5696"/><origin xyz="0 0 0"/>
      <inertia ixx="0.0019184" ixy="0" ixz="0" iyy="0.0019184" iyz="0" izz="0.00343"/></inertial>
    <visual><origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="meshes/wheel.stl" scale="0.6 0.6 0.6"/></geometry><material name="DarkGrey"/></visual>
    <collision><origin rpy="1.570795 0 0" xyz="0 0 0"/>
      <geometry><cylinder length="0.06858" radius="0.10665"/></geometry></collision>
  </link>
  <joint name="rear_left_wheel" type="continuous">
    <parent link="base_link"/><child link="rear_left_wheel_link"/>
    <origin rpy="0 0 0" xyz="-0.1536 0.17124 0.019692"/><axis xyz="0 1 0"/>
  </joint>
  <link name="rear_right_wheel_link">
    <inertial><mass value="0.5696"/><origin xyz="0 0 0"/>
      <inertia ixx="0.0019184" ixy="0" ixz="0" iyy="0.0019184" iyz="0" izz="0.00343"/></inertial>
    <visual><origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="meshes/wheel.stl" scale="0.6 0.6 0.6"/></geometry><material name="DarkGrey"/></visual>
    <collision><origin rpy="1.570795 0 0" xyz="0 0 0"/>
      <geometry><cylinder length="0.06858" radius="0.10665"/></geometry></collision>
  </link>
  <joint name="rear_right_wheel" type="continuous">
    <parent link="base_link"/><child link="rear_right_wheel_link"/>
    <origin rpy="0 0 0" xyz="-0.1536 -0.17124 0.019692"/><axis xyz="0 1 0"/>
  </joint>
  <link name="top_plate_link">
    <inertial><mass value="0.01"/><origin xyz="0 0 0"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial>
    <visual><origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="meshes/top_plate.stl" scale="0.6 0.6 0.6"/></geometry><material name="Yellow"/></visual>
  </link>
  <joint name="top_plate" type="fixed">
    <origin rpy="0 0 0" xyz="0 0 0"/><parent link="base_link"/><child link="top_plate_link"/>
  </joint>
  <link name="user_rail_link">
    <inertial><mass value="0.01"/><origin xyz="0 0 0"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial>
    <visual><geometry><mesh filename="meshes/user_rail.stl" scale="0.6 0.6 0.6"/></geometry><material name="DarkGrey"/></visual>
  </link>
  <joint name="user_rail" type="fixed">
    <origin rpy="0 0 0" xyz="0.1632 0 0.147"/><parent link="base_link"/><child link="user_rail_link"/>
  </joint>
  <link name="front_bumper_link">
    <inertial><mass value="0.01"/><origin xyz="0 0 0"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial>
    <visual><geometry><mesh filename="meshes/bumper.stl" scale="0.6 0.6 0.6"/></geometry><material name="DarkGrey"/></visual>
  </link>
  <joint name="front_bumper" type="fixed">
    <origin rpy="0 0 0" xyz="0.288 0 0.0546"/><parent link="base_link"/><child link="front_bumper_link"/>
  </joint>
  <link name="rear_bumper_link">
    <inertial><mass value="0.01"/><origin xyz="0 0 0"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial>
    <visual><geometry><mesh filename="meshes/bumper.stl" scale="0.6 0.6 0.6"/></geometry><material name="DarkGrey"/></visual>
  </link>
  <joint name="rear_bumper" type="fixed">
    <origin rpy="0 0 3.14159" xyz="-0.288 0 0.0546"/><parent link="base_link"/><child link="rear_bumper_link"/>
  </joint>
  <link name="camera_mast_link">
    <inertial><mass value="0.01"/><origin xyz="0 0 0"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial>
    <visual><origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><cylinder length="0.32" radius="0.015"/></geometry><material name="DarkGrey"/></visual>
  </link>
  <joint name="camera_mast" type="fixed">
    <origin rpy="0 0 0" xyz="0.2 0 0.30"/><parent link="base_link"/><child link="camera_mast_link"/>
  </joint>
  <link name="camera_link">
    <inertial><mass value="0.01"/><origin xyz="0 0 0"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial>
    <visual><origin rpy="0 0 0" xyz="-0.04 0 0"/>
      <geometry><box size="0.05 0.12 0.04"/></geometry><material name="Black"/></visual>
  </link>
  <joint name="camera_joint" type="fixed">
    <origin rpy="0 0 0" xyz="0.2 0 0.463042"/><parent link="base_link"/><child link="camera_link"/>
  </joint>
</robot>
