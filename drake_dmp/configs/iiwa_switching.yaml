# Configuration of the paper's switching experiment (Forte et al. 2012, Sec. 3.3) on our iiwa 14 as a physical
# grasp on the grasp station, drake_dmp.experiments.iiwa_switching.IiwaSwitchingConfig. Loaded with pydrake's
# yaml_load_typed (unknown keys are errors): "quick" by default, "full" with --full. Lengths in metres, angles in
# degrees, times in seconds; points "in O" are in the object frame (origin p_WO, the object's centre in the
# scenario, world axes). Keys not given keep the dataclass defaults. The station -- the arm, gripper, table and
# object, the arm's inexact model and torque noise, the outcome rules -- is the scenario (drake_dmp/scenes/, or a
# file of your own: drake_dmp.station.load_scenario). Both sizes use the paper's 144 demonstrations; they differ in
# the N swept by leave-one-out, the campaign's size and the number of demonstrations replayed in the contact
# simulation.

quick:
  scenario: grasp_station           # the station (drake_dmp/scenes/grasp_station.yaml): the object at p_WO
  approach_angle_deg: 45.0          # approach axis within 45 deg of +y (right) / -y (left)
  pregrasp_distance: 0.10           # straight final approach
  side_waypoint: [0.0, 0.20, 0.0]   # in O, y mirrored per side: beside the object, at its height
  grid_shape: [4, 6, 3]             # 72 start points per side
  region_lo: [-0.10, 0.15, 0.0]     # start region in O (x, |y|, z): beside the object, 0-10 cm above its centre
  region_hi: [0.10, 0.40, 0.10]
  n_basis: [10, 18, 27]             # leave-one-out candidates
  query_period: 0.03                # the paper's 0.03 s
  switcher:                         # switch to LOW above 8 N m of ||tau_ext||, back to HIGH after 0.2 s below 4
    threshold_high: 8.0
    threshold_low: 4.0
    release_dwell: 0.2
  grasp:                            # close at the end of the reach, lift 10 cm, hold
    phase_end: 0.1
    speed: 0.02
    close_duration: 0.5
    lift_W: [0.0, 0.0, 0.10]
    lift_duration: 1.0
    open_command: 0.10              # the gripper's command, the width between the pads (m): open ...
    closed_command: 0.0             # ... and closed (the fingers stop on the object and squeeze it)
  push_body: iiwa_link_7            # the pushes act on the last link, at the palm
  max_time: 12.0
  processes: 2
  campaign:
    variants: [generalized, single_restart, single_continue, goal_only]
    cross_side_runs: 4               # quick: 4 + 1 + 1 runs per variant (the main job's 5-minute budget)
    same_side_runs: 1
    no_push_runs: 1
    seed: 2                         # new with the pushes sized by distance (seed 1 diagnosed the time-sized ones)
    threshold_margin: 1.5           # every push makes >= 1.5 x the switching threshold at the planned configuration
    cross_side:                     # a guided push: up, across until the hand is on the other side, down there
      force_n: [30.0, 40.0]
      duration_s: [1.5, 1.5]        # the across leg's timeout: it ends once the push point is across_m beyond
      across_m: [0.15, 0.30]        # the object's x-z plane on the other side (checked every 5 ms)
      t_start_s: [0.2, 0.8]
      azimuth_deg: [-20.0, 20.0]
      elevation_deg: [0.0, 10.0]
      up_s: [0.25, 0.35]
      down_s: [0.4, 0.55]
    same_side:                      # one push away from the object's x-z plane
      force_n: [15.0, 30.0]
      duration_s: [0.3, 0.6]
      t_start_s: [0.2, 0.8]
      azimuth_deg: [-45.0, 45.0]
      elevation_deg: [0.0, 30.0]
      up_s: [0.0, 0.0]
      down_s: [0.0, 0.0]
    demo_replays: 2                 # demonstrations replayed in the contact simulation (all are checked on the geometry)

full:
  scenario: grasp_station           # the station (drake_dmp/scenes/grasp_station.yaml): the object at p_WO
  approach_angle_deg: 45.0
  pregrasp_distance: 0.10
  side_waypoint: [0.0, 0.20, 0.0]
  grid_shape: [4, 6, 3]
  region_lo: [-0.10, 0.15, 0.0]
  region_hi: [0.10, 0.40, 0.10]
  n_basis: [6, 10, 14, 18, 22, 27, 34]
  query_period: 0.03
  switcher:                         # switch to LOW above 8 N m of ||tau_ext||, back to HIGH after 0.2 s below 4
    threshold_high: 8.0
    threshold_low: 4.0
    release_dwell: 0.2
  max_time: 12.0
  processes: 2
  campaign:
    variants: [generalized, single_restart, single_continue, goal_only]
    cross_side_runs: 100
    same_side_runs: 25
    no_push_runs: 10
    seed: 2
    demo_replays: 144
