<?xml version="1.0"?>
<!--
  KUKA LBR iiwa 14 R820 for drake_dmp (package://drake_dmp/iiwa14/iiwa14.urdf).

  Kinematics, joint limits, velocity and effort limits, masses, centres of mass and inertias
  are those of Drake's iiwa14_no_collision.urdf (see /work/shared/ROBOT_FACTS.md); joint
  damping 0.5 N m s/rad. The meshes are replaced by primitive shapes (a cylinder along each
  link plus a sphere at the next joint), used for both visual and collision geometry, so this
  file never needs Drake's remote model package (downloaded at run time, fails offline).

  Every joint iiwa_joint_i (link_{i-1} -> link_i) rotates about the local z axis and has a
  SimpleTransmission, from which Drake's parser creates one JointActuator per joint.
  At q = 0 the arm is straight up and iiwa_link_ee is 1.306 m above iiwa_link_0.

  iiwa_link_ee: the tool flange, fixed to iiwa_link_7 at xyz 0 0 0.045, rpy 0 -pi/2 0; its
  +x axis is the tool (approach) axis, i.e. the +z axis of iiwa_link_7.

  Gripper (the links and joints named gripper_* and grasp_frame; drake_dmp.robots.add_iiwa
  removes them when with_gripper=False): a palm box and two fingers rigidly attached to the
  flange, 0.14 kg in total (palm 0.10 kg, fingers 0.02 kg each), so the arm's 30.61 kg
  (iiwa_link_0 .. iiwa_link_7) are unchanged. The fingers leave a 0.06 m gap along the
  y axis of iiwa_link_7 and reach 0.11 m beyond the flange. grasp_frame is 0.10 m beyond the
  flange along the tool axis, with the orientation of iiwa_link_ee (+x = approach).

  All self-collisions of the robot (arm and gripper) are filtered.
-->
<robot name="iiwa" xmlns:drake="http://drake.mit.edu">
  <material name="iiwa_gray"><color rgba="0.4 0.4 0.4 1"/></material>
  <material name="iiwa_orange"><color rgba="1 0.42 0.04 1"/></material>
  <material name="iiwa_white"><color rgba="0.9 0.9 0.9 1"/></material>
  <material name="gripper_black"><color rgba="0.15 0.15 0.15 1"/></material>
  <link name="iiwa_link_0">
    <inertial>
      <origin xyz="-0.1 0 0.07" rpy="0 0 0"/>
      <mass value="5"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.06" iyz="0" izz="0.03"/>
    </inertial>
    <visual name="iiwa_link_0_visual_0">
      <origin xyz="0 0 0.07875" rpy="0 0 0"/>
      <geometry><cylinder radius="0.1" length="0.1575"/></geometry>
      <material name="iiwa_gray"/>
    </visual>
    <visual name="iiwa_link_0_visual_1">
      <origin xyz="-0.12 0 0.05" rpy="0 0 0"/>
      <geometry><box size="0.1 0.12 0.1"/></geometry>
      <material name="iiwa_gray"/>
    </visual>
    <collision name="iiwa_link_0_collision_0">
      <origin xyz="0 0 0.07875" rpy="0 0 0"/>
      <geometry><cylinder radius="0.1" length="0.1575"/></geometry>
    </collision>
    <collision name="iiwa_link_0_collision_1">
      <origin xyz="-0.12 0 0.05" rpy="0 0 0"/>
      <geometry><box size="0.1 0.12 0.1"/></geometry>
    </collision>
  </link>
  <joint name="iiwa_joint_1" type="revolute">
    <parent link="iiwa_link_0"/>
    <child link="iiwa_link_1"/>
    <origin xyz="0 0 0.1575" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.96705972839" upper="2.96705972839" effort="320" velocity="1.48353"/>
    <dynamics damping="0.5"/>
  </joint>
  <link name="iiwa_link_1">
    <inertial>
      <origin xyz="0 -0.03 0.12" rpy="0 0 0"/>
      <mass value="5.76"/>
      <inertia ixx="0.033" ixy="0" ixz="0" iyy="0.0333" iyz="0" izz="0.0123"/>
    </inertial>
    <visual name="iiwa_link_1_visual_0">
      <origin xyz="0 0 0.10125" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.2025"/></geometry>
      <material name="iiwa_orange"/>
    </visual>
    <visual name="iiwa_link_1_visual_1">
      <origin xyz="0 0 0.2025" rpy="0 0 0"/>
      <geometry><sphere radius="0.075"/></geometry>
      <material name="iiwa_orange"/>
    </visual>
    <collision name="iiwa_link_1_collision_0">
      <origin xyz="0 0 0.10125" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.2025"/></geometry>
    </collision>
    <collision name="iiwa_link_1_collision_1">
      <origin xyz="0 0 0.2025" rpy="0 0 0"/>
      <geometry><sphere radius="0.075"/></geometry>
    </collision>
  </link>
  <joint name="iiwa_joint_2" type="revolute">
    <parent link="iiwa_link_1"/>
    <child link="iiwa_link_2"/>
    <origin xyz="0 0 0.2025" rpy="1.5707963267948966 0 3.141592653589793"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.09439510239" upper="2.09439510239" effort="320" velocity="1.48353"/>
    <dynamics damping="0.5"/>
  </joint>
  <link name="iiwa_link_2">
    <inertial>
      <origin xyz="0.0003 0.059 0.042" rpy="0 0 0"/>
      <mass value="6.35"/>
      <inertia ixx="0.0305" ixy="0" ixz="0" iyy="0.0304" iyz="0" izz="0.011"/>
    </inertial>
    <visual name="iiwa_link_2_visual_0">
      <origin xyz="0 0.10225 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.075" length="0.2045"/></geometry>
      <material name="iiwa_white"/>
    </visual>
    <visual name="iiwa_link_2_visual_1">
      <origin xyz="0 0.2045 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
      <material name="iiwa_white"/>
    </visual>
    <collision name="iiwa_link_2_collision_0">
      <origin xyz="0 0.10225 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.075" length="0.2045"/></geometry>
    </collision>
    <collision name="iiwa_link_2_collision_1">
      <origin xyz="0 0.2045 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
    </collision>
  </link>
  <joint name="iiwa_joint_3" type="revolute">
    <parent link="iiwa_link_2"/>
    <child link="iiwa_link_3"/>
    <origin xyz="0 0.2045 0" rpy="1.5707963267948966 0 3.141592653589793"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.96705972839" upper="2.96705972839" effort="176" velocity="1.74533"/>
    <dynamics damping="0.5"/>
  </joint>
  <link name="iiwa_link_3">
    <inertial>
      <origin xyz="0 0.03 0.13" rpy="0 0 0"/>
      <mass value="3.5"/>
      <inertia ixx="0.025" ixy="0" ixz="0" iyy="0.0238" iyz="0" izz="0.0076"/>
    </inertial>
    <visual name="iiwa_link_3_visual_0">
      <origin xyz="0 0 0.10775" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.2155"/></geometry>
      <material name="iiwa_orange"/>
    </visual>
    <visual name="iiwa_link_3_visual_1">
      <origin xyz="0 0 0.2155" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
      <material name="iiwa_orange"/>
    </visual>
    <collision name="iiwa_link_3_collision_0">
      <origin xyz="0 0 0.10775" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.2155"/></geometry>
    </collision>
    <collision name="iiwa_link_3_collision_1">
      <origin xyz="0 0 0.2155" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
    </collision>
  </link>
  <joint name="iiwa_joint_4" type="revolute">
    <parent link="iiwa_link_3"/>
    <child link="iiwa_link_4"/>
    <origin xyz="0 0 0.2155" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.09439510239" upper="2.09439510239" effort="176" velocity="1.30900"/>
    <dynamics damping="0.5"/>
  </joint>
  <link name="iiwa_link_4">
    <inertial>
      <origin xyz="0 0.067 0.034" rpy="0 0 0"/>
      <mass value="3.5"/>
      <inertia ixx="0.017" ixy="0" ixz="0" iyy="0.0164" iyz="0" izz="0.006"/>
    </inertial>
    <visual name="iiwa_link_4_visual_0">
      <origin xyz="0 0.09225 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.065" length="0.1845"/></geometry>
      <material name="iiwa_white"/>
    </visual>
    <visual name="iiwa_link_4_visual_1">
      <origin xyz="0 0.1845 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.065"/></geometry>
      <material name="iiwa_white"/>
    </visual>
    <collision name="iiwa_link_4_collision_0">
      <origin xyz="0 0.09225 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.065" length="0.1845"/></geometry>
    </collision>
    <collision name="iiwa_link_4_collision_1">
      <origin xyz="0 0.1845 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.065"/></geometry>
    </collision>
  </link>
  <joint name="iiwa_joint_5" type="revolute">
    <parent link="iiwa_link_4"/>
    <child link="iiwa_link_5"/>
    <origin xyz="0 0.1845 0" rpy="-1.5707963267948966 3.141592653589793 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.96705972839" upper="2.96705972839" effort="110" velocity="2.26893"/>
    <dynamics damping="0.5"/>
  </joint>
  <link name="iiwa_link_5">
    <inertial>
      <origin xyz="0.0001 0.021 0.076" rpy="0 0 0"/>
      <mass value="3.5"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.0087" iyz="0" izz="0.00449"/>
    </inertial>
    <visual name="iiwa_link_5_visual_0">
      <origin xyz="0 0 0.10775" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.2155"/></geometry>
      <material name="iiwa_orange"/>
    </visual>
    <visual name="iiwa_link_5_visual_1">
      <origin xyz="0 0 0.2155" rpy="0 0 0"/>
      <geometry><sphere radius="0.06"/></geometry>
      <material name="iiwa_orange"/>
    </visual>
    <collision name="iiwa_link_5_collision_0">
      <origin xyz="0 0 0.10775" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.2155"/></geometry>
    </collision>
    <collision name="iiwa_link_5_collision_1">
      <origin xyz="0 0 0.2155" rpy="0 0 0"/>
      <geometry><sphere radius="0.06"/></geometry>
    </collision>
  </link>
  <joint name="iiwa_joint_6" type="revolute">
    <parent link="iiwa_link_5"/>
    <child link="iiwa_link_6"/>
    <origin xyz="0 0 0.2155" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.09439510239" upper="2.09439510239" effort="40" velocity="2.35619"/>
    <dynamics damping="0.5"/>
  </joint>
  <link name="iiwa_link_6">
    <inertial>
      <origin xyz="0 0.0006 0.0004" rpy="0 0 0"/>
      <mass value="1.8"/>
      <inertia ixx="0.0049" ixy="0" ixz="0" iyy="0.0047" iyz="0" izz="0.0036"/>
    </inertial>
    <visual name="iiwa_link_6_visual_0">
      <origin xyz="0 0.0405 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.055" length="0.081"/></geometry>
      <material name="iiwa_white"/>
    </visual>
    <visual name="iiwa_link_6_visual_1">
      <origin xyz="0 0.081 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
      <material name="iiwa_white"/>
    </visual>
    <collision name="iiwa_link_6_collision_0">
      <origin xyz="0 0.0405 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.055" length="0.081"/></geometry>
    </collision>
    <collision name="iiwa_link_6_collision_1">
      <origin xyz="0 0.081 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
    </collision>
  </link>
  <joint name="iiwa_joint_7" type="revolute">
    <parent link="iiwa_link_6"/>
    <child link="iiwa_link_7"/>
    <origin xyz="0 0.081 0" rpy="-1.5707963267948966 3.141592653589793 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.05432619099" upper="3.05432619099" effort="40" velocity="2.35619"/>
    <dynamics damping="0.5"/>
  </joint>
  <link name="iiwa_link_7">
    <inertial>
      <origin xyz="0 0 0.02" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/>
    </inertial>
    <visual name="iiwa_link_7_visual_0">
      <origin xyz="0 0 0.0225" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.045"/></geometry>
      <material name="iiwa_gray"/>
    </visual>
    <collision name="iiwa_link_7_collision_0">
      <origin xyz="0 0 0.0225" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.045"/></geometry>
    </collision>
  </link>
  <!-- Tool flange frame (massless). -->
  <link name="iiwa_link_ee"/>
  <joint name="iiwa_joint_ee" type="fixed">
    <parent link="iiwa_link_7"/>
    <child link="iiwa_link_ee"/>
    <origin xyz="0 0 0.045" rpy="0 -1.5707963267948966 0"/>
  </joint>
  <!-- Gripper: palm 0.04 x 0.10 x 0.03 m on the flange; fingers 0.02 x 0.012 x 0.08 m. -->
  <link name="gripper_palm">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="9.08333e-05" ixy="0" ixz="0" iyy="2.08333e-05" iyz="0" izz="9.66667e-05"/>
    </inertial>
    <visual name="gripper_palm_visual">
      <geometry><box size="0.04 0.1 0.03"/></geometry>
      <material name="gripper_black"/>
    </visual>
    <collision name="gripper_palm_collision">
      <geometry><box size="0.04 0.1 0.03"/></geometry>
    </collision>
  </link>
  <joint name="gripper_palm_joint" type="fixed">
    <parent link="iiwa_link_7"/>
    <child link="gripper_palm"/>
    <origin xyz="0 0 0.06" rpy="0 0 0"/>
  </joint>
  <link name="gripper_left_finger">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.02"/>
      <inertia ixx="1.09067e-05" ixy="0" ixz="0" iyy="1.13333e-05" iyz="0" izz="9.06667e-07"/>
    </inertial>
    <visual name="gripper_left_finger_visual">
      <geometry><box size="0.02 0.012 0.08"/></geometry>
      <material name="gripper_black"/>
    </visual>
    <collision name="gripper_left_finger_collision">
      <geometry><box size="0.02 0.012 0.08"/></geometry>
    </collision>
  </link>
  <joint name="gripper_left_finger_joint" type="fixed">
    <parent link="gripper_palm"/>
    <child link="gripper_left_finger"/>
    <origin xyz="0 0.036 0.055" rpy="0 0 0"/>
  </joint>
  <link name="gripper_right_finger">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.02"/>
      <inertia ixx="1.09067e-05" ixy="0" ixz="0" iyy="1.13333e-05" iyz="0" izz="9.06667e-07"/>
    </inertial>
    <visual name="gripper_right_finger_visual">
      <geometry><box size="0.02 0.012 0.08"/></geometry>
      <material name="gripper_black"/>
    </visual>
    <collision name="gripper_right_finger_collision">
      <geometry><box size="0.02 0.012 0.08"/></geometry>
    </collision>
  </link>
  <joint name="gripper_right_finger_joint" type="fixed">
    <parent link="gripper_palm"/>
    <child link="gripper_right_finger"/>
    <origin xyz="0 -0.036 0.055" rpy="0 0 0"/>
  </joint>
  <!-- Grasp point between the fingers, 0.10 m beyond the flange (massless). -->
  <link name="grasp_frame"/>
  <joint name="grasp_frame_joint" type="fixed">
    <parent link="iiwa_link_7"/>
    <child link="grasp_frame"/>
    <origin xyz="0 0 0.145" rpy="0 -1.5707963267948966 0"/>
  </joint>
  <transmission name="iiwa_tran_1">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="iiwa_joint_1">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="iiwa_motor_1">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
      <mechanicalReduction>1</mechanicalReduction>
    </actuator>
  </transmission>
  <transmission name="iiwa_tran_2">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="iiwa_joint_2">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="iiwa_motor_2">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
      <mechanicalReduction>1</mechanicalReduction>
    </actuator>
  </transmission>
  <transmission name="iiwa_tran_3">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="iiwa_joint_3">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="iiwa_motor_3">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
      <mechanicalReduction>1</mechanicalReduction>
    </actuator>
  </transmission>
  <transmission name="iiwa_tran_4">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="iiwa_joint_4">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="iiwa_motor_4">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
      <mechanicalReduction>1</mechanicalReduction>
    </actuator>
  </transmission>
  <transmission name="iiwa_tran_5">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="iiwa_joint_5">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="iiwa_motor_5">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
      <mechanicalReduction>1</mechanicalReduction>
    </actuator>
  </transmission>
  <transmission name="iiwa_tran_6">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="iiwa_joint_6">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="iiwa_motor_6">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
      <mechanicalReduction>1</mechanicalReduction>
    </actuator>
  </transmission>
  <transmission name="iiwa_tran_7">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="iiwa_joint_7">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="iiwa_motor_7">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
      <mechanicalReduction>1</mechanicalReduction>
    </actuator>
  </transmission>
  <drake:collision_filter_group name="iiwa_self">
    <drake:member link="iiwa_link_0"/>
    <drake:member link="iiwa_link_1"/>
    <drake:member link="iiwa_link_2"/>
    <drake:member link="iiwa_link_3"/>
    <drake:member link="iiwa_link_4"/>
    <drake:member link="iiwa_link_5"/>
    <drake:member link="iiwa_link_6"/>
    <drake:member link="iiwa_link_7"/>
    <drake:member link="gripper_palm"/>
    <drake:member link="gripper_left_finger"/>
    <drake:member link="gripper_right_finger"/>
    <drake:ignored_collision_filter_group name="iiwa_self"/>
  </drake:collision_filter_group>
</robot>
