<?xml version="1.0"?>
<!-- A cart on a rail (prismatic x, force actuated) carrying a double pendulum (two revolute
     joints about y, the first actuated). theta = 0: both links hanging down. nv = 3. -->
<robot name="cart_double_pendulum">
  <link name="rail">
    <visual><geometry><box size="4 0.02 0.02"/></geometry>
      <material name="grey"><color rgba="0.5 0.5 0.5 1"/></material></visual>
  </link>
  <joint name="rail_weld" type="fixed"><parent link="world"/><child link="rail"/>
    <origin xyz="0 0 1.5"/></joint>
  <link name="cart">
    <inertial><mass value="2.0"/><inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial>
    <visual><geometry><box size="0.3 0.2 0.15"/></geometry>
      <material name="black"><color rgba="0.1 0.1 0.1 1"/></material></visual>
  </link>
  <joint name="slider" type="prismatic"><parent link="rail"/><child link="cart"/>
    <axis xyz="1 0 0"/><limit effort="60" lower="-2" upper="2" velocity="10"/></joint>
  <transmission type="SimpleTransmission" name="slider_transmission">
    <actuator name="slider_motor"/><joint name="slider"/><mechanicalReduction>1</mechanicalReduction>
  </transmission>
  <link name="upper">
    <inertial><origin xyz="0 0 -0.25"/><mass value="0.6"/>
      <inertia ixx="0.0125" ixy="0" ixz="0" iyy="0.0125" iyz="0" izz="0.0003"/></inertial>
    <visual><origin xyz="0 0 -0.25"/><geometry><cylinder length="0.5" radius="0.03"/></geometry>
      <material name="red"><color rgba="0.85 0.15 0.1 1"/></material></visual>
  </link>
  <link name="lower">
    <inertial><origin xyz="0 0 -0.2"/><mass value="0.4"/>
      <inertia ixx="0.00533333" ixy="0" ixz="0" iyy="0.00533333" iyz="0" izz="0.0002"/></inertial>
    <visual><origin xyz="0 0 -0.2"/><geometry><cylinder length="0.4" radius="0.03"/></geometry>
      <material name="blue"><color rgba="0.1 0.3 0.8 1"/></material></visual>
  </link>
  <joint name="shoulder" type="continuous"><parent link="cart"/><child link="upper"/>
    <axis xyz="0 1 0"/><dynamics damping="0.02"/></joint>
  <transmission type="SimpleTransmission" name="shoulder_transmission">
    <actuator name="shoulder_motor"/><joint name="shoulder"/><mechanicalReduction>1</mechanicalReduction>
  </transmission>
  <joint name="elbow" type="continuous"><parent link="upper"/><child link="lower"/>
    <origin xyz="0 0 -0.5"/><axis xyz="0 1 0"/><dynamics damping="0.02"/></joint>
</robot>
