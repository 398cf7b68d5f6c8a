rule merge:
    input:
        samples="results/{scene}/samples.parquet",
        shards=shard_files,
        fold_shards=fold_shard_files,
        event_shards=event_shard_files,
    output:
        dataset="results/{scene}/dataset.parquet",
        folds="results/{scene}/folds.parquet",
        events="results/{scene}/events.parquet",
    log:
        "results/{scene}/logs/merge.log",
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
