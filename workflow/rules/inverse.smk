# Shape to parameters (budmap infer) for the profiles in config["inverse"]: every parameter set of
# the scene whose solver shape reproduces each profile within its noise. No profiles: no jobs.
# Helpers (INVERSE_PROFILES, inverse_targets, inverse_profile): inverse_common.smk.
include: "inverse_common.smk"


rule infer:
    input:
        profile=inverse_profile,
        regressor="results/{scene}/models/regressor_scaled.pt",
        sidecar="results/{scene}/models/regressor_scaled.meta.json",
        portable="results/{scene}/models/regressor_scaled.npz",
        dataset="results/{scene}/dataset.parquet",
        kernel=solver_kernel,
    output:
        fit="results/{scene}/inverse/{name}.json",
        members="results/{scene}/inverse/{name}.parquet",
        figure=report(
            "results/{scene}/inverse/{name}.png",
            caption="../report/inverse.rst",
            category="Inverse",
        ),
    log:
        "results/{scene}/logs/infer_{name}.log",
    benchmark:
        "results/{scene}/benchmarks/infer_{name}.tsv"
    wildcard_constraints:
        name="|".join(map(re.escape, sorted(INVERSE_PROFILES))) or "[^/]+",
    conda:
        "../../envs/figures.yaml"
    threads: 1
    resources:
        mem_mb=3000,
        runtime=30,
    params:
        sigma_nm=INVERSE.get("sigma_nm", 1.0),
        fit_offset=INVERSE.get("fit_offset", False),
        seed=INVERSE.get("seed", 0),
        preset=config["solver"]["preset"],
        backend=config["solver"]["backend"],
    script:
        "../scripts/infer.py"
