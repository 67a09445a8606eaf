<?xml version="1.0"?>
<!--
  The KUKA LBR iiwa 14 of iiwa14.urdf without its rigid gripper (package://drake_dmp/iiwa14/iiwa14_arm.urdf):
  the 7-joint arm for the grasp station's scenario, where the actuated gripper (gripper.urdf) is its own model
  instance welded to iiwa_link_7. The same links, joints, limits and inertias as iiwa14.urdf (the arm of
  drake_dmp.robots.add_iiwa(with_gripper=False)); tests/test_station_scenario.py checks that they agree.
-->
<robot xmlns:drake="http://drake.mit.edu" name="iiwa">
  <material name="iiwa_gray"><color rgba="0.4 0.4 0.4 1" /></material>
  <material name="iiwa_orange"><color rgba="1 0.42 0.04 1" /></material>
  <material name="iiwa_white"><color rgba="0.9 0.9 0.9 1" /></material>
  <material name="gripper_black"><color rgba="0.15 0.15 0.15 1" /></material>
  <link name="iiwa_link_0">
    <inertial>
      <origin xyz="-0.1 0 0.07" rpy="0 0 0" />
      <mass value="5" />
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.06" iyz="0" izz="0.03" />
    </inertial>
    <visual name="iiwa_link_0_visual_0">
      <origin xyz="0 0 0.07875" rpy="0 0 0" />
      <geometry><cylinder radius="0.1" length="0.1575" /></geometry>
      <material name="iiwa_gray" />
    </visual>
    <visual name="iiwa_link_0_visual_1">
      <origin xyz="-0.12 0 0.05" rpy="0 0 0" />
      <geometry><box size="0.1 0.12 0.1" /></geometry>
      <material name="iiwa_gray" />
    </visual>
    <collision name="iiwa_link_0_collision_0">
      <origin xyz="0 0 0.07875" rpy="0 0 0" />
      <geometry><cylinder radius="0.1" length="0.1575" /></geometry>
    </collision>
    <collision name="iiwa_link_0_collision_1">
      <origin xyz="-0.12 0 0.05" rpy="0 0 0" />
      <geometry><box size="0.1 0.12 0.1" /></geometry>
    </collision>
  </link>
  <joint name="iiwa_joint_1" type="revolute">
    <parent link="iiwa_link_0" />
    <child link="iiwa_link_1" />
    <origin xyz="0 0 0.1575" rpy="0 0 0" />
    <axis xyz="0 0 1" />
    <limit lower="-2.96705972839" upper="2.96705972839" effort="320" velocity="1.48353" />
    <dynamics damping="0.5" />
  </joint>
  <link name="iiwa_link_1">
    <inertial>
      <origin xyz="0 -0.03 0.12" rpy="0 0 0" />
      <mass value="5.76" />
      <inertia ixx="0.033" ixy="0" ixz="0" iyy="0.0333" iyz="0" izz="0.0123" />
    </inertial>
    <visual name="iiwa_link_1_visual_0">
      <origin xyz="0 0 0.10125" rpy="0 0 0" />
      <geometry><cylinder radius="0.075" length="0.2025" /></geometry>
      <material name="iiwa_orange" />
    </visual>
    <visual name="iiwa_link_1_visual_1">
      <origin xyz="0 0 0.2025" rpy="0 0 0" />
      <geometry><sphere radius="0.075" /></geometry>
      <material name="iiwa_orange" />
    </visual>
    <collision name="iiwa_link_1_collision_0">
      <origin xyz="0 0 0.10125" rpy="0 0 0" />
      <geometry><cylinder radius="0.075" length="0.2025" /></geometry>
    </collision>
    <collision name="iiwa_link_1_collision_1">
      <origin xyz="0 0 0.2025" rpy="0 0 0" />
      <geometry><sphere radius="0.075" /></geometry>
    </collision>
  </link>
  <joint name="iiwa_joint_2" type="revolute">
    <parent link="iiwa_link_1" />
    <child link="iiwa_link_2" />
    <origin xyz="0 0 0.2025" rpy="1.5707963267948966 0 3.141592653589793" />
    <axis xyz="0 0 1" />
    <limit lower="-2.09439510239" upper="2.09439510239" effort="320" velocity="1.48353" />
    <dynamics damping="0.5" />
  </joint>
  <link name="iiwa_link_2">
    <inertial>
      <origin xyz="0.0003 0.059 0.042" rpy="0 0 0" />
      <mass value="6.35" />
      <inertia ixx="0.0305" ixy="0" ixz="0" iyy="0.0304" iyz="0" izz="0.011" />
    </inertial>
    <visual name="iiwa_link_2_visual_0">
      <origin xyz="0 0.10225 0" rpy="1.5707963267948966 0 0" />
      <geometry><cylinder radius="0.075" length="0.2045" /></geometry>
      <material name="iiwa_white" />
    </visual>
    <visual name="iiwa_link_2_visual_1">
      <origin xyz="0 0.2045 0" rpy="0 0 0" />
      <geometry><sphere radius="0.07" /></geometry>
      <material name="iiwa_white" />
    </visual>
    <collision name="iiwa_link_2_collision_0">
      <origin xyz="0 0.10225 0" rpy="1.5707963267948966 0 0" />
      <geometry><cylinder radius="0.075" length="0.2045" /></geometry>
    </collision>
    <collision name="iiwa_link_2_collision_1">
      <origin xyz="0 0.2045 0" rpy="0 0 0" />
      <geometry><sphere radius="0.07" /></geometry>
    </collision>
  </link>
  <joint name="iiwa_joint_3" type="revolute">
    <parent link="iiwa_link_2" />
    <child link="iiwa_link_3" />
    <origin xyz="0 0.2045 0" rpy="1.5707963267948966 0 3.141592653589793" />
    <axis xyz="0 0 1" />
    <limit lower="-2.96705972839" upper="2.96705972839" effort="176" velocity="1.74533" />
    <dynamics damping="0.5" />
  </joint>
  <link name="iiwa_link_3">
    <inertial>
      <origin xyz="0 0.03 0.13" rpy="0 0 0" />
      <mass value="3.5" />
      <inertia ixx="0.025" ixy="0" ixz="0" iyy="0.0238" iyz="0" izz="0.0076" />
    </inertial>
    <visual name="iiwa_link_3_visual_0">
      <origin xyz="0 0 0.10775" rpy="0 0 0" />
      <geometry><cylinder radius="0.07" length="0.2155" /></geometry>
      <material name="iiwa_orange" />
    </visual>
    <visual name="iiwa_link_3_visual_1">
      <origin xyz="0 0 0.2155" rpy="0 0 0" />
      <geometry><sphere radius="0.07" /></geometry>
      <material name="iiwa_orange" />
    </visual>
    <collision name="iiwa_link_3_collision_0">
      <origin xyz="0 0 0.10775" rpy="0 0 0" />
      <geometry><cylinder radius="0.07" length="0.2155" /></geometry>
    </collision>
    <collision name="iiwa_link_3_collision_1">
      <origin xyz="0 0 0.2155" rpy="0 0 0" />
      <geometry><sphere radius="0.07" /></geometry>
    </collision>
  </link>
  <joint name="iiwa_joint_4" type="revolute">
    <parent link="iiwa_link_3" />
    <child link="iiwa_link_4" />
    <origin xyz="0 0 0.2155" rpy="1.5707963267948966 0 0" />
    <axis xyz="0 0 1" />
    <limit lower="-2.09439510239" upper="2.09439510239" effort="176" velocity="1.30900" />
    <dynamics damping="0.5" />
  </joint>
  <link name="iiwa_link_4">
    <inertial>
      <origin xyz="0 0.067 0.034" rpy="0 0 0" />
      <mass value="3.5" />
      <inertia ixx="0.017" ixy="0" ixz="0" iyy="0.0164" iyz="0" izz="0.006" />
    </inertial>
    <visual name="iiwa_link_4_visual_0">
      <origin xyz="0 0.09225 0" rpy="1.5707963267948966 0 0" />
      <geometry><cylinder radius="0.065" length="0.1845" /></geometry>
      <material name="iiwa_white" />
    </visual>
    <visual name="iiwa_link_4_visual_1">
      <origin xyz="0 0.1845 0" rpy="0 0 0" />
      <geometry><sphere radius="0.065" /></geometry>
      <material name="iiwa_white" />
    </visual>
    <collision name="iiwa_link_4_collision_0">
      <origin xyz="0 0.09225 0" rpy="1.5707963267948966 0 0" />
      <geometry><cylinder radius="0.065" length="0.1845" /></geometry>
    </collision>
    <collision name="iiwa_link_4_collision_1">
      <origin xyz="0 0.1845 0" rpy="0 0 0" />
      <geometry><sphere radius="0.065" /></geometry>
    </collision>
  </link>
  <joint name="iiwa_joint_5" type="revolute">
    <parent link="iiwa_link_4" />
    <child link="iiwa_link_5" />
    <origin xyz="0 0.1845 0" rpy="-1.5707963267948966 3.141592653589793 0" />
    <axis xyz="0 0 1" />
    <limit lower="-2.96705972839" upper="2.96705972839" effort="110" velocity="2.26893" />
    <dynamics damping="0.5" />
  </joint>
  <link name="iiwa_link_5">
    <inertial>
      <origin xyz="0.0001 0.021 0.076" rpy="0 0 0" />
      <mass value="3.5" />
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.0087" iyz="0" izz="0.00449" />
    </inertial>
    <visual name="iiwa_link_5_visual_0">
      <origin xyz="0 0 0.10775" rpy="0 0 0" />
      <geometry><cylinder radius="0.06" length="0.2155" /></geometry>
      <material name="iiwa_orange" />
    </visual>
    <visual name="iiwa_link_5_visual_1">
      <origin xyz="0 0 0.2155" rpy="0 0 0" />
      <geometry><sphere radius="0.06" /></geometry>
      <material name="iiwa_orange" />
    </visual>
    <collision name="iiwa_link_5_collision_0">
      <origin xyz="0 0 0.10775" rpy="0 0 0" />
      <geometry><cylinder radius="0.06" length="0.2155" /></geometry>
    </collision>
    <collision name="iiwa_link_5_collision_1">
      <origin xyz="0 0 0.2155" rpy="0 0 0" />
      <geometry><sphere radius="0.06" /></geometry>
    </collision>
  </link>
  <joint name="iiwa_joint_6" type="revolute">
    <parent link="iiwa_link_5" />
    <child link="iiwa_link_6" />
    <origin xyz="0 0 0.2155" rpy="1.5707963267948966 0 0" />
    <axis xyz="0 0 1" />
    <limit lower="-2.09439510239" upper="2.09439510239" effort="40" velocity="2.35619" />
    <dynamics damping="0.5" />
  </joint>
  <link name="iiwa_link_6">
    <inertial>
      <origin xyz="0 0.0006 0.0004" rpy="0 0 0" />
      <mass value="1.8" />
      <inertia ixx="0.0049" ixy="0" ixz="0" iyy="0.0047" iyz="0" izz="0.0036" />
    </inertial>
    <visual name="iiwa_link_6_visual_0">
      <origin xyz="0 0.0405 0" rpy="1.5707963267948966 0 0" />
      <geometry><cylinder radius="0.055" length="0.081" /></geometry>
      <material name="iiwa_white" />
    </visual>
    <visual name="iiwa_link_6_visual_1">
      <origin xyz="0 0.081 0" rpy="0 0 0" />
      <geometry><sphere radius="0.05" /></geometry>
      <material name="iiwa_white" />
    </visual>
    <collision name="iiwa_link_6_collision_0">
      <origin xyz="0 0.0405 0" rpy="1.5707963267948966 0 0" />
      <geometry><cylinder radius="0.055" length="0.081" /></geometry>
    </collision>
    <collision name="iiwa_link_6_collision_1">
      <origin xyz="0 0.081 0" rpy="0 0 0" />
      <geometry><sphere radius="0.05" /></geometry>
    </collision>
  </link>
  <joint name="iiwa_joint_7" type="revolute">
    <parent link="iiwa_link_6" />
    <child link="iiwa_link_7" />
    <origin xyz="0 0.081 0" rpy="-1.5707963267948966 3.141592653589793 0" />
    <axis xyz="0 0 1" />
    <limit lower="-3.05432619099" upper="3.05432619099" effort="40" velocity="2.35619" />
    <dynamics damping="0.5" />
  </joint>
  <link name="iiwa_link_7">
    <inertial>
      <origin xyz="0 0 0.02" rpy="0 0 0" />
      <mass value="1.2" />
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001" />
    </inertial>
    <visual name="iiwa_link_7_visual_0">
      <origin xyz="0 0 0.0225" rpy="0 0 0" />
      <geometry><cylinder radius="0.045" length="0.045" /></geometry>
      <material name="iiwa_gray" />
    </visual>
    <collision name="iiwa_link_7_collision_0">
      <origin xyz="0 0 0.0225" rpy="0 0 0" />
      <geometry><cylinder radius="0.045" length="0.045" /></geometry>
    </collision>
  </link>
  
  <link name="iiwa_link_ee" />
  <joint name="iiwa_joint_ee" type="fixed">
    <parent link="iiwa_link_7" />
    <child link="iiwa_link_ee" />
    <origin xyz="0 0 0.045" rpy="0 -1.5707963267948966 0" />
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
    <drake:member link="iiwa_link_0" />
    <drake:member link="iiwa_link_1" />
    <drake:member link="iiwa_link_2" />
    <drake:member link="iiwa_link_3" />
    <drake:member link="iiwa_link_4" />
    <drake:member link="iiwa_link_5" />
    <drake:member link="iiwa_link_6" />
    <drake:member link="iiwa_link_7" />
    <drake:ignored_collision_filter_group name="iiwa_self" />
  </drake:collision_filter_group>
</robot>
