# Adaptive sampling (scenes with sampling.adaptive) and the sensitivity of every scene.
# Round 0 is a space-filling design; round k's picks come from round k-1's merged data and
# classifiers. Every round's size is in the config, so the DAG is static: the shards of round k
# read results/{scene}/rounds/{k}/samples.parquet (shard_samples, common.smk), the rounds'
# own merges and models live under results/{scene}/rounds/{k}/, and the last round's table
# becomes results/{scene}/samples.parquet, which the ordinary merge, training and figures use.


rule adaptive_design:
    output:
        "results/{scene}/rounds/0/samples.parquet",
    log:
        "results/{scene}/logs/adaptive/design.log",
    wildcard_constraints:
        scene=ADAPTIVE_SCENE,
    conda:
        "../../envs/data.yaml"
    threads: 1
    resources:
        mem_mb=500,
        runtime=5,
    params:
        scene=scene_dict,
        combos_per_shard=COMBOS_PER_SHARD,
    script:
        "../scripts/adaptive_design.py"


rule adaptive_merge:
    input:
        samples="results/{scene}/rounds/{round}/samples.parquet",
        shards=round_shard_files,
        fold_shards=round_fold_shard_files,
        event_shards=round_event_shard_files,
    output:
        dataset="results/{scene}/rounds/{round}/dataset.parquet",
        folds="results/{scene}/rounds/{round}/folds.parquet",
        events="results/{scene}/rounds/{round}/events.parquet",
    log:
        "results/{scene}/logs/adaptive/merge_{round}.log",
    wildcard_constraints:
        scene=ADAPTIVE_SCENE,
    conda:
        "../../envs/data.yaml"
    threads: 1
    resources:
        mem_mb=merge_mem_mb,
        runtime=merge_runtime,
    params:
        scene=scene_dict,
        preset=config["solver"]["preset"],
        split=config["split"],
        repo_dir=workflow.basedir,
    script:
        "../scripts/merge.py"


rule adaptive_train_xgb:
    input:
        dataset="results/{scene}/rounds/{round}/dataset.parquet",
    output:
        model="results/{scene}/rounds/{round}/models/xgb.ubj",
        sidecar="results/{scene}/rounds/{round}/models/xgb.meta.json",
        portable="results/{scene}/rounds/{round}/models/xgb.npz",
        metrics="results/{scene}/rounds/{round}/metrics/xgb.json",
    log:
        "results/{scene}/logs/adaptive/train_xgb_{round}.log",
    benchmark:
        "results/{scene}/benchmarks/adaptive/train_xgb_{round}.tsv"
    wildcard_constraints:
        scene=ADAPTIVE_SCENE,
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


rule adaptive_train_nn:
    input:
        dataset="results/{scene}/rounds/{round}/dataset.parquet",
    output:
        model="results/{scene}/rounds/{round}/models/nn_classifier.pt",
        sidecar="results/{scene}/rounds/{round}/models/nn_classifier.meta.json",
        portable="results/{scene}/rounds/{round}/models/nn_classifier.npz",
        metrics="results/{scene}/rounds/{round}/metrics/nn_classifier.json",
    log:
        "results/{scene}/logs/adaptive/train_nn_{round}.log",
    benchmark:
        "results/{scene}/benchmarks/adaptive/train_nn_{round}.tsv"
    wildcard_constraints:
        scene=ADAPTIVE_SCENE,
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


rule adaptive_pick:
    input:
        unpack(previous_round),
    output:
        samples="results/{scene}/rounds/{round}/samples.parquet",
        candidates="results/{scene}/rounds/{round}/candidates.parquet",
    log:
        "results/{scene}/logs/adaptive/pick_{round}.log",
    benchmark:
        "results/{scene}/benchmarks/adaptive/pick_{round}.tsv"
    wildcard_constraints:
        scene=ADAPTIVE_SCENE,
        round=r"[1-9]\d*",
    conda:
        "../../envs/train.yaml"
    threads: 1
    resources:
        mem_mb=4000,
        runtime=30,
    params:
        scene=scene_dict,
        combos_per_shard=COMBOS_PER_SHARD,
    script:
        "../scripts/adaptive_pick.py"


rule adaptive_samples:
    input:
        last_round_samples,
    output:
        "results/{scene}/samples.parquet",
    log:
        "results/{scene}/logs/adaptive/samples.log",
    wildcard_constraints:
        scene=ADAPTIVE_SCENE,
    conda:
        "../../envs/data.yaml"
    threads: 1
    resources:
        mem_mb=200,
        runtime=5,
    shell:
        "cp {input} {output} 2> {log}"


rule sensitivity:
    input:
        models=all_classifiers,
    output:
        "results/{scene}/metrics/sensitivity.csv",
    log:
        "results/{scene}/logs/sensitivity.log",
    benchmark:
        "results/{scene}/benchmarks/sensitivity.tsv"
    priority: 1  # a minute or more: before the figures (workflow/rules/train.smk)
    conda:
        "../../envs/train.yaml"
    threads: 1
    resources:
        mem_mb=4000,
        runtime=30,
    params:
        scene=scene_dict,
        threshold=FIGURES["threshold"],
        seed=config["training"]["seed"],
    script:
        "../scripts/sensitivity.py"


rule plot_sensitivity:
    input:
        "results/{scene}/metrics/sensitivity.csv",
    output:
        png=report(
            "results/{scene}/figures/sensitivity.png",
            caption="../report/sensitivity.rst",
            category="Sensitivity",
            subcategory="{scene}",
            labels={"scene": "{scene}", "figure": "Sobol indices"},
        ),
        pdf="results/{scene}/figures/sensitivity.pdf",
    log:
        "results/{scene}/logs/plot_sensitivity.log",
    conda:
        "../../envs/figures.yaml"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    script:
        "../scripts/plot_sensitivity.py"


rule plot_adaptive_rounds:
    input:
        samples="results/{scene}/samples.parquet",
        dataset="results/{scene}/dataset.parquet",
    output:
        png=report(
            "results/{scene}/figures/adaptive_rounds.png",
            caption="../report/adaptive_rounds.rst",
            category="Adaptive sampling",
            subcategory="{scene}",
            labels={"scene": "{scene}", "figure": "adaptive rounds"},
        ),
        pdf="results/{scene}/figures/adaptive_rounds.pdf",
    log:
        "results/{scene}/logs/plot_adaptive_rounds.log",
    wildcard_constraints:
        scene=ADAPTIVE_SCENE,
    conda:
        "../../envs/figures.yaml"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=5,
    params:
        scene=scene_dict,
    script:
        "../scripts/plot_adaptive_rounds.py"
