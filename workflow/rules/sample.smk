rule sample:
    input:
        combos_input,
    output:
        "results/{scene}/samples.parquet",
    log:
        "results/{scene}/logs/sample.log",
    wildcard_constraints:
        scene=SAMPLED_SCENE,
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
        "../scripts/sample.py"
