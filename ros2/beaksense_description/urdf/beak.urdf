<?xml version="1.0"?>
<!-- The beak of beaksense: written by beaksense.io.frames.beak_urdf from <built-in prototype>.
     base_link -> lower_mandible: fixed, identity: replace it by the beak's mount.
     lower_mandible -> beak_base: the motor joint beak_opening, angle theta_m (the
     encoder's, JointState beak_opening) about -y: a positive angle turns the tip up.
     beak_base: the clamp of the flexible upper mandible (x along the beam, z up);
     gauge1, gauge2 at x1, x2 and beak_tip at L along x. The lower mandible's
     attitude theta_l (JointState lower_mandible) is the body's pose in the world,
     no joint of this model. Limits: the controller's command range (min_angle_rad,
     open_angle_rad), max_rate_rad_s, and the gauges' full scale range_nm as the
     largest moment at the clamp. SI units. -->
<robot name="beaksense_beak">
  <link name="base_link"/>
  <joint name="lower_mandible_mount" type="fixed">
    <parent link="base_link"/>
    <child link="lower_mandible"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
  </joint>
  <link name="lower_mandible"/>
  <joint name="beak_opening" type="revolute">
    <parent link="lower_mandible"/>
    <child link="beak_base"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 -1.0 0.0"/>
    <limit lower="-0.5" upper="0.5236" effort="0.75" velocity="5.0"/>
  </joint>
  <link name="beak_base">
    <visual>
      <origin xyz="0.15 0.0 0.0" rpy="0.0 1.5707963267948966 0.0"/>
      <geometry><cylinder radius="0.00215" length="0.3"/></geometry>
    </visual>
    <inertial>
      <origin xyz="0.15 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <mass value="0.0055"/>
      <inertia ixx="1.2711875e-08" ixy="0.0" ixz="0.0" iyy="4.12563559375e-05" iyz="0.0" izz="4.12563559375e-05"/>
    </inertial>
  </link>
  <joint name="gauge1_mount" type="fixed">
    <parent link="beak_base"/>
    <child link="gauge1"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
  </joint>
  <link name="gauge1"/>
  <joint name="gauge2_mount" type="fixed">
    <parent link="beak_base"/>
    <child link="gauge2"/>
    <origin xyz="0.07875 0.0 0.0" rpy="0.0 0.0 0.0"/>
  </joint>
  <link name="gauge2"/>
  <joint name="beak_tip_mount" type="fixed">
    <parent link="beak_base"/>
    <child link="beak_tip"/>
    <origin xyz="0.3 0.0 0.0" rpy="0.0 0.0 0.0"/>
  </joint>
  <link name="beak_tip"/>
</robot>
