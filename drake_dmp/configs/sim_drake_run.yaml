# Configuration of the Drake run of Sec. 3.1 (the generalized reaches on the HOAP-3 arm),
# drake_dmp.experiments.sim_drake_run.SimDrakeRunConfig. Loaded by drake-dmp reproduce
# with pydrake's yaml_load_typed (unknown keys are errors): "quick" by default, "full" with
# --full. Queries in the task frame R of sim_generalization.yaml (m).

quick:
  n_basis: 18                # the paper's N
  n_queries: 4               # well-spread cell centres of the 3.1 training grid
  loop:                      # drake_dmp.systems.builders.ClosedLoopConfig
    robot: hoap3_right_arm
    time_step: 0.001         # 1 ms plant; the simulator's fixed explicit-Euler step
    sampled_query: true      # SampledGprQuerySystem every query_period (the paper's 30 Hz)
    query_period: 0.03
    log_period: 0.001        # every plant step logged once
  settle_time: 0.5           # simulated time after tau (s)
  meshcat: true              # a self-contained Meshcat replay page next to the report
  meshcat_file: meshcat_sim_reaches.html
  meshcat_gap: 0.5

full:
  n_basis: 18
  n_queries: 4
  loop:
    robot: hoap3_right_arm
    time_step: 0.001
    sampled_query: true
    query_period: 0.03
    log_period: 0.001
  settle_time: 0.5
  meshcat: true
  meshcat_file: meshcat_sim_reaches.html
  meshcat_gap: 0.5
