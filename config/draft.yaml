# The draft tier: a first look at the paper's two scenes in 0.36 of the default run's time (106 s
# against 293 s here), scored against the default run's solver truth in docs/tiers.md (README:
# "Speed against accuracy"). Merged key by key into config/config.yaml:
#   snakemake -j2 --configfile config/draft.yaml
# What it spends less on, and why there (docs/tiers.md has the measurements):
# - combinations: every 3rd of the paper's (resources/draft_combos_*.csv, rows 0, 3, 6, ... of
#   resources/paper_combos_*.csv). A combination's cost is its trace to the neck's closing, which
#   barely depends on the c0 step: fewer combinations save time, fewer c0 steps do not.
# - the network classifier trains for twice the epochs (on a third of the rows each epoch is a
#   third as long): the boundary band needs the optimiser steps more than the rows; the shape
#   regressor for 150 epochs instead of 250.
# - the truth slice has 6 tensions instead of 30 (its agreement is a check, not an input), and
#   the model maps are drawn on 40 x 40 points instead of 80 x 80.
# The solver preset, fold passing, fate resolution and the c0 grid are the default's: they decide
# the labels every model learns. For a scene of your own, the same trade: a third of its
# combinations (sampling.n_combos), the same c0 grid, this training preset.

scenes:
  pressure:
    sampling:
      combos_file: resources/draft_combos_pressure.csv
  rigidity:
    sampling:
      combos_file: resources/draft_combos_rigidity.csv

sharding:
  combos_per_shard: 38 # four solve jobs per scene

training:
  preset: draft
  presets:
    draft:
      runtime_minutes: 10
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
        learning_rate: 0.01
        weight_decay: 0.0001
        batch_size: 256
        max_epochs: 600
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
          max_epochs: 150
          patience: 60
          schedule: onecycle
          loss: mae
          target: radius_standardised
          clamp_r_nonnegative: true

figures:
  map_points: 40 # the model phase maps' and onset map's grid per axis
  truth_slice:
    tension_steps: 6
