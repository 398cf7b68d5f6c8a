# Shape to parameters (budmap infer) for the profiles in config["inverse"]: every parameter set of
# the scene whose solver shape reproduces each profile within its noise. No profiles: no jobs.
import re

INVERSE = config.get("inverse", {})
INVERSE_PROFILES = INVERSE.get("profiles", {})


def _inverse_problems():
    """The scene must exist and train the scaled regressor; every profile file must exist."""
    if not INVERSE_PROFILES:
        return []
    scene = INVERSE.get("scene")
    if scene not in SCENES:
        return [f"inverse.scene = {scene!r}: not one of the scenes {SCENE_NAMES}"]
    problems = []
    if "scaled" not in REGRESSORS:
        problems.append(
            f"inverse: the training preset {TRAINING['preset']!r} trains no 'scaled' regressor, "
            "which proposes the candidates"
        )
    for name, path in INVERSE_PROFILES.items():
        if not Path(path).is_file():
            problems.append(f"inverse.profiles.{name} = {path!r}: file not found")
    return problems


_INVERSE_PROBLEMS = _inverse_problems()
if _INVERSE_PROBLEMS:
    raise WorkflowError("invalid config:\n  " + "\n  ".join(_INVERSE_PROBLEMS))


def inverse_targets():
    if not INVERSE_PROFILES:
        return []
    return expand(
        "results/{scene}/inverse/{name}.{ext}",
        scene=INVERSE["scene"],
        name=sorted(INVERSE_PROFILES),
        ext=("json", "parquet", "png"),
    )


def inverse_profile(wildcards):
    return INVERSE_PROFILES[wildcards.name]


rule infer:
    input:
        profile=inverse_profile,
        regressor="results/{scene}/models/regressor_scaled.pt",
        sidecar="results/{scene}/models/regressor_scaled.meta.json",
        dataset="results/{scene}/dataset.parquet",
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
    script:
        "../scripts/infer.py"
