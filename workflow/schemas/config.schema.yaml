$schema: "https://json-schema.org/draft/2020-12/schema"
$id: "https://budmap/config.schema.yaml"
title: budmap workflow configuration
description: >-
  One file drives the whole workflow. Scenes are data: a new parameter study or a new range
  is an edit here and nothing else. Checks the schema cannot express (min above max, split
  fractions summing to 1, the combos file and its values) live in budmap.config.
type: object
additionalProperties: false
required: [scenes]
properties:
  scenes:
    description: >-
      Parameter studies, by name (the name becomes results/{scene}/). Each varies some physical
      parameters over ranges, holds the others fixed, and sweeps c0 for every combination.
    type: object
    minProperties: 1
    propertyNames:
      pattern: "^[A-Za-z][A-Za-z0-9_]*$"
    additionalProperties: {$ref: "#/$defs/scene"}
  solver:
    description: How each combination is solved.
    type: object
    additionalProperties: false
    default: {}
    properties:
      preset:
        description: Named solver preset from budmap.presets (e.g. fast, balanced, reference, paper).
        type: string
        default: balanced
      backend:
        description: >-
          How the solves run: `compiled` (budmap.kernel, compiled by numba once per machine and
          cached on disk; in a first run, compile_solver does it before any job solves) or `numpy`
          (budmap.bvp, the reference path, several times slower). Both give the same meshes,
          iterations, statuses and solver work, and shapes equal to rounding (docs/solver.md).
        enum: [compiled, numpy]
        default: compiled
      follow_folds:
        description: >-
          Pass snap-through folds in c0 by pseudo-arclength continuation (budmap.folds) and keep
          every branch found: grid points where U and omega coexist get one row per solution
          (branch_id). False stops each sweep at its first failure (issue 2's default). Not used by
          the paper preset, whose protocol stops at the first failure and sweeps back down.
        type: boolean
        default: true
      label_policy:
        description: >-
          Which solution labels a grid point with several (the dataset's `primary` rows, used by
          the classifiers): `first` reached from the flat membrane (the paper's meaning) or
          `lowest_energy` among the stable (even) branches (Helfrich energy, bending + tension x
          excess area; without the pressure's work).
        enum: [first, lowest_energy]
        default: first
      fold_work_budget:
        description: >-
          Bound on fold passing: after natural continuation first fails (where the plain sweep
          stops), the trace may spend at most this many times the solver work it took to get
          there (counted, not timed, so results do not depend on machine load; the trace's own,
          so the same on every c0 grid). A safety net for the worst combinations; the typical
          trace needs far less (benchmarks/folds.py).
        type: number
        exclusiveMinimum: 0
        default: 3.0
      seconds_per_grid_point:
        description: >-
          Expected wall time of one c0 grid point (s), used only to size the runtime request of a
          solve job (runtime = 3 x this x grid points in the shard, at least 5 min).
        type: number
        exclusiveMinimum: 0
        default: 0.05
  sharding:
    description: How combinations are grouped into solve jobs.
    type: object
    additionalProperties: false
    default: {}
    properties:
      combos_per_shard:
        description: >-
          Most combinations per solve job; a scene with n combinations gets ceil(n / this) shards
          of near-equal size (consecutive combo_ids).
        type: integer
        minimum: 1
        default: 20
  split:
    description: >-
      Train / validation / test split of each dataset, by combination (every c0 point of one
      combination lands in the same split). Fractions must sum to 1.
    type: object
    additionalProperties: false
    default: {}
    properties:
      train: {description: Fraction of combinations for training., type: number, minimum: 0, maximum: 1, default: 0.8}
      validation: {description: Fraction of combinations for validation (model selection, early stopping)., type: number, minimum: 0, maximum: 1, default: 0.1}
      test: {description: Fraction of combinations held out for the final scores., type: number, minimum: 0, maximum: 1, default: 0.1}
      seed: {description: Seed of the permutation that assigns combinations to splits., type: integer, minimum: 0, default: 23}
  training:
    description: >-
      Models per scene (rules train_xgb, train_nn, train_regressor). `presets` holds named sets of
      hyperparameters; `preset` picks the one the workflow trains. `paper` is the paper's training
      exactly (Table 1, sections 2.4-2.5); `default` is ours (faster, and scored side by side).
    type: object
    additionalProperties: false
    default: {}
    properties:
      preset: {description: Name of the preset in `presets` that the workflow trains., type: string, default: default}
      compare_with_paper:
        description: >-
          Also train the preset's `paper` regressor (the paper's architecture) and draw its error
          figure, a comparison with the paper: off by default, since predict and infer never serve
          it and it costs a training job per scene.
        type: boolean
        default: false
      features:
        description: >-
          What the models learn on. `groups`: the dimensionless groups the shapes depend on (c0 r,
          c0 sqrt(kappa / tension), log10 of tension r^2 / kappa, the pressure over the Laplace
          bound, the rigidity ratio, the Gaussian-modulus step; budmap.groups), only those the
          scene varies; the shapes depend on
          the radius only through them, so the models answer at any radius whose groups were
          trained (docs/groups.md). `raw`: c0 followed by the scene's varied parameters as they are.
        enum: [groups, raw]
        default: groups
      seed: {description: Seed of weights, shuffling, resampling and XGBoost., type: integer, minimum: 0, default: 23}
      threads: {description: Threads per training job (XGBoost n_jobs, torch.set_num_threads)., type: integer, minimum: 1, default: 1}
      memory_mb: {description: Memory request of a training job (MB)., type: integer, minimum: 100, default: 4000}
      device: {description: "Torch device: auto (CUDA when present, else CPU), cpu or cuda. Deterministic on the CPU.", enum: [auto, cpu, cuda], default: auto}
      knn_neighbors: {description: k of the k-nearest-neighbour reference rows in the metrics., type: integer, minimum: 1, default: 5}
      flat_height_nm: {description: "True curves lower than this (max |z|, nm) have no height to normalise by; they are left out of the normalised error (and counted).", type: number, exclusiveMinimum: 0, default: 0.01}
      presets:
        description: Named presets, each with the settings of every model (config/config.yaml has paper and default).
        type: object
        default: {}
        additionalProperties: {$ref: "#/properties/training/$defs/preset"}
      boundary:
        description: >-
          The boundary models (rule train_boundary, budmap.boundary_fit): the omega onset, the end
          of the open shapes and the close of an omega window as surfaces over the scene's groups,
          fitted on the solver's located events (results/{scene}/events.parquet), cross-validated
          by combination with training.seed (docs/boundary.md).
        type: object
        additionalProperties: false
        default: {}
        properties:
          folds: {description: Cross-validation folds (by combination)., type: integer, minimum: 2, default: 5}
          transform:
            description: "What the surfaces learn: scaled (c0 r over sqrt(1/2 + 4 L), its leading dependence on L) or log (log c0 r)."
            enum: [scaled, log]
            default: scaled
          kernel:
            description: "The surfaces' correlation: rbf (squared exponential), or matern52 / matern32 for rougher surfaces (budmap.boundary.KERNELS)."
            enum: [rbf, matern52, matern32]
            default: rbf
          pieces:
            description: >-
              One surface per kind of transition (smooth onset, snap-through, ...; the events' how)
              with at least min_events events, joined where the kind changes; false: one surface over
              every valued event.
            type: boolean
            default: true
          min_events: {description: "Fewer events with a value: no model of that boundary (a kind with fewer: the pooled surface).", type: integer, minimum: 3, default: 10}
          restarts: {description: "Random restarts of the kernel optimiser in the full fit (each doubles its time).", type: integer, minimum: 0, default: 0}
          refit_folds: {description: "The folds refit the kernel hyperparameters too (slower; benchmarks/boundary.py compares).", type: boolean, default: false}
          edge_table:
            description: >-
              The patch edge's measured shift of the onset and the end at small radii
              (benchmarks/edge_shift.py's table), which moves the surfaces, fitted at r -> infinity,
              to the radius asked; "" for none (docs/boundary.md).
            type: string
            default: resources/edge_shift.csv
          degree: {description: Polynomial degree of the kind model (multinomial logistic regression)., type: integer, minimum: 1, maximum: 6, default: 3}
          regularisation: {description: Inverse L2 strength of the kind model (scikit-learn's C)., type: number, exclusiveMinimum: 0, default: 10.0}
    $defs:
      preset:
        type: object
        additionalProperties: false
        required: [runtime_minutes, xgb, nn_classifier, regressors]
        properties:
          runtime_minutes: {description: Runtime request of one training job (min)., type: integer, minimum: 1}
          xgb: {$ref: "#/properties/training/$defs/xgb"}
          nn_classifier: {$ref: "#/properties/training/$defs/net"}
          regressors:
            description: >-
              Shape regressors trained side by side, by name (results/{scene}/models/regressor_{name}.pt):
              `paper` is the paper's architecture; others are ours.
            type: object
            minProperties: 1
            propertyNames: {pattern: "^[a-z][a-z0-9_]*$"}
            additionalProperties: {$ref: "#/properties/training/$defs/net"}
      xgb:
        description: XGBClassifier arguments; scale_pos_weight is always negatives / positives of the train split.
        type: object
        additionalProperties: false
        required: [objective, learning_rate, max_depth, min_child_weight, gamma, subsample, colsample_bytree, n_estimators]
        properties:
          objective: {type: string, enum: ["binary:logistic"]}
          learning_rate: {type: number, exclusiveMinimum: 0}
          max_depth: {type: integer, minimum: 1}
          min_child_weight: {type: number, minimum: 0}
          gamma: {type: number, minimum: 0}
          subsample: {type: number, exclusiveMinimum: 0, maximum: 1}
          colsample_bytree: {type: number, exclusiveMinimum: 0, maximum: 1}
          n_estimators: {type: integer, minimum: 1}
          tree_method: {type: string, enum: [hist, approx, exact], default: hist}
          max_bin: {type: integer, minimum: 2, default: 256}
          early_stopping_rounds: {description: "Stop when validation AUPRC has not improved for this many rounds; null trains all n_estimators (the paper).", type: [integer, "null"], minimum: 1, default: null}
          monotone_increasing_in_c0: {description: "Constrain the omega probability to grow with c0 (on every feature that grows with it: c0, c0 r, c0 sqrt(kappa / tension)); a hill/omega model only; the paper: false.", type: boolean, default: false}
      net:
        description: A PyTorch MLP and its training (Adam(W), minibatches, early stopping, best weights restored).
        type: object
        additionalProperties: false
        required: [layers, learning_rate, batch_size, max_epochs]
        properties:
          layers:
            description: "Hidden layers in order: {dense: width} (followed by the activation) or {dropout: p}; the output layer is implicit."
            type: array
            minItems: 1
            items:
              oneOf:
                - {type: object, additionalProperties: false, required: [dense], properties: {dense: {type: integer, minimum: 1}}}
                - {type: object, additionalProperties: false, required: [dropout], properties: {dropout: {type: number, minimum: 0, exclusiveMaximum: 1}}}
          activation: {type: string, enum: [relu, silu, gelu, tanh], default: relu}
          learning_rate: {description: Adam learning rate (the peak of a onecycle schedule)., type: number, exclusiveMinimum: 0}
          weight_decay: {description: AdamW decoupled weight decay (0 is Adam)., type: number, minimum: 0, default: 0.0}
          batch_size: {type: integer, minimum: 1}
          max_epochs: {type: integer, minimum: 1}
          patience: {description: "Epochs without a better validation figure before stopping (required unless monitor is none).", type: integer, minimum: 1}
          schedule: {description: "Learning-rate schedule over max_epochs: none, cosine or onecycle.", enum: [none, cosine, onecycle], default: none}
          loss: {description: "Regressor loss: mae (the paper), mse or smooth_l1.", enum: [mae, mse, smooth_l1], default: mae}
          resample_ratio: {description: "Classifier only: oversample omega rows of the train split to this many majority rows per omega row (the paper: 7); null keeps the split as it is.", type: [number, "null"], exclusiveMinimum: 0, default: null}
          monitor: {description: "Classifier only: the validation figure early stopping watches, auprc (the paper) or loss (cross-entropy); none runs all max_epochs and keeps the last epoch (no patience). Regressors watch their loss.", enum: [auprc, loss, none], default: auprc}
          target: {description: "Regressor only: nm (raw coordinates, the paper) or radius_standardised (r, z over radius_nm, z-scored per coordinate).", enum: [nm, radius_standardised], default: nm}
          clamp_r_nonnegative: {description: "Regressor only: clip predicted r at 0 (r >= 0 on any physical profile).", type: boolean, default: false}
  figures:
    description: >-
      Figure settings: the phase-map panels, the dense slice solved directly to check the
      classifiers against the solver, and the solver benchmark table of the speed/accuracy figure.
    type: object
    additionalProperties: false
    default: {}
    properties:
      at:
        description: >-
          Per scene, in physical units: every varied parameter but tension (radius_nm and any
          number of others) at the truth slice; the model phase maps and the onset map hold each
          parameter besides tension and radius at the same value. Values must lie in the scene's
          ranges (checked when the workflow starts). A scene without an entry gets the radius grid
          value nearest normalised radius 0.15 and each other parameter's grid value nearest
          mid-range (budmap.truth.default_slice).
        type: object
        default: {}
        additionalProperties:
          type: object
          minProperties: 1
          additionalProperties: {type: number}
      threshold:
        description: Omega probability above which a classifier predicts omega (confusion matrix, boundaries, agreement).
        type: number
        exclusiveMinimum: 0
        exclusiveMaximum: 1
        default: 0.5
      radius_bins:
        description: Edges, in normalised radius (0 = scene minimum, 1 = maximum), of the three data phase map panels.
        type: array
        items: {type: number, minimum: 0, maximum: 1}
        minItems: 4
        maxItems: 4
        default: [0.0, 0.3, 0.5, 1.0]
      normalised_radii:
        description: Normalised radii of the three model phase map panels (the paper's 0.15, 0.4, 0.7).
        type: array
        items: {type: number, minimum: 0, maximum: 1}
        minItems: 1
        maxItems: 3
        default: [0.15, 0.4, 0.7]
      map_points:
        description: Grid points per axis (c0 and tension) of each model phase map panel.
        type: integer
        minimum: 10
        default: 80
      truth_slice:
        description: The dense slice solved directly (every varied parameter but tension from figures.at).
        type: object
        additionalProperties: false
        default: {}
        properties:
          tension_steps:
            description: Tensions, evenly spread over the scene's tension range; each is swept over the scene's c0 grid with solver.preset.
            type: integer
            minimum: 2
            default: 30
          band_steps:
            description: >-
              Half-width, in c0 steps at the same tension, of the band next to the solver's
              boundary where agreement is also reported.
            type: integer
            minimum: 1
            default: 2
          target_agreement:
            description: Overall agreement the best classifier should reach (reported as met or not, never enforced).
            type: number
            minimum: 0
            maximum: 1
            default: 0.97
      phase_diagram:
        description: >-
          The phase diagram at any radius (figure phase_diagram): c0 against tension at each of
          these radii, from the boundary models (the onset, the end of the open shapes, a window's
          close, with their 95% intervals), every parameter besides tension and radius at
          figures.at, with the solver's events of the combinations nearest in the groups. Radii may
          lie outside the scene's range: the tensions drawn are those whose groups were trained.
        type: object
        additionalProperties: false
        default: {}
        properties:
          radii_nm:
            type: array
            items: {type: number, exclusiveMinimum: 0}
            minItems: 1
            maxItems: 4
            default: [50.0, 250.0, 1000.0]
          points: {description: Tensions per panel., type: integer, minimum: 10, default: 200}
          at:
            description: >-
              Per scene, the parameters besides tension and radius (physical units) the diagram
              holds, where they should differ from figures.at: a pressure holds P / 2L = p r / (2
              tension) inside its fitted range at fewer tensions the larger the radius.
            type: object
            default: {}
            additionalProperties:
              type: object
              minProperties: 1
              additionalProperties: {type: number}
      solver_benchmark:
        description: >-
          Table written by benchmarks/solver.py (CSV or JSON: preset, seconds_per_step,
          max_error_nm, median_error_nm, label_agreement, fraction_converged). The speed/accuracy
          figure is a final target only while this file exists. The committed table
          (resources/solver_benchmark.csv) is the run quoted in README.md; point this at
          benchmarks/out/solver.csv to draw a fresh run.
        type: string
        default: resources/solver_benchmark.csv
      tier_benchmark:
        description: >-
          Table written by benchmarks/tiers.py (CSV: tier, scene, wall_s, agreement_physical,
          agreement_band, shape_error_nm, onset_within_1_step): whole runs (draft, default,
          accurate) timed on fresh clones and scored against the default run's solver truth. The
          tier figure is a final target only while this file exists; the committed table is the
          run quoted in README.md and docs/tiers.md.
        type: string
        default: resources/tier_benchmark.csv

  inverse:
    description: >-
      Shape to parameters (budmap infer): for each observed profile, every parameter set of the
      scene whose solver shape lies within the noise (chi-square 95% on the distances of its
      points to the solver contour). Writes results/{scene}/inverse/{name}.json, .parquet (the
      consistent set) and .png. With no profiles, nothing runs.
    type: object
    additionalProperties: false
    default: {}
    properties:
      scene:
        description: The scene whose models propose candidates and whose ranges are searched (needed with profiles).
        type: string
      sigma_nm:
        description: Noise of the traced points (nm, on r and on z).
        type: number
        exclusiveMinimum: 0
        default: 1.0
      fit_offset:
        description: Fit an unknown vertical offset of each profile.
        type: boolean
        default: false
      seed:
        description: Seed of the surrogate's proposals (the result is deterministic for a seed).
        type: integer
        minimum: 0
        default: 0
      profiles:
        description: >-
          Observed profiles by name (the name becomes the output file name): CSV paths, relative
          to the working directory, with columns r_nm, z_nm (points in any order).
        type: object
        default: {}
        propertyNames:
          pattern: "^[A-Za-z0-9][A-Za-z0-9_.-]*$"
        additionalProperties: {type: string, minLength: 1}

$defs:
  range:
    description: "An evenly spaced grid: steps values from min to max inclusive (numpy.linspace)."
    type: object
    additionalProperties: false
    required: [min, max, steps]
    properties:
      min: {description: Smallest value, in the parameter's unit., type: number}
      max: {description: Largest value, in the parameter's unit (>= min)., type: number}
      steps: {description: Number of grid values (1 only when min == max)., type: integer, minimum: 1}
  positive_range:
    allOf: [{$ref: "#/$defs/range"}]
    properties:
      min: {exclusiveMinimum: 0}
      max: {exclusiveMinimum: 0}
  nonnegative_range:
    allOf: [{$ref: "#/$defs/range"}]
    properties:
      min: {minimum: 0}
      max: {minimum: 0}
  scene:
    type: object
    additionalProperties: false
    required: [vary, c0_per_nm, sampling]
    properties:
      description:
        description: One line on what the scene studies (shown in provenance and figures).
        type: string
        default: ""
      vary:
        description: >-
          The parameters this scene varies, in feature order, each with its grid range. The
          scene's model features are c0_per_nm followed by these.
        type: object
        minProperties: 1
        additionalProperties: false
        properties:
          tension_pN_per_nm: {description: "Membrane tension at the clamped edge (pN/nm), > 0.", $ref: "#/$defs/positive_range"}
          radius_nm: {description: "Patch (microparticle) radius (nm), > 0.", $ref: "#/$defs/positive_range"}
          pressure_pN_per_nm2: {description: "Outward normal pressure on the patch (pN/nm^2), >= 0.", $ref: "#/$defs/nonnegative_range"}
          rigidity_ratio: {description: "Patch bending rigidity over the membrane's (1), > 0.", $ref: "#/$defs/positive_range"}
          kappa_pN_nm: {description: "Bending rigidity of the bare membrane (pN nm), > 0.", $ref: "#/$defs/positive_range"}
          edge_steepness: {description: "Steepness g of the tanh patch edge (1), > 0.", $ref: "#/$defs/positive_range"}
          gaussian_modulus_step: {description: "Jump of the Gaussian modulus on the patch, in units of kappa (1).", $ref: "#/$defs/range"}
      fixed:
        description: >-
          Values held fixed for every combination. A parameter neither varied nor fixed takes the
          default of budmap.params.MembraneParams (tension and radius have none: vary or fix them).
        type: object
        additionalProperties: false
        default: {}
        properties:
          tension_pN_per_nm: {description: "Membrane tension (pN/nm).", type: number, exclusiveMinimum: 0}
          radius_nm: {description: "Patch radius (nm).", type: number, exclusiveMinimum: 0}
          pressure_pN_per_nm2: {description: "Patch pressure (pN/nm^2); default 0.", type: number, minimum: 0}
          rigidity_ratio: {description: "Patch rigidity ratio (1); default 1.", type: number, exclusiveMinimum: 0}
          kappa_pN_nm: {description: "Membrane bending rigidity (pN nm); default 320.", type: number, exclusiveMinimum: 0}
          edge_steepness: {description: "Patch edge steepness g (1); default 20.", type: number, exclusiveMinimum: 0}
          gaussian_modulus_step: {description: "Gaussian-modulus step over kappa (1); default 0.", type: number}
      c0_per_nm:
        description: The c0 grid swept for every combination (1/nm), >= 0; the continuation walks it in order.
        $ref: "#/$defs/nonnegative_range"
      sampling:
        description: >-
          Which combinations to solve: the rows of a CSV (combos_file), n_combos points drawn
          without replacement from the grid of the varied ranges, or adaptive rounds on that grid.
        type: object
        additionalProperties: false
        properties:
          combos_file:
            description: >-
              CSV of explicit combinations, relative to the working directory. Needs one column per
              varied parameter (values inside the ranges); an optional paper_index column is kept;
              columns of fixed parameters, if present, must equal the fixed values.
            type: string
            minLength: 1
          n_combos:
            description: Number of grid points drawn at random (without replacement).
            type: integer
            minimum: 1
          seed:
            description: Seed of the grid draw (with n_combos only).
            type: integer
            minimum: 0
          adaptive:
            description: >-
              Adaptive sampling on the grid of the varied ranges (budmap.adaptive): an initial
              Latin-hypercube design of `initial` combinations, then `rounds` rounds that each add
              `per_round` combinations where the classifiers trained on the rounds before are
              least sure of the omega boundary along c0, spread apart. initial + rounds x per_round
              combinations in all; every combination records its round in samples.parquet.
            type: object
            additionalProperties: false
            required: [initial, rounds, per_round]
            properties:
              initial:
                description: Combinations of the initial space-filling design (round 0); at least 3, one per split.
                type: integer
                minimum: 3
              rounds:
                description: Rounds after the initial design (0 = the design alone).
                type: integer
                minimum: 0
              per_round:
                description: Combinations each round adds.
                type: integer
                minimum: 1
              seed:
                description: Seed of the initial design and of each round's candidate points.
                type: integer
                minimum: 0
                default: 0
              explore:
                description: >-
                  Share of each round's combinations placed by the spread alone (each the
                  candidate farthest from every solved and already picked combination, up to
                  about 6 spacing lengths; beyond, the first in the candidates' order), after
                  the acquisition has placed the rest: a hedge against the acquisition's own
                  bias toward where the classifiers are unsure. floor(per_round x explore)
                  combinations; 0 = the acquisition places all. Measured (docs/adaptive.md,
                  pressure and rigidity scenes, 5 seeds, 200 and 400 combinations): with 0.5,
                  3 of 20 runs had more boundary-band disagreements than random sampling of the
                  same size, with 0, 7 of 20, at totals within 1.3%; 0.5 did better on the
                  pressure scene, 0 on the rigidity scene.
                type: number
                minimum: 0
                maximum: 1
                default: 0.5
