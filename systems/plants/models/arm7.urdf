<?xml version="1.0"?>
<!-- A 7-joint serial arm (iiwa-like proportions), written for this toolkit.
     Base welded to the world; joints alternate z, y axes; every joint actuated with its
     effort limit (N m). Links are solid cylinders (visual only, no collision geometry).
     Units: m, kg, kg m^2, N m, rad, rad/s. -->
<robot name="arm7">
  <link name="world"/>
  <link name="base">
    <inertial><origin xyz="0 0 0.075"/><mass value="5.0"/>
      <inertia ixx="0.0225" ixy="0" ixz="0" iyy="0.0225" iyz="0" izz="0.025"/></inertial>
    <visual><origin xyz="0 0 0.075"/><geometry><cylinder radius="0.1" length="0.15"/></geometry>
      <material name="grey"><color rgba="0.5 0.5 0.5 1"/></material></visual>
  </link>
  <joint name="base_weld" type="fixed"><parent link="world"/><child link="base"/></joint>
  <link name="link1">
    <inertial><origin xyz="0 0 0.1000"/><mass value="4.0"/>
      <inertia ixx="0.016933" ixy="0" ixz="0" iyy="0.016933" iyz="0" izz="0.007200"/></inertial>
    <visual><origin xyz="0 0 0.1000"/><geometry><cylinder radius="0.06" length="0.2"/></geometry>
      <material name="c1"><color rgba="0.9 0.5 0.1 1"/></material></visual>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base"/><child link="link1"/>
    <origin xyz="0 0 0.1500"/><axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="320" velocity="1.7"/>
    <dynamics damping="0.5"/>
  </joint>
  <transmission name="transmission1"><type>transmission_interface/SimpleTransmission</type>
    <joint name="joint1"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="motor1"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <link name="link2">
    <inertial><origin xyz="0 0 0.1000"/><mass value="4.0"/>
      <inertia ixx="0.016933" ixy="0" ixz="0" iyy="0.016933" iyz="0" izz="0.007200"/></inertial>
    <visual><origin xyz="0 0 0.1000"/><geometry><cylinder radius="0.06" length="0.2"/></geometry>
      <material name="c2"><color rgba="0.2 0.4 0.8 1"/></material></visual>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/><child link="link2"/>
    <origin xyz="0 0 0.2000"/><axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="320" velocity="1.7"/>
    <dynamics damping="0.5"/>
  </joint>
  <transmission name="transmission2"><type>transmission_interface/SimpleTransmission</type>
    <joint name="joint2"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="motor2"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <link name="link3">
    <inertial><origin xyz="0 0 0.1000"/><mass value="3.0"/>
      <inertia ixx="0.012700" ixy="0" ixz="0" iyy="0.012700" iyz="0" izz="0.005400"/></inertial>
    <visual><origin xyz="0 0 0.1000"/><geometry><cylinder radius="0.06" length="0.2"/></geometry>
      <material name="c3"><color rgba="0.9 0.5 0.1 1"/></material></visual>
  </link>
  <joint name="joint3" type="revolute">
    <parent link="link2"/><child link="link3"/>
    <origin xyz="0 0 0.2000"/><axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="176" velocity="1.7"/>
    <dynamics damping="0.5"/>
  </joint>
  <transmission name="transmission3"><type>transmission_interface/SimpleTransmission</type>
    <joint name="joint3"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="motor3"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <link name="link4">
    <inertial><origin xyz="0 0 0.1000"/><mass value="2.7"/>
      <inertia ixx="0.011430" ixy="0" ixz="0" iyy="0.011430" iyz="0" izz="0.004860"/></inertial>
    <visual><origin xyz="0 0 0.1000"/><geometry><cylinder radius="0.06" length="0.2"/></geometry>
      <material name="c4"><color rgba="0.2 0.4 0.8 1"/></material></visual>
  </link>
  <joint name="joint4" type="revolute">
    <parent link="link3"/><child link="link4"/>
    <origin xyz="0 0 0.2000"/><axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="176" velocity="2.2"/>
    <dynamics damping="0.5"/>
  </joint>
  <transmission name="transmission4"><type>transmission_interface/SimpleTransmission</type>
    <joint name="joint4"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="motor4"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <link name="link5">
    <inertial><origin xyz="0 0 0.1000"/><mass value="1.7"/>
      <inertia ixx="0.007197" ixy="0" ixz="0" iyy="0.007197" iyz="0" izz="0.003060"/></inertial>
    <visual><origin xyz="0 0 0.1000"/><geometry><cylinder radius="0.06" length="0.2"/></geometry>
      <material name="c5"><color rgba="0.9 0.5 0.1 1"/></material></visual>
  </link>
  <joint name="joint5" type="revolute">
    <parent link="link4"/><child link="link5"/>
    <origin xyz="0 0 0.2000"/><axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="110" velocity="2.4"/>
    <dynamics damping="0.5"/>
  </joint>
  <transmission name="transmission5"><type>transmission_interface/SimpleTransmission</type>
    <joint name="joint5"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="motor5"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <link name="link6">
    <inertial><origin xyz="0 0 0.0500"/><mass value="1.8"/>
      <inertia ixx="0.003120" ixy="0" ixz="0" iyy="0.003120" iyz="0" izz="0.003240"/></inertial>
    <visual><origin xyz="0 0 0.0500"/><geometry><cylinder radius="0.06" length="0.1"/></geometry>
      <material name="c6"><color rgba="0.2 0.4 0.8 1"/></material></visual>
  </link>
  <joint name="joint6" type="revolute">
    <parent link="link5"/><child link="link6"/>
    <origin xyz="0 0 0.2000"/><axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="40" velocity="3.1"/>
    <dynamics damping="0.5"/>
  </joint>
  <transmission name="transmission6"><type>transmission_interface/SimpleTransmission</type>
    <joint name="joint6"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="motor6"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <link name="link7">
    <inertial><origin xyz="0 0 0.0400"/><mass value="0.3"/>
      <inertia ixx="0.000430" ixy="0" ixz="0" iyy="0.000430" iyz="0" izz="0.000540"/></inertial>
    <visual><origin xyz="0 0 0.0400"/><geometry><cylinder radius="0.06" length="0.08"/></geometry>
      <material name="c7"><color rgba="0.9 0.5 0.1 1"/></material></visual>
  </link>
  <joint name="joint7" type="revolute">
    <parent link="link6"/><child link="link7"/>
    <origin xyz="0 0 0.1000"/><axis xyz="0 0 1"/>
    <limit lower="-3.0" upper="3.0" effort="40" velocity="3.1"/>
    <dynamics damping="0.5"/>
  </joint>
  <transmission name="transmission7"><type>transmission_interface/SimpleTransmission</type>
    <joint name="joint7"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="motor7"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
</robot>
