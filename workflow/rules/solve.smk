rule solve:
    input:
        "results/{scene}/samples.parquet",
    output:
        "results/{scene}/shards/{shard}.parquet",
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
        follow_folds=config["solver"]["follow_folds"],
        label_policy=config["solver"]["label_policy"],
    script:
        "../scripts/solve.py"
