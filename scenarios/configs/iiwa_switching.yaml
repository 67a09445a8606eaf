# Configuration of the paper's switching experiment (Forte et al. 2012, Sec. 3.3) on our iiwa 14,
# drake_dmp.experiments.iiwa_switching.IiwaSwitchingConfig. Loaded with pydrake's yaml_load_typed
# (unknown keys are errors): "quick" by default, "full" with --full. Lengths in metres, angles in
# degrees, times in seconds; points "in O" are in the object frame (origin p_WO, world axes).
# Both sizes use the paper's 144 demonstrations; they differ in the N swept by leave-one-out and
# in the number of randomized pushes.

quick:
  p_WO: [0.55, 0.0, 0.25]           # the object's centre = the grasp point
  approach_angle_deg: 45.0          # approach axis within 45 deg of +y (right) / -y (left)
  pregrasp_distance: 0.10           # straight final approach
  side_waypoint: [0.0, 0.20, 0.15]  # in O, y mirrored per side: the path goes around the object
  grid_shape: [4, 6, 3]             # 72 start points per side
  region_lo: [-0.15, 0.05, 0.15]    # start region in O (x, |y|, z)
  region_hi: [0.15, 0.40, 0.35]
  duration_offset: 1.6              # T = (1.6 s + 2.5 s/m x path length)(1 +- 3 %)
  duration_per_metre: 2.5
  duration_jitter: 0.03
  deviation: 0.005                  # smooth random deviation of each demonstrated path (m)
  sample_rate: 500.0
  ik_rate: 100.0
  seed: 0
  n_basis: [10, 18, 27]             # leave-one-out candidates
  loo_tolerance: 0.05
  query_period: 0.03                # the paper's 0.03 s
  selector_hysteresis: 0.03
  query_margin: 0.05
  grasp_tolerance: 0.01
  grasp_speed: 0.02
  settle_time: 1.0
  max_time: 12.0
  log_period: 0.002
  scenarios: [no_push, same_side, cross_side, two_pushes, final_approach]
  baseline: true
  batch_runs: 12                    # randomized pushes
  processes: 2
  batch_seed: 1
  random_push:
    force_n: [15.0, 30.0]
    duration_s: [0.3, 0.8]
    t_start_s: [0.2, 1.6]
    elevation_deg: 20.0
    ramp_s: 0.05
    start_inset: 0.03

full:
  p_WO: [0.55, 0.0, 0.25]
  approach_angle_deg: 45.0
  pregrasp_distance: 0.10
  side_waypoint: [0.0, 0.20, 0.15]
  grid_shape: [4, 6, 3]
  region_lo: [-0.15, 0.05, 0.15]
  region_hi: [0.15, 0.40, 0.35]
  duration_offset: 1.6
  duration_per_metre: 2.5
  duration_jitter: 0.03
  deviation: 0.005
  sample_rate: 500.0
  ik_rate: 100.0
  seed: 0
  n_basis: [6, 10, 14, 18, 22, 27, 34]
  loo_tolerance: 0.05
  query_period: 0.03
  selector_hysteresis: 0.03
  query_margin: 0.05
  grasp_tolerance: 0.01
  grasp_speed: 0.02
  settle_time: 1.0
  max_time: 12.0
  log_period: 0.002
  scenarios: [no_push, same_side, cross_side, two_pushes, final_approach]
  baseline: true
  batch_runs: 60
  processes: 2
  batch_seed: 1
  random_push:
    force_n: [15.0, 30.0]
    duration_s: [0.3, 0.8]
    t_start_s: [0.2, 1.6]
    elevation_deg: 20.0
    ramp_s: 0.05
    start_inset: 0.03
