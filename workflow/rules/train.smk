# Models per scene: XGBoost and PyTorch omega classifiers, and the shape regressors named by the
# training preset (the paper's architecture plus ours). Settings: config["training"].
# Helpers (TRAINING, model_features, training_params, model_targets): common.smk.
wildcard_constraints:
    variant="|".join(REGRESSORS),


rule train_xgb:
    input:
        dataset="results/{scene}/dataset.parquet",
    output:
        model="results/{scene}/models/xgb.ubj",
        sidecar="results/{scene}/models/xgb.meta.json",
        portable="results/{scene}/models/xgb.npz",
        metrics="results/{scene}/metrics/xgb.json",
    log:
        "results/{scene}/logs/train_xgb.log",
    benchmark:
        "results/{scene}/benchmarks/train_xgb.tsv"
    # first among the jobs ready after the merge: the sensitivity, the onset and model maps
    # and the truth-slice agreement wait for both classifiers; then the regressors (2-3 minutes
    # each, only their plots wait for them) and the sensitivity before any figure, so that the
    # run does not end with one long job on one core
    priority: 2
    conda:
        "../../envs/train.yaml"
    threads: TRAINING["threads"]
    resources:
        mem_mb=TRAINING["memory_mb"],
        runtime=TRAINING_PRESET["runtime_minutes"],
    params:
        features=model_features,
        training=training_params,
    script:
        "../scripts/train_xgb.py"


rule train_nn:
    input:
        dataset="results/{scene}/dataset.parquet",
    output:
        model="results/{scene}/models/nn_classifier.pt",
        sidecar="results/{scene}/models/nn_classifier.meta.json",
        portable="results/{scene}/models/nn_classifier.npz",
        metrics="results/{scene}/metrics/nn_classifier.json",
    log:
        "results/{scene}/logs/train_nn.log",
    benchmark:
        "results/{scene}/benchmarks/train_nn.tsv"
    priority: 2
    conda:
        "../../envs/train.yaml"
    threads: TRAINING["threads"]
    resources:
        mem_mb=TRAINING["memory_mb"],
        runtime=TRAINING_PRESET["runtime_minutes"],
    params:
        features=model_features,
        training=training_params,
    script:
        "../scripts/train_nn.py"


rule train_regressor:
    input:
        dataset="results/{scene}/dataset.parquet",
    output:
        model="results/{scene}/models/regressor_{variant}.pt",
        sidecar="results/{scene}/models/regressor_{variant}.meta.json",
        portable="results/{scene}/models/regressor_{variant}.npz",
        metrics="results/{scene}/metrics/regressor_{variant}.json",
    log:
        "results/{scene}/logs/train_regressor_{variant}.log",
    benchmark:
        "results/{scene}/benchmarks/train_regressor_{variant}.tsv"
    priority: 1
    conda:
        "../../envs/train.yaml"
    threads: TRAINING["threads"]
    resources:
        mem_mb=TRAINING["memory_mb"],
        runtime=TRAINING_PRESET["runtime_minutes"],
    params:
        features=regressor_features,
        training=training_params,
    script:
        "../scripts/train_regressor.py"


# The boundary models: the omega onset, the end of the open shapes and a window's close as
# surfaces over the scene's groups, fitted on the solver's located events (docs/boundary.md).
# Seconds per scene: first among the training jobs, so the figures that draw them do not wait.
rule train_boundary:
    input:
        events="results/{scene}/events.parquet",
        edge_table=boundary_edge_table,
    output:
        sidecar="results/{scene}/models/boundary.meta.json",
        arrays="results/{scene}/models/boundary.npz",
        metrics="results/{scene}/metrics/boundary.json",
        held_out="results/{scene}/metrics/boundary_cv.csv",
    log:
        "results/{scene}/logs/train_boundary.log",
    benchmark:
        "results/{scene}/benchmarks/train_boundary.tsv"
    priority: 3
    conda:
        "../../envs/train.yaml"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    params:
        scene=scene_dict,
        settings=TRAINING["boundary"],
        seed=TRAINING["seed"],
    script:
        "../scripts/train_boundary.py"


# Which answers the onset better on the test split, the boundary models or the classifiers:
# budmap predict leads with the boundary models where they do.
rule compare_boundary:
    input:
        events="results/{scene}/events.parquet",
        dataset="results/{scene}/dataset.parquet",
        sidecar="results/{scene}/models/boundary.meta.json",
        arrays="results/{scene}/models/boundary.npz",
        held_out="results/{scene}/metrics/boundary_cv.csv",
        classifiers=[f"results/{{scene}}/models/{f}" for f in CLASSIFIER_FILES.values()],
        sidecars=[f"results/{{scene}}/models/{c}.meta.json" for c in CLASSIFIER_FILES],
    output:
        "results/{scene}/metrics/boundary_vs_classifiers.json",
    log:
        "results/{scene}/logs/compare_boundary.log",
    conda:
        "../../envs/figures.yaml"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    params:
        scene=scene_dict,
    script:
        "../scripts/compare_boundary.py"
