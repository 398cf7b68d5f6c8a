rule solve:
    input:
        shard_samples,
    output:
        rows="results/{scene}/shards/{shard}.parquet",
        folds="results/{scene}/shards/{shard}.folds.parquet",
        events="results/{scene}/shards/{shard}.events.parquet",
    log:
        "results/{scene}/logs/solve/{shard}.log",
    benchmark:
        "results/{scene}/benchmarks/solve/{shard}.tsv"
    conda:
        "../../envs/solve.yaml"
    threads: 1
    resources:
        mem_mb=solve_mem_mb,
        runtime=solve_runtime,
    params:
        scene=scene_dict,
        preset=config["solver"]["preset"],
        follow_folds=FOLLOW_FOLDS,
        label_policy=config["solver"]["label_policy"],
        work_budget=config["solver"]["fold_work_budget"],
    script:
        "../scripts/solve.py"
