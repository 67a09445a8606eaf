# Configuration of the paper's simulated generalization experiment (Forte et al. 2012, Sec. 3.1),
# drake_dmp.experiments.sim_generalization.SimGeneralizationConfig. Loaded by
# drake-dmp reproduce with pydrake's yaml_load_typed (unknown keys are errors):
# "quick" by default, "full" with --full. Lengths in metres, angles in degrees; points in the
# task frame R = the HOAP-3 CHEST frame translated by p_CR (see the module docstring).

quick:
  p_CR: [0.09, 0.0, -0.14]          # R origin in CHEST; the box lies in front of the right shoulder
  box_lo: [0.10, -0.19, 0.08]       # the paper's training box
  box_hi: [0.16, -0.07, 0.20]
  train_spacing: 0.03               # 3 x 5 x 5 = 75 reaches
  test_spacing: 0.01                # 7 x 13 x 13 = 1183 goal-error queries
  extension_margin: 0.04            # goal-error sweep outside the box
  start_point: [0.08, -0.13, 0.02]  # hand low in front of the body
  rest_posture_deg: [50.0, -45.0, -60.0, -90.0]   # IK redundancy rule (pitch, roll, torsion, elbow)
  duration_offset: 0.8              # T = 0.8 s + 3 s/m * distance
  duration_per_metre: 3.0
  sample_rate: 500.0
  n_basis: [6, 10, 14, 18, 27, 40]
  compare_n_basis: 18
  methods: [mpg, rtg]
  gpr_hyperparams_from: goal        # "goal": ML on (tau, g), shared by all parameters; "all"
  compare_all_parameter_ml: true
  timing_repeats_mpg: 300
  timing_repeats_rtg: 7

full:
  p_CR: [0.09, 0.0, -0.14]
  box_lo: [0.10, -0.19, 0.08]
  box_hi: [0.16, -0.07, 0.20]
  train_spacing: 0.03
  test_spacing: 0.01
  extension_margin: 0.04
  start_point: [0.08, -0.13, 0.02]
  rest_posture_deg: [50.0, -45.0, -60.0, -90.0]
  duration_offset: 0.8
  duration_per_metre: 3.0
  sample_rate: 500.0
  n_basis: [6, 8, 10, 12, 14, 16, 18, 20, 22, 24, 26, 28, 30, 32, 34, 36, 38, 40]
  compare_n_basis: 18
  methods: [mpg, rtg]
  gpr_hyperparams_from: goal
  compare_all_parameter_ml: true
  timing_repeats_mpg: 1000
  timing_repeats_rtg: 15
