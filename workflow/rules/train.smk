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
