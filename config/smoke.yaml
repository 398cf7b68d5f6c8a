# CI's smoke run: both scenes, three combinations each, ten c0 steps, two shards per scene.
#   snakemake -j2 --configfile config/smoke.yaml
# Snakemake merges a --configfile into config/config.yaml key by key; this file sets every key
# it relies on, so the merged config is this one.

scenes:
  pressure:
    description: Smoke test of the pressure scene (three of the paper's combinations).
    vary:
      tension_pN_per_nm: {min: 0.003, max: 0.15, steps: 30}
      radius_nm: {min: 25.0, max: 500.0, steps: 41}
      pressure_pN_per_nm2: {min: 0.0, max: 3.0e-4, steps: 30}
    fixed:
      rigidity_ratio: 1.0
      kappa_pN_nm: 320.0
      edge_steepness: 20.0
      gaussian_modulus_step: 0.0
    c0_per_nm: {min: 0.0, max: 0.07, steps: 10}
    sampling:
      combos_file: config/smoke_combos_pressure.csv
  rigidity:
    description: Smoke test of the rigidity scene (three of the paper's combinations).
    vary:
      tension_pN_per_nm: {min: 0.003, max: 0.15, steps: 30}
      radius_nm: {min: 25.0, max: 500.0, steps: 41}
      rigidity_ratio: {min: 0.125, max: 1.25, steps: 30}
    fixed:
      pressure_pN_per_nm2: 0.0
      kappa_pN_nm: 320.0
      edge_steepness: 20.0
      gaussian_modulus_step: 0.0
    c0_per_nm: {min: 0.0, max: 0.07, steps: 10}
    sampling:
      combos_file: config/smoke_combos_rigidity.csv

solver:
  preset: balanced # budmap.presets: fast, balanced, accurate, reference, paper
  seconds_per_grid_point: 0.05 # sizes the solve jobs' runtime request only

sharding:
  combos_per_shard: 2

split:
  train: 0.8
  validation: 0.1
  test: 0.1
  seed: 23

figures:
  at:
    pressure: {radius_nm: 96.25, pressure_pN_per_nm2: 1.5e-4}
    rigidity: {radius_nm: 96.25, rigidity_ratio: 1.0}
  threshold: 0.5
  radius_bins: [0.0, 0.3, 0.5, 1.0]
  normalised_radii: [0.15, 0.4, 0.7]
  map_points: 20
  truth_slice:
    tension_steps: 4
    band_steps: 1
    target_agreement: 0.97
  solver_benchmark: resources/solver_benchmark.csv
  tier_benchmark: resources/tier_benchmark.csv

training:
  preset: smoke
  compare_with_paper: true # the smoke run keeps the paper comparison tested
  seed: 23
  threads: 1
  memory_mb: 2000
  device: cpu
  knn_neighbors: 3
  flat_height_nm: 0.01
  presets:
    # The default preset's models, cut to a few epochs: smoke checks the plumbing, not the scores.
    smoke:
      runtime_minutes: 5
      xgb:
        objective: binary:logistic
        learning_rate: 0.1
        max_depth: 4
        min_child_weight: 1
        gamma: 0.0
        subsample: 0.8
        colsample_bytree: 1.0
        n_estimators: 50
        tree_method: hist
        max_bin: 256
        early_stopping_rounds: 10
        monotone_increasing_in_c0: true
      nn_classifier:
        layers: [{dense: 32}, {dense: 32}, {dropout: 0.1}]
        activation: silu
        learning_rate: 0.003
        weight_decay: 0.0001
        batch_size: 64
        max_epochs: 20
        schedule: onecycle
        resample_ratio: 7
        monitor: none
      regressors:
        paper:
          layers: [{dense: 20}, {dense: 20}, {dense: 100}, {dropout: 0.25}, {dense: 100}, {dropout: 0.25}, {dense: 100}, {dense: 20}]
          activation: relu
          learning_rate: 0.003
          batch_size: 64
          max_epochs: 20
          patience: 5
          schedule: onecycle
          loss: mae
          target: nm
        scaled:
          layers: [{dense: 64}, {dense: 64}]
          activation: silu
          learning_rate: 0.003
          weight_decay: 0.0001
          batch_size: 64
          max_epochs: 20
          patience: 5
          schedule: onecycle
          loss: mae
          target: radius_standardised
          clamp_r_nonnegative: true
