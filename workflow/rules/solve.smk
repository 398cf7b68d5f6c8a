# The solver kernel, compiled (or loaded from numba's cache) before the jobs that solve; no
# input, so it runs only where its record is missing (solver_kernel in common.smk says why).
rule compile_solver:
    output:
        SOLVER_KERNEL,
    log:
        "results/logs/compile_solver.log",
    conda:
        "../../envs/solve.yaml"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=15,
    script:
        "../scripts/compile_solver.py"


rule solve:
    input:
        shard_samples,
        solver_kernel,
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
        backend=config["solver"]["backend"],
        follow_folds=FOLLOW_FOLDS,
        label_policy=config["solver"]["label_policy"],
        work_budget=config["solver"]["fold_work_budget"],
    script:
        "../scripts/solve.py"
