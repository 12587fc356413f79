<?xml version="1.0"?>
<!-- A pendulum: a 1 kg point-like bob 0.5 m below a revolute joint about y, joint damping
     0.1 N m s, a motor of effort limit 3 N m. theta = 0: hanging down. nv = 1. -->
<robot name="pendulum">
  <link name="arm">
    <inertial><origin xyz="0 0 -0.5"/><mass value="1"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
    <visual><origin xyz="0 0 -0.25"/><geometry><cylinder length="0.5" radius="0.01"/></geometry>
      <material name="red"><color rgba="0.85 0.15 0.1 1"/></material></visual>
    <visual><origin xyz="0 0 -0.5"/><geometry><sphere radius="0.05"/></geometry>
      <material name="blue"><color rgba="0.1 0.3 0.8 1"/></material></visual>
  </link>
  <joint name="theta" type="continuous">
    <parent link="world"/><child link="arm"/><axis xyz="0 1 0"/>
    <limit effort="3"/><dynamics damping="0.1"/>
  </joint>
  <transmission type="SimpleTransmission" name="theta_transmission">
    <actuator name="torque"/><joint name="theta"/><mechanicalReduction>1</mechanicalReduction>
  </transmission>
</robot>
