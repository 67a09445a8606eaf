<?xml version="1.0"?>
<!--
  HOAP-3-like humanoid for drake_dmp (package://drake_dmp/hoap3/hoap3.urdf).

  Kinematics of the arms follow the modified DH table of the Fujitsu HOAP-3 manual exactly
  (see /work/shared/ROBOT_FACTS.md and drake_dmp/robots.py, whose numpy forward kinematics
  is the source of truth and is tested against this file). Every arm link frame below IS the
  DH frame i of the manual: joint i rotates about the z axis of link i, and the fixed origin
  of joint i is RotX(alpha_{i-1}) TransX(a_{i-1}) TransZ(d_i) RotZ(theta offset_i).

  Frames and bodies
    world -> hoap3_base_x (prismatic, world x) -> hoap3_base_y (prismatic, world y)
          -> hoap3_base_yaw (about world z, at height 0.30 m) -> base (the WAIST)
    base  -> chest (fixed, 0.035 m forward, 0.125 m up)     CHEST: x forward, y left, z up
    chest -> head (fixed) -> head_camera_left, head_camera_right (camera mounts, fixed)
    chest -> r_shoulder_pitch -> r_shoulder_roll -> r_shoulder_torsion -> r_elbow -> right_hand
    chest -> l_shoulder_pitch -> l_shoulder_roll -> l_shoulder_torsion -> l_elbow -> left_hand
  With the base joints at zero the waist is at (0, 0, 0.30) and the chest at (0.035, 0, 0.425)
  in world; the feet touch z = 0.

  At zero arm angles both arms point straight forward, horizontally; the right shoulder is at
  (0, -0.111, 0) in CHEST, the right hand at (0.282, -0.111, 0). The right_hand frame has the
  orientation of DH frame 4 (its +y axis runs along the forearm, from elbow to hand).

  The left arm is the mirror image of the right arm across the chest x-z plane: every fixed
  transform (R, p) of the right arm becomes (M R M, M p), M = diag(1, -1, 1), joint limits are
  negated and swapped. Hence left_hand(-theta) = M right_hand(theta), which is how the paper
  reuses the right arm's database for the left arm.

  Masses: arm links from the manual (0.210, 0.234, 0.1965, 0.216 kg; the hand is lumped into
  the forearm); torso with head 4.0 kg; waist with both legs 2.287 kg; total 8.000 kg. Link
  inertias and centres of mass are those of the primitive shapes (modelling choice, not from
  the manual). Arm joints: peak torque 3 N m, no published velocity limits (left unlimited),
  small viscous damping 0.01 N m s/rad (modelling choice). Base joints: large efforts so that
  a scripted walking pattern can drive them by position control.

  Only primitive geometry. The legs are visual only; all self-collisions are filtered.
-->
<robot name="hoap3" xmlns:drake="http://drake.mit.edu">
  <material name="hoap3_blue"><color rgba="0.2 0.3 0.65 1"/></material>
  <material name="hoap3_gray"><color rgba="0.35 0.35 0.38 1"/></material>
  <material name="hoap3_white"><color rgba="0.92 0.92 0.92 1"/></material>
  <material name="hoap3_black"><color rgba="0.05 0.05 0.06 1"/></material>
  <!-- Planar base: world -> prismatic x -> prismatic y -> revolute yaw -> base (waist). -->
  <link name="base_x_link"/>
  <link name="base_y_link"/>
  <joint name="hoap3_base_x" type="prismatic">
    <parent link="world"/>
    <child link="base_x_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit effort="500"/>
  </joint>
  <joint name="hoap3_base_y" type="prismatic">
    <parent link="base_x_link"/>
    <child link="base_y_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="500"/>
  </joint>
  <joint name="hoap3_base_yaw" type="continuous">
    <parent link="base_y_link"/>
    <child link="base"/>
    <origin xyz="0 0 0.3" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="100"/>
  </joint>
  <!-- Waist: pelvis plus both legs lumped into one body (2.287 kg). Legs and feet are
       visual only, so a floor never drags on the kinematically driven base. -->
  <link name="base">
    <inertial>
      <origin xyz="0 0 -0.12" rpy="0 0 0"/>
      <mass value="2.287"/>
      <inertia ixx="0.0198969" ixy="0" ixz="0" iyy="0.0190583" iyz="0" izz="0.00465023"/>
    </inertial>
    <visual name="base_visual_0">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.08 0.12 0.05"/></geometry>
      <material name="hoap3_gray"/>
    </visual>
    <visual name="base_visual_legs_right">
      <origin xyz="0 -0.04 -0.1575" rpy="0 0 0"/>
      <geometry><box size="0.05 0.045 0.265"/></geometry>
      <material name="hoap3_blue"/>
    </visual>
    <visual name="base_visual_legs_left">
      <origin xyz="0 0.04 -0.1575" rpy="0 0 0"/>
      <geometry><box size="0.05 0.045 0.265"/></geometry>
      <material name="hoap3_blue"/>
    </visual>
    <visual name="base_visual_foot_right">
      <origin xyz="0.015 -0.045 -0.29" rpy="0 0 0"/>
      <geometry><box size="0.11 0.06 0.02"/></geometry>
      <material name="hoap3_gray"/>
    </visual>
    <visual name="base_visual_foot_left">
      <origin xyz="0.015 0.045 -0.29" rpy="0 0 0"/>
      <geometry><box size="0.11 0.06 0.02"/></geometry>
      <material name="hoap3_gray"/>
    </visual>
  </link>
  <joint name="hoap3_chest_joint" type="fixed">
    <parent link="base"/>
    <child link="chest"/>
    <origin xyz="0.035 0 0.125" rpy="0 0 0"/>
  </joint>
  <!-- CHEST frame: x forward, y left, z up; the shoulders lie on its y axis. Torso plus
       head (4.0 kg). -->
  <link name="chest">
    <inertial>
      <origin xyz="-0.035 0 -0.03" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.0140333" ixy="0" ixz="0" iyy="0.0108333" iyz="0" izz="0.00986667"/>
    </inertial>
    <visual name="chest_visual_0">
      <origin xyz="-0.035 0 -0.045" rpy="0 0 0"/>
      <geometry><box size="0.10 0.14 0.15"/></geometry>
      <material name="hoap3_blue"/>
    </visual>
    <collision name="chest_collision_0">
      <origin xyz="-0.035 0 -0.045" rpy="0 0 0"/>
      <geometry><box size="0.10 0.14 0.15"/></geometry>
    </collision>
    <collision name="chest_collision_1">
      <origin xyz="-0.03 0 0.11" rpy="0 0 0"/>
      <geometry><sphere radius="0.055"/></geometry>
    </collision>
    <visual name="chest_visual_neck">
      <origin xyz="-0.03 0 0.045" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.04"/></geometry>
      <material name="hoap3_gray"/>
    </visual>
  </link>
  <!-- ================= head (stereo pair) ================= -->
  <!-- The head is fixed on the chest (its mass is in the chest's 4.0 kg). Its frame is at
       (-0.03, 0, 0.11) in CHEST with the chest's orientation. Two eyes (spheres of radius
       0.012 m) sit on the front of the head at (0.015, +-0.03, 0.12) in CHEST (baseline
       0.06 m). The camera mount frames head_camera_left / head_camera_right are the optical
       centres at ZERO gaze, on the front of each eye (0.027, +-0.03, 0.12) in CHEST, in Drake's
       camera convention (+z optical axis = chest +x, +x image right = chest -y, +y image down =
       chest -z). drake_dmp.stereo.HOAP3_HEAD holds these numbers (tested against this file);
       drake_dmp.systems.builders.add_stereo_head turns both cameras together about their eye
       centres to a fixed gaze for a run (pan, tilt). -->
  <joint name="head_joint" type="fixed">
    <parent link="chest"/>
    <child link="head"/>
    <origin xyz="-0.03 0 0.11" rpy="0 0 0"/>
  </joint>
  <link name="head">
    <visual name="head_visual_0">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.09 0.11 0.10"/></geometry>
      <material name="hoap3_blue"/>
    </visual>
    <visual name="head_visual_eye_left">
      <origin xyz="0.045 0.03 0.01" rpy="0 0 0"/>
      <geometry><sphere radius="0.012"/></geometry>
      <material name="hoap3_black"/>
    </visual>
    <visual name="head_visual_eye_right">
      <origin xyz="0.045 -0.03 0.01" rpy="0 0 0"/>
      <geometry><sphere radius="0.012"/></geometry>
      <material name="hoap3_black"/>
    </visual>
  </link>
  <joint name="head_camera_left_joint" type="fixed">
    <parent link="head"/>
    <child link="head_camera_left"/>
    <origin xyz="0.057 0.03 0.01" rpy="-1.5707963267948966 0 -1.5707963267948966"/>
  </joint>
  <link name="head_camera_left"/>
  <joint name="head_camera_right_joint" type="fixed">
    <parent link="head"/>
    <child link="head_camera_right"/>
    <origin xyz="0.057 -0.03 0.01" rpy="-1.5707963267948966 0 -1.5707963267948966"/>
  </joint>
  <link name="head_camera_right"/>
  <!-- ================= right arm ================= -->
  <joint name="r_shoulder_pitch" type="revolute">
    <parent link="chest"/>
    <child link="r_shoulder_pitch_link"/>
    <origin xyz="0 -0.111 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5882496193148399" upper="2.6354471705114375" effort="3"/>
    <dynamics damping="0.01"/>
  </joint>
  <link name="r_shoulder_pitch_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.21"/>
      <inertia ixx="7.56e-05" ixy="0" ixz="0" iyy="7.56e-05" iyz="0" izz="7.56e-05"/>
    </inertial>
    <visual name="r_shoulder_pitch_link_visual_0">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.03"/></geometry>
      <material name="hoap3_gray"/>
    </visual>
    <collision name="r_shoulder_pitch_link_collision_0">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.03"/></geometry>
    </collision>
  </link>
  <joint name="r_shoulder_roll" type="revolute">
    <parent link="r_shoulder_pitch_link"/>
    <child link="r_shoulder_roll_link"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 -1.5707963267948966 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.6755160819145565" upper="0.017453292519943295" effort="3"/>
    <dynamics damping="0.01"/>
  </joint>
  <link name="r_shoulder_roll_link">
    <inertial>
      <origin xyz="0 -0.03 0" rpy="0 0 0"/>
      <mass value="0.234"/>
      <inertia ixx="0.000116064" ixy="0" ixz="0" iyy="9.1728e-05" iyz="0" izz="0.000116064"/>
    </inertial>
    <visual name="r_shoulder_roll_link_visual_0">
      <origin xyz="0 -0.03 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.028" length="0.06"/></geometry>
      <material name="hoap3_white"/>
    </visual>
    <collision name="r_shoulder_roll_link_collision_0">
      <origin xyz="0 -0.03 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.028" length="0.06"/></geometry>
    </collision>
  </link>
  <joint name="r_shoulder_torsion" type="revolute">
    <parent link="r_shoulder_roll_link"/>
    <child link="r_upper_arm_link"/>
    <origin xyz="0 -0.111 0" rpy="1.5707963267948966 -1.5707963267948966 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5882496193148399" upper="1.5882496193148399" effort="3"/>
    <dynamics damping="0.01"/>
  </joint>
  <link name="r_upper_arm_link">
    <inertial>
      <origin xyz="0 0 -0.04" rpy="0 0 0"/>
      <mass value="0.1965"/>
      <inertia ixx="0.000135503" ixy="0" ixz="0" iyy="0.000135503" iyz="0" izz="6.14063e-05"/>
    </inertial>
    <visual name="r_upper_arm_link_visual_0">
      <origin xyz="0 0 -0.035" rpy="0 0 0"/>
      <geometry><cylinder radius="0.025" length="0.07"/></geometry>
      <material name="hoap3_gray"/>
    </visual>
    <visual name="r_upper_arm_link_visual_1">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.025"/></geometry>
      <material name="hoap3_gray"/>
    </visual>
    <collision name="r_upper_arm_link_collision_0">
      <origin xyz="0 0 -0.035" rpy="0 0 0"/>
      <geometry><cylinder radius="0.025" length="0.07"/></geometry>
    </collision>
    <collision name="r_upper_arm_link_collision_1">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.025"/></geometry>
    </collision>
  </link>
  <joint name="r_elbow" type="revolute">
    <parent link="r_upper_arm_link"/>
    <child link="r_forearm_link"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.007128639793479" upper="0.017453292519943295" effort="3"/>
    <dynamics damping="0.01"/>
  </joint>
  <link name="r_forearm_link">
    <inertial>
      <origin xyz="0 0.08 0" rpy="0 0 0"/>
      <mass value="0.216"/>
      <inertia ixx="0.000486936" ixy="0" ixz="0" iyy="5.2272e-05" iyz="0" izz="0.000486936"/>
    </inertial>
    <visual name="r_forearm_link_visual_0">
      <origin xyz="0 0.075 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.022" length="0.15"/></geometry>
      <material name="hoap3_white"/>
    </visual>
    <visual name="r_forearm_link_visual_1">
      <origin xyz="0 0.171 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.025"/></geometry>
      <material name="hoap3_white"/>
    </visual>
    <collision name="r_forearm_link_collision_0">
      <origin xyz="0 0.075 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.022" length="0.15"/></geometry>
    </collision>
    <collision name="r_forearm_link_collision_1">
      <origin xyz="0 0.171 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.025"/></geometry>
    </collision>
  </link>
  <joint name="r_hand_joint" type="fixed">
    <parent link="r_forearm_link"/>
    <child link="right_hand"/>
    <origin xyz="0 0.171 0" rpy="0 0 0"/>
  </joint>
  <link name="right_hand"/>
  <!-- ================= left arm ================= -->
  <joint name="l_shoulder_pitch" type="revolute">
    <parent link="chest"/>
    <child link="l_shoulder_pitch_link"/>
    <origin xyz="0 0.111 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.6354471705114375" upper="1.5882496193148399" effort="3"/>
    <dynamics damping="0.01"/>
  </joint>
  <link name="l_shoulder_pitch_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.21"/>
      <inertia ixx="7.56e-05" ixy="0" ixz="0" iyy="7.56e-05" iyz="0" izz="7.56e-05"/>
    </inertial>
    <visual name="l_shoulder_pitch_link_visual_0">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.03"/></geometry>
      <material name="hoap3_gray"/>
    </visual>
    <collision name="l_shoulder_pitch_link_collision_0">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.03"/></geometry>
    </collision>
  </link>
  <joint name="l_shoulder_roll" type="revolute">
    <parent link="l_shoulder_pitch_link"/>
    <child link="l_shoulder_roll_link"/>
    <origin xyz="0 0 0" rpy="-1.5707963267948966 -1.5707963267948966 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.017453292519943295" upper="1.6755160819145565" effort="3"/>
    <dynamics damping="0.01"/>
  </joint>
  <link name="l_shoulder_roll_link">
    <inertial>
      <origin xyz="0 0.03 0" rpy="0 0 0"/>
      <mass value="0.234"/>
      <inertia ixx="0.000116064" ixy="0" ixz="0" iyy="9.1728e-05" iyz="0" izz="0.000116064"/>
    </inertial>
    <visual name="l_shoulder_roll_link_visual_0">
      <origin xyz="0 0.03 0" rpy="-1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.028" length="0.06"/></geometry>
      <material name="hoap3_white"/>
    </visual>
    <collision name="l_shoulder_roll_link_collision_0">
      <origin xyz="0 0.03 0" rpy="-1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.028" length="0.06"/></geometry>
    </collision>
  </link>
  <joint name="l_shoulder_torsion" type="revolute">
    <parent link="l_shoulder_roll_link"/>
    <child link="l_upper_arm_link"/>
    <origin xyz="0 0.111 0" rpy="-1.5707963267948966 -1.5707963267948966 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5882496193148399" upper="1.5882496193148399" effort="3"/>
    <dynamics damping="0.01"/>
  </joint>
  <link name="l_upper_arm_link">
    <inertial>
      <origin xyz="0 0 -0.04" rpy="0 0 0"/>
      <mass value="0.1965"/>
      <inertia ixx="0.000135503" ixy="0" ixz="0" iyy="0.000135503" iyz="0" izz="6.14063e-05"/>
    </inertial>
    <visual name="l_upper_arm_link_visual_0">
      <origin xyz="0 0 -0.035" rpy="0 0 0"/>
      <geometry><cylinder radius="0.025" length="0.07"/></geometry>
      <material name="hoap3_gray"/>
    </visual>
    <visual name="l_upper_arm_link_visual_1">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.025"/></geometry>
      <material name="hoap3_gray"/>
    </visual>
    <collision name="l_upper_arm_link_collision_0">
      <origin xyz="0 0 -0.035" rpy="0 0 0"/>
      <geometry><cylinder radius="0.025" length="0.07"/></geometry>
    </collision>
    <collision name="l_upper_arm_link_collision_1">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.025"/></geometry>
    </collision>
  </link>
  <joint name="l_elbow" type="revolute">
    <parent link="l_upper_arm_link"/>
    <child link="l_forearm_link"/>
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.017453292519943295" upper="2.007128639793479" effort="3"/>
    <dynamics damping="0.01"/>
  </joint>
  <link name="l_forearm_link">
    <inertial>
      <origin xyz="0 -0.08 0" rpy="0 0 0"/>
      <mass value="0.216"/>
      <inertia ixx="0.000486936" ixy="0" ixz="0" iyy="5.2272e-05" iyz="0" izz="0.000486936"/>
    </inertial>
    <visual name="l_forearm_link_visual_0">
      <origin xyz="0 -0.075 0" rpy="-1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.022" length="0.15"/></geometry>
      <material name="hoap3_white"/>
    </visual>
    <visual name="l_forearm_link_visual_1">
      <origin xyz="0 -0.171 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.025"/></geometry>
      <material name="hoap3_white"/>
    </visual>
    <collision name="l_forearm_link_collision_0">
      <origin xyz="0 -0.075 0" rpy="-1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.022" length="0.15"/></geometry>
    </collision>
    <collision name="l_forearm_link_collision_1">
      <origin xyz="0 -0.171 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.025"/></geometry>
    </collision>
  </link>
  <joint name="l_hand_joint" type="fixed">
    <parent link="l_forearm_link"/>
    <child link="left_hand"/>
    <origin xyz="0 -0.171 0" rpy="0 0 0"/>
  </joint>
  <link name="left_hand"/>
  <transmission name="hoap3_base_x_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="hoap3_base_x">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="hoap3_base_x_motor">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
      <mechanicalReduction>1</mechanicalReduction>
    </actuator>
  </transmission>
  <transmission name="hoap3_base_y_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="hoap3_base_y">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="hoap3_base_y_motor">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
      <mechanicalReduction>1</mechanicalReduction>
    </actuator>
  </transmission>
  <transmission name="hoap3_base_yaw_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="hoap3_base_yaw">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="hoap3_base_yaw_motor">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
      <mechanicalReduction>1</mechanicalReduction>
    </actuator>
  </transmission>
  <transmission name="r_shoulder_pitch_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="r_shoulder_pitch">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="r_shoulder_pitch_motor">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
      <mechanicalReduction>1</mechanicalReduction>
    </actuator>
  </transmission>
  <transmission name="r_shoulder_roll_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="r_shoulder_roll">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="r_shoulder_roll_motor">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
      <mechanicalReduction>1</mechanicalReduction>
    </actuator>
  </transmission>
  <transmission name="r_shoulder_torsion_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="r_shoulder_torsion">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="r_shoulder_torsion_motor">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
      <mechanicalReduction>1</mechanicalReduction>
    </actuator>
  </transmission>
  <transmission name="r_elbow_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="r_elbow">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="r_elbow_motor">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
      <mechanicalReduction>1</mechanicalReduction>
    </actuator>
  </transmission>
  <transmission name="l_shoulder_pitch_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="l_shoulder_pitch">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="l_shoulder_pitch_motor">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
      <mechanicalReduction>1</mechanicalReduction>
    </actuator>
  </transmission>
  <transmission name="l_shoulder_roll_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="l_shoulder_roll">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="l_shoulder_roll_motor">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
      <mechanicalReduction>1</mechanicalReduction>
    </actuator>
  </transmission>
  <transmission name="l_shoulder_torsion_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="l_shoulder_torsion">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="l_shoulder_torsion_motor">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
      <mechanicalReduction>1</mechanicalReduction>
    </actuator>
  </transmission>
  <transmission name="l_elbow_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="l_elbow">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="l_elbow_motor">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
      <mechanicalReduction>1</mechanicalReduction>
    </actuator>
  </transmission>
  <drake:collision_filter_group name="hoap3_self">
    <drake:member link="base"/>
    <drake:member link="chest"/>
    <drake:member link="r_shoulder_pitch_link"/>
    <drake:member link="r_shoulder_roll_link"/>
    <drake:member link="r_upper_arm_link"/>
    <drake:member link="r_forearm_link"/>
    <drake:member link="l_shoulder_pitch_link"/>
    <drake:member link="l_shoulder_roll_link"/>
    <drake:member link="l_upper_arm_link"/>
    <drake:member link="l_forearm_link"/>
    <drake:ignored_collision_filter_group name="hoap3_self"/>
  </drake:collision_filter_group>
</robot>
