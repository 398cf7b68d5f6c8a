# budmap default configuration: the paper's two studies on the paper's own parameter combinations.
# Every key is described (with its default) in workflow/schemas/config.schema.yaml.

scenes:
  pressure:
    description: Tension x radius x patch pressure (the paper's first study).
    vary:
      tension_pN_per_nm: {min: 0.003, max: 0.15, steps: 30}
      radius_nm: {min: 25.0, max: 500.0, steps: 41}
      pressure_pN_per_nm2: {min: 0.0, max: 3.0e-4, steps: 30}
    fixed:
      rigidity_ratio: 1.0
      kappa_pN_nm: 320.0
      edge_steepness: 20.0
      gaussian_modulus_step: 0.0
    c0_per_nm: {min: 0.0, max: 0.07, steps: 100}
    sampling:
      combos_file: resources/paper_combos_pressure.csv
  rigidity:
    description: Tension x radius x patch rigidity ratio (the paper's second study).
    vary:
      tension_pN_per_nm: {min: 0.003, max: 0.15, steps: 30}
      radius_nm: {min: 25.0, max: 500.0, steps: 41}
      rigidity_ratio: {min: 0.125, max: 1.25, steps: 30}
    fixed:
      pressure_pN_per_nm2: 0.0
      kappa_pN_nm: 320.0
      edge_steepness: 20.0
      gaussian_modulus_step: 0.0
    c0_per_nm: {min: 0.0, max: 0.07, steps: 100}
    sampling:
      combos_file: resources/paper_combos_rigidity.csv

solver:
  preset: balanced # budmap.presets: fast, balanced, accurate, reference, paper
  follow_folds: true # pass snap-through folds, keep every branch (budmap.folds)
  label_policy: first # or lowest_energy: which solution labels a grid point with several
  fold_work_budget: 3.0 # fold passing may spend this x the solver work of the plain sweep
  seconds_per_grid_point: 0.05 # sizes the solve jobs' runtime request only

sharding:
  combos_per_shard: 20

split:
  train: 0.8
  validation: 0.1
  test: 0.1
  seed: 23

training:
  preset: default
  compare_with_paper: false # true: also regressor_paper and its error figure (the paper's comparison)
  seed: 23
  threads: 1
  memory_mb: 4000
  device: auto
  knn_neighbors: 5
  flat_height_nm: 0.01
  boundary: # the boundary models (rule train_boundary; docs/boundary.md)
    folds: 5
    transform: scaled
    pieces: true
  presets:
    # The paper's training exactly (Table 1, sections 2.4.3 and 2.5): about an hour per network.
    paper:
      runtime_minutes: 240
      xgb:
        objective: binary:logistic
        learning_rate: 0.01
        max_depth: 100
        min_child_weight: 10
        gamma: 1.0
        subsample: 0.2
        colsample_bytree: 0.9
        n_estimators: 700
        tree_method: hist
        max_bin: 256
        early_stopping_rounds: null
        monotone_increasing_in_c0: false
      nn_classifier:
        layers: [{dense: 10}, {dense: 100}, {dense: 100}, {dropout: 0.5}, {dense: 10}]
        activation: relu
        learning_rate: 0.001
        weight_decay: 0.0
        batch_size: 32
        max_epochs: 4000
        patience: 200
        schedule: none
        resample_ratio: 7
        monitor: auprc
      regressors:
        paper:
          layers: [{dense: 20}, {dense: 20}, {dense: 100}, {dropout: 0.25}, {dense: 100}, {dropout: 0.25}, {dense: 100}, {dense: 20}]
          activation: relu
          learning_rate: 0.001
          weight_decay: 0.0
          batch_size: 64
          max_epochs: 4000
          patience: 200
          schedule: none
          loss: mae
          target: nm
          clamp_r_nonnegative: false
    # Ours: far faster (batch 256, onecycle schedule, <= 300-400 epochs, 1 thread) and as good or
    # better; the numbers behind each choice are in benchmarks/training.py's output (issue 4 notes).
    # xgb: shallower trees with early stopping on validation AUPRC, and omega monotone in c0 (true
    #   of every sweep in the data). nn_classifier: the whole one-cycle schedule, its last epoch kept
    #   (monitor: none): early stopping on the validation loss of a split of a few combinations
    #   kept epoch 12 of an adaptive run's network (train accuracy 78%); on the default run it
    #   stopped pressure at epoch 246 (band agreement 85.7% against 98.2% for the full schedule).
    # regressors.scaled: r, z over the radius and standardised (shapes scale with the patch),
    #   r >= 0; regressors.paper keeps the paper's architecture and loss for comparison, on the
    #   same standardised targets: on raw nm (the paper's; r up to 6 r = 3000 nm dominates the
    #   loss) this short schedule collapses to nearly one pole height (rigidity, 60 combinations:
    #   test normalised error 0.353, predicted pole heights vary 13 nm where the true vary 49;
    #   standardised 0.074 and 49 nm; pressure, 200 combinations: 0.187 against 0.038;
    #   benchmarks/regressor_paper.py, docs/predict.md).
    default:
      runtime_minutes: 20
      xgb:
        objective: binary:logistic
        learning_rate: 0.05
        max_depth: 6
        min_child_weight: 1
        gamma: 0.0
        subsample: 0.8
        colsample_bytree: 1.0
        n_estimators: 3000
        tree_method: hist
        max_bin: 256
        early_stopping_rounds: 200
        monotone_increasing_in_c0: true
      nn_classifier:
        layers: [{dense: 64}, {dense: 64}, {dense: 64}, {dropout: 0.1}]
        activation: silu
        learning_rate: 0.01 # peak of the one-cycle schedule (docs/groups.md: 0.003 gave a lower band on 3 seeds)
        weight_decay: 0.0001
        batch_size: 256
        max_epochs: 300
        schedule: onecycle
        resample_ratio: 7
        monitor: none
      regressors:
        paper:
          layers: [{dense: 20}, {dense: 20}, {dense: 100}, {dropout: 0.25}, {dense: 100}, {dropout: 0.25}, {dense: 100}, {dense: 20}]
          activation: relu
          learning_rate: 0.003
          weight_decay: 0.0
          batch_size: 256
          max_epochs: 400
          patience: 60
          schedule: onecycle
          loss: mae
          target: radius_standardised
          clamp_r_nonnegative: false
        scaled:
          layers: [{dense: 128}, {dense: 128}, {dense: 128}, {dense: 128}]
          activation: silu
          learning_rate: 0.003
          weight_decay: 0.0001
          batch_size: 256
          max_epochs: 250
          patience: 60
          schedule: onecycle
          loss: mae
          target: radius_standardised
          clamp_r_nonnegative: true

figures:
  # radius at normalised 0.15 (the first model phase map panel); pressure mid-range / rigidity ratio 1 (bare membrane)
  at:
    pressure: {radius_nm: 96.25, pressure_pN_per_nm2: 1.5e-4}
    rigidity: {radius_nm: 96.25, rigidity_ratio: 1.0}
  threshold: 0.5
  radius_bins: [0.0, 0.3, 0.5, 1.0]
  normalised_radii: [0.15, 0.4, 0.7]
  map_points: 80
  truth_slice:
    tension_steps: 30
    band_steps: 2
    target_agreement: 0.97
  # the phase diagram at any radius (from the boundary models): at 1,000 nm a pressure of 1.5e-4
  # pN/nm^2 is past the Laplace bound (P / 2L = p r / (2 tension) > 1) at every tension whose L was
  # trained, so the pressure scene's diagram holds a smaller one
  phase_diagram:
    radii_nm: [50.0, 250.0, 1000.0]
    points: 200
    at:
      pressure: {pressure_pN_per_nm2: 2.0e-5}
  solver_benchmark: resources/solver_benchmark.csv
  tier_benchmark: resources/tier_benchmark.csv
