# The iiwa 14 alone with its rigid gripper (drake_dmp.station.load_scenario("iiwa")), welded at the origin, driven
# in torque mode (the driver adds gravity compensation), an exact model and noise-free torque sensing.
directives:
- add_model:
    name: iiwa
    file: package://drake_dmp/iiwa14/iiwa14.urdf
- add_weld:
    parent: world
    child: iiwa::iiwa_link_0
plant_config:
  time_step: 0.001
  discrete_contact_approximation: sap
model_drivers:
  iiwa: !IiwaDriver
    control_mode: torque_only
arm:
  model_instance: iiwa
