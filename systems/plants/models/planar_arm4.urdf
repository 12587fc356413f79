<?xml version="1.0"?>
<!-- A planar arm of four links hanging from a fixed base, each joint a revolute joint about y
     with a motor of the given effort limit (N m). theta = 0: every link hanging down. -->
<robot name="planar_arm4">
  <link name="base">
    <visual><geometry><box size="0.1 0.1 0.1"/></geometry>
      <material name="black"><color rgba="0.1 0.1 0.1 1"/></material></visual>
  </link>
  <joint name="base_weld" type="fixed"><parent link="world"/><child link="base"/>
    <origin xyz="0 0 2"/></joint>
  <link name="link1">
    <inertial><origin xyz="0 0 -0.25"/><mass value="1.2"/>
      <inertia ixx="0.025" ixy="0" ixz="0" iyy="0.025" iyz="0" izz="0.0006"/></inertial>
    <visual><origin xyz="0 0 -0.25"/><geometry><cylinder length="0.5" radius="0.03"/></geometry>
      <material name="red"><color rgba="0.85 0.15 0.1 1"/></material></visual>
  </link>
  <joint name="joint1" type="continuous">
    <parent link="base"/><child link="link1"/><origin xyz="0 0 0"/><axis xyz="0 1 0"/>
    <limit effort="40" velocity="20"/><dynamics damping="0.05"/>
  </joint>
  <transmission type="SimpleTransmission" name="joint1_transmission">
    <actuator name="joint1_motor"/><joint name="joint1"/><mechanicalReduction>1</mechanicalReduction>
  </transmission>
  <link name="link2">
    <inertial><origin xyz="0 0 -0.2"/><mass value="1.0"/>
      <inertia ixx="0.0133333" ixy="0" ixz="0" iyy="0.0133333" iyz="0" izz="0.0005"/></inertial>
    <visual><origin xyz="0 0 -0.2"/><geometry><cylinder length="0.4" radius="0.03"/></geometry>
      <material name="blue"><color rgba="0.1 0.3 0.8 1"/></material></visual>
  </link>
  <joint name="joint2" type="continuous">
    <parent link="link1"/><child link="link2"/><origin xyz="0 0 -0.5"/><axis xyz="0 1 0"/>
    <limit effort="25" velocity="20"/><dynamics damping="0.05"/>
  </joint>
  <transmission type="SimpleTransmission" name="joint2_transmission">
    <actuator name="joint2_motor"/><joint name="joint2"/><mechanicalReduction>1</mechanicalReduction>
  </transmission>
  <link name="link3">
    <inertial><origin xyz="0 0 -0.175"/><mass value="0.8"/>
      <inertia ixx="0.00816667" ixy="0" ixz="0" iyy="0.00816667" iyz="0" izz="0.0004"/></inertial>
    <visual><origin xyz="0 0 -0.175"/><geometry><cylinder length="0.35" radius="0.03"/></geometry>
      <material name="green"><color rgba="0.1 0.6 0.2 1"/></material></visual>
  </link>
  <joint name="joint3" type="continuous">
    <parent link="link2"/><child link="link3"/><origin xyz="0 0 -0.4"/><axis xyz="0 1 0"/>
    <limit effort="15" velocity="20"/><dynamics damping="0.05"/>
  </joint>
  <transmission type="SimpleTransmission" name="joint3_transmission">
    <actuator name="joint3_motor"/><joint name="joint3"/><mechanicalReduction>1</mechanicalReduction>
  </transmission>
  <link name="link4">
    <inertial><origin xyz="0 0 -0.15"/><mass value="0.6"/>
      <inertia ixx="0.0045" ixy="0" ixz="0" iyy="0.0045" iyz="0" izz="0.0003"/></inertial>
    <visual><origin xyz="0 0 -0.15"/><geometry><cylinder length="0.3" radius="0.03"/></geometry>
      <material name="grey"><color rgba="0.5 0.5 0.5 1"/></material></visual>
  </link>
  <joint name="joint4" type="continuous">
    <parent link="link3"/><child link="link4"/><origin xyz="0 0 -0.35"/><axis xyz="0 1 0"/>
    <limit effort="8" velocity="20"/><dynamics damping="0.05"/>
  </joint>
  <transmission type="SimpleTransmission" name="joint4_transmission">
    <actuator name="joint4_motor"/><joint name="joint4"/><mechanicalReduction>1</mechanicalReduction>
  </transmission>
</robot>
