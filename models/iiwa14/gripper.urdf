<?xml version="1.0"?>
<!--
  Parallel gripper for the iiwa 14 of drake_dmp (package://drake_dmp/iiwa14/gripper.urdf): a palm
  and two actuated prismatic fingers, welded onto iiwa_link_7 by drake_dmp.robots.add_iiwa_gripper
  at xyz 0 0 0.06 (where the rigid gripper of iiwa14.urdf sits). Loaded together with
  add_iiwa(with_gripper=False): the arm keeps its 7 joints, the gripper is its own model instance.

  Frames (the palm frame P is iiwa_link_7's frame shifted by 0.06 m along its z, the approach axis):
  * gripper_palm: box 0.04 x 0.12 x 0.03 m centred at P (its front face at z_P = 0.015), 0.10 kg.
  * gripper_left_finger_joint (q0) and gripper_right_finger_joint (q1): prismatic along -y_P, with
    the conventions of Drake's Schunk WSG controllers: q0 = q1 = 0 is the two pads touching at the
    centre, open means q0 < 0 < q1, and the width between the pads is q1 - q0 (the left pad's face is
    at y_P = -q0, the right pad's at y_P = -q1). Limits: q0 in [-0.055, 0], q1 in [0, 0.055]
    (widths up to 0.11 m; the station opens to 0.10 m). Effort limit 80 N each. Joint damping
    100 N s/m (SAP treats it implicitly): against the 20 N squeeze a finger closes at 0.2 m/s, as a
    real parallel gripper does; without it the light fingers struck the object at about 4 m/s.
  * each finger: a bar 0.02 x 0.012 x 0.11 m from the palm face to z_P = 0.125, and on its inner
    side a pad 0.024 x 0.004 x 0.04 m centred at z_P = 0.085 (the contact surface); 0.02 kg each, so
    the gripper weighs 0.14 kg like the rigid gripper of iiwa14.urdf (the lumped model the
    controllers use).
  * grasp_frame: at z_P = 0.085, the point midway between the pads' centres (0.10 m beyond the
    flange, 0.145 m from iiwa_link_7's origin, like iiwa14.urdf's grasp_frame), oriented like
    iiwa_link_ee (+x = approach).

  Contact: pads mu = 1.0 (mu_static = mu_dynamic), palm and bars mu = 0.5; point contact stiffness
  of the pads 1e5 N/m (see drake_dmp.systems.builders.station). Collisions among the robot's own
  bodies (arm and gripper) are filtered by the station.
-->
<robot name="gripper" xmlns:drake="http://drake.mit.edu">
  <material name="gripper_black"><color rgba="0.15 0.15 0.15 1"/></material>
  <material name="gripper_pad"><color rgba="0.2 0.3 0.7 1"/></material>
  <link name="gripper_palm">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="1.275e-04" ixy="0" ixz="0" iyy="2.08333e-05" iyz="0" izz="1.33333e-04"/>
    </inertial>
    <visual name="gripper_palm_visual">
      <geometry><box size="0.04 0.12 0.03"/></geometry>
      <material name="gripper_black"/>
    </visual>
    <collision name="gripper_palm_collision">
      <geometry><box size="0.04 0.12 0.03"/></geometry>
      <drake:proximity_properties>
        <drake:mu_dynamic value="0.5"/>
        <drake:mu_static value="0.5"/>
      </drake:proximity_properties>
    </collision>
  </link>
  <link name="gripper_left_finger">
    <inertial>
      <origin xyz="0 0.01 0.07" rpy="0 0 0"/>
      <mass value="0.02"/>
      <inertia ixx="2.04067e-05" ixy="0" ixz="0" iyy="2.08333e-05" iyz="0" izz="9.06667e-07"/>
    </inertial>
    <visual name="gripper_left_finger_bar_visual">
      <origin xyz="0 0.01 0.07" rpy="0 0 0"/>
      <geometry><box size="0.02 0.012 0.11"/></geometry>
      <material name="gripper_black"/>
    </visual>
    <visual name="gripper_left_finger_pad_visual">
      <origin xyz="0 0.002 0.085" rpy="0 0 0"/>
      <geometry><box size="0.024 0.004 0.04"/></geometry>
      <material name="gripper_pad"/>
    </visual>
    <collision name="gripper_left_finger_bar_collision">
      <origin xyz="0 0.01 0.07" rpy="0 0 0"/>
      <geometry><box size="0.02 0.012 0.11"/></geometry>
      <drake:proximity_properties>
        <drake:mu_dynamic value="0.5"/>
        <drake:mu_static value="0.5"/>
      </drake:proximity_properties>
    </collision>
    <collision name="gripper_left_finger_pad_collision">
      <origin xyz="0 0.002 0.085" rpy="0 0 0"/>
      <geometry><box size="0.024 0.004 0.04"/></geometry>
      <drake:proximity_properties>
        <drake:mu_dynamic value="1.0"/>
        <drake:mu_static value="1.0"/>
        <drake:point_contact_stiffness value="100000"/>
      </drake:proximity_properties>
    </collision>
  </link>
  <joint name="gripper_left_finger_joint" type="prismatic">
    <parent link="gripper_palm"/>
    <child link="gripper_left_finger"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.055" upper="0" effort="80" velocity="0.5"/>
    <dynamics damping="100"/>
  </joint>
  <link name="gripper_right_finger">
    <inertial>
      <origin xyz="0 -0.01 0.07" rpy="0 0 0"/>
      <mass value="0.02"/>
      <inertia ixx="2.04067e-05" ixy="0" ixz="0" iyy="2.08333e-05" iyz="0" izz="9.06667e-07"/>
    </inertial>
    <visual name="gripper_right_finger_bar_visual">
      <origin xyz="0 -0.01 0.07" rpy="0 0 0"/>
      <geometry><box size="0.02 0.012 0.11"/></geometry>
      <material name="gripper_black"/>
    </visual>
    <visual name="gripper_right_finger_pad_visual">
      <origin xyz="0 -0.002 0.085" rpy="0 0 0"/>
      <geometry><box size="0.024 0.004 0.04"/></geometry>
      <material name="gripper_pad"/>
    </visual>
    <collision name="gripper_right_finger_bar_collision">
      <origin xyz="0 -0.01 0.07" rpy="0 0 0"/>
      <geometry><box size="0.02 0.012 0.11"/></geometry>
      <drake:proximity_properties>
        <drake:mu_dynamic value="0.5"/>
        <drake:mu_static value="0.5"/>
      </drake:proximity_properties>
    </collision>
    <collision name="gripper_right_finger_pad_collision">
      <origin xyz="0 -0.002 0.085" rpy="0 0 0"/>
      <geometry><box size="0.024 0.004 0.04"/></geometry>
      <drake:proximity_properties>
        <drake:mu_dynamic value="1.0"/>
        <drake:mu_static value="1.0"/>
        <drake:point_contact_stiffness value="100000"/>
      </drake:proximity_properties>
    </collision>
  </link>
  <joint name="gripper_right_finger_joint" type="prismatic">
    <parent link="gripper_palm"/>
    <child link="gripper_right_finger"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="0.055" effort="80" velocity="0.5"/>
    <dynamics damping="100"/>
  </joint>
  <!-- Midway between the pads' centres (massless). -->
  <link name="grasp_frame"/>
  <joint name="grasp_frame_joint" type="fixed">
    <parent link="gripper_palm"/>
    <child link="grasp_frame"/>
    <origin xyz="0 0 0.085" rpy="0 -1.5707963267948966 0"/>
  </joint>
  <transmission name="gripper_left_finger_tran">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="gripper_left_finger_joint">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="gripper_left_finger_motor">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
      <mechanicalReduction>1</mechanicalReduction>
    </actuator>
  </transmission>
  <transmission name="gripper_right_finger_tran">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="gripper_right_finger_joint">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="gripper_right_finger_motor">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
      <mechanicalReduction>1</mechanicalReduction>
    </actuator>
  </transmission>
</robot>
