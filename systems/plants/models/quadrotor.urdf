<?xml version="1.0"?>
<!-- A quadrotor, written for this toolkit: one rigid body with a floating base (its root link
     is not welded to the world), the mass and inertia of Drake's QuadrotorPlant (m = 0.775 kg,
     I = diag(0.0015, 0.0025, 0.0035) kg m^2), and four rotor frames welded at arm length
     0.15 m: rotor1 +x, rotor2 +y, rotor3 -x, rotor4 -y. Thrust acts along the body z axis;
     the rotors are not joints (URDF has no propellers): systems/plants/multibody_models.py
     adds them as Drake Propellers. Visual geometry only. -->
<robot name="quadrotor">
  <link name="base_link">
    <inertial><origin xyz="0 0 0"/><mass value="0.775"/>
      <inertia ixx="0.0015" ixy="0" ixz="0" iyy="0.0025" iyz="0" izz="0.0035"/></inertial>
    <visual><geometry><box size="0.1 0.1 0.04"/></geometry>
      <material name="body"><color rgba="0.2 0.2 0.2 1"/></material></visual>
    <visual><geometry><box size="0.3 0.02 0.01"/></geometry><material name="body"/></visual>
    <visual><geometry><box size="0.02 0.3 0.01"/></geometry><material name="body"/></visual>
  </link>
  <link name="rotor1">
    <visual><geometry><cylinder radius="0.05" length="0.005"/></geometry>
      <material name="rotor1"><color rgba="0.9 0.1 0.1 0.6"/></material></visual>
  </link>
  <joint name="rotor1_mount" type="fixed"><parent link="base_link"/><child link="rotor1"/>
    <origin xyz="0.15 0 0.02"/></joint>
  <link name="rotor2">
    <visual><geometry><cylinder radius="0.05" length="0.005"/></geometry>
      <material name="rotor2"><color rgba="0.1 0.6 0.9 0.6"/></material></visual>
  </link>
  <joint name="rotor2_mount" type="fixed"><parent link="base_link"/><child link="rotor2"/>
    <origin xyz="0 0.15 0.02"/></joint>
  <link name="rotor3">
    <visual><geometry><cylinder radius="0.05" length="0.005"/></geometry>
      <material name="rotor3"><color rgba="0.1 0.6 0.9 0.6"/></material></visual>
  </link>
  <joint name="rotor3_mount" type="fixed"><parent link="base_link"/><child link="rotor3"/>
    <origin xyz="-0.15 0 0.02"/></joint>
  <link name="rotor4">
    <visual><geometry><cylinder radius="0.05" length="0.005"/></geometry>
      <material name="rotor4"><color rgba="0.1 0.6 0.9 0.6"/></material></visual>
  </link>
  <joint name="rotor4_mount" type="fixed"><parent link="base_link"/><child link="rotor4"/>
    <origin xyz="0 -0.15 0.02"/></joint>
</robot>
