# Configuration of the paper's Sec. 3.2 (HOAP-3 reaching and grasping with vision, in Drake):
# drake_dmp.experiments.hoap3_vision.Hoap3VisionConfig, loaded with pydrake's yaml_load_typed
# (unknown keys are errors): "quick" by default, "full" with --full. Lengths in metres, angles in
# degrees, points in the HOAP-3 CHEST frame (x forward, y left, z up) unless said otherwise.
# Keys not given keep the dataclass defaults (see the module docstring for every field).

quick:
  box_lo: [0.175, -0.22, -0.09]     # training box: the paper's 30 x 30 x 10 cm scaled by 0.6
  box_hi: [0.235, -0.04, 0.09]      #   (the 6 cm along the reach direction x)
  lattice_shape: [3, 7, 7]          # 3 cm lattice, 147 nodes
  n_demos: 140                      # 140 demonstrated (the paper's number)
  start_point: [0.15, -0.15, -0.16] # hand low in front of the body
  rest_posture_deg: [50.0, -45.0, -60.0, -90.0]
  demo_seed: 0
  vision:
    bias_mean_magnitude: 0.018      # the paper's 1.8 cm systematic error
    noise_std: 0.002
    bias_seed: 0
  loo_n_basis: [6, 10, 18, 27, 40]  # quick (full: 12 values)
  accuracy_spacing: 0.01            # the paper's 1 cm test grid (2527 points; cheap)
  goal_filter_time_constant: 0.1
  behaviours: [static, accuracy, moving, walking, left_arm, faults, camera]
  camera:                           # the rendered stereo head (VTK): detection + triangulation in the loop
    recalibration_seed: 1           # a new draw of the calibration error (head.calibration_seed is 0)
    accuracy_spacing: 0.02          # rendered accuracy map: 2 cm grid at the quick size (400 renders)
    query_filter_time_constant: 0.05
    compare_no_filter: [static]     # the no-filter baseline of the camera loops (full: static and moving)
    compare_largest_blob: true      # the distractor also with a detector that takes the largest blob (fails)

full:
  box_lo: [0.175, -0.22, -0.09]
  box_hi: [0.235, -0.04, 0.09]
  lattice_shape: [3, 7, 7]
  n_demos: 140
  start_point: [0.15, -0.15, -0.16]
  rest_posture_deg: [50.0, -45.0, -60.0, -90.0]
  demo_seed: 0
  vision:
    bias_mean_magnitude: 0.018
    noise_std: 0.002
    bias_seed: 0
  loo_n_basis: [6, 9, 12, 15, 18, 21, 24, 27, 30, 33, 36, 39]
  accuracy_spacing: 0.01
  goal_filter_time_constant: 0.1
  behaviours: [static, accuracy, moving, walking, left_arm, faults, camera]
  camera:
    recalibration_seed: 1
    accuracy_spacing: 0.01          # the paper's 1 cm grid, rendered (2527 stereo pairs)
    query_filter_time_constant: 0.05
    compare_no_filter: [static, moving]
    compare_largest_blob: true
