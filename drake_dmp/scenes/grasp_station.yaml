# The grasp station of Sec. 3.3 (drake_dmp.station.load_scenario("grasp_station")): the iiwa 14 with an
# actuated parallel gripper, a pedestal table and a free 0.3 kg cylinder standing on it, in one SAP plant.
# Move the object by editing its default_free_body_pose (and the pedestal's weld under it), add an
# obstacle with another add_model / add_weld pair, swap the arm by replacing the iiwa's two directives.
# Lengths in metres, masses in kg, angles in degrees (Drake's Transform), times in seconds.
directives:
- add_model:
    name: iiwa
    file: package://drake_dmp/iiwa14/iiwa14_arm.urdf
- add_weld:
    parent: world
    child: iiwa::iiwa_link_0
- add_model:
    name: wsg
    file: package://drake_dmp/iiwa14/gripper.urdf
    default_joint_positions:                  # open: 0.10 m between the pads (width = q1 - q0)
      gripper_left_finger_joint: [-0.05]
      gripper_right_finger_joint: [0.05]
- add_weld:
    parent: iiwa::iiwa_link_7
    child: wsg::gripper_palm
    X_PC:
      translation: [0.0, 0.0, 0.06]
- add_model:
    name: table
    file: package://drake_dmp/scene/pedestal.sdf
- add_weld:
    parent: world
    child: table::table                       # the centre of the table's top face
    X_PC:
      translation: [0.55, 0.0, 0.19]
- add_model:
    name: object
    file: package://drake_dmp/scene/grasp_cylinder.sdf
    default_free_body_pose:
      object:                                 # the cylinder's centre, standing on the table
        translation: [0.55, 0.0, 0.25]
plant_config:
  time_step: 0.001
  discrete_contact_approximation: sap
  contact_model: point
model_drivers:
  iiwa: !IiwaDriver
    control_mode: torque_only                 # the cabinet adds gravity compensation to the commanded torque
    hand_model_name: wsg
  wsg: !SchunkWsgDriver
    pid_gains: [2000.0, 0.0, 5.0]             # kp, ki, kd of the commanded width
robot_collision_filter: [iiwa, wsg]           # no collisions among the robot's own bodies
arm:
  model_instance: iiwa
  control_model:                              # the controller's and the observer's model is not exact:
    link_mass_error: 0.1                      # each link's mass and inertia off by a factor in [0.9, 1.1]
    gripper_mass_known: false                 # the gripper's 0.14 kg are not in the model
    seed: 0
  torque_noise: {std: 0.5, seed: 0}           # N m of white noise on the joint torques the observer measures
  observer_gain: 50.0
gripper:
  model_instance: wsg
  squeeze_force: 20.0
  kp_constraint: 2000.0
  kd_constraint: 5.0
  command_period: 0.05
  coupler: true
grasp:
  object: object
  table: table
