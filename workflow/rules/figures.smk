# Figures per scene (paper Fig. 1C, 3-9), the dense truth slice that checks the classifiers
# against the solver itself, and the solver presets' speed against accuracy. Every figure is a
# PNG (in the report) and a PDF beside it. Settings: config["figures"].
from budmap.plots.common import fourth_parameter
from budmap.truth import check_slice

FIGURES = config["figures"]
CLASSIFIER_FILES = {"xgb": "xgb.ubj", "nn_classifier": "nn_classifier.pt"}


report: "../report/workflow.rst"


def _figure_settings_problems():
    """Each scene needs figures.at with its radius and fourth parameter inside its ranges."""
    problems = []
    for name, scene in SCENES.items():
        if name not in FIGURES["at"]:
            fourth = fourth_parameter(scene)
            problems.append(f"figures.at.{name}: missing; give radius_nm and {fourth} (physical units)")
            continue
        try:
            check_slice(scene, FIGURES["at"][name])
        except ValueError as err:
            problems.append(f"figures.at.{name} = {FIGURES['at'][name]!r}: {err}")
    return problems


if _figure_settings_problems():
    raise WorkflowError("invalid config:\n  " + "\n  ".join(_figure_settings_problems()))


wildcard_constraints:
    classifier="|".join(CLASSIFIER_FILES),


def slice_at(wildcards):
    return dict(FIGURES["at"][wildcards.scene])


def fourth_value(wildcards):
    """The value the model phase maps hold the fourth parameter at (None if the scene has none)."""
    fourth = fourth_parameter(SCENES[wildcards.scene])
    return None if fourth is None else FIGURES["at"][wildcards.scene][fourth]


def classifier_model(wildcards):
    stem = f"results/{wildcards.scene}/models/{CLASSIFIER_FILES[wildcards.classifier]}"
    return {"model": stem, "sidecar": f"results/{wildcards.scene}/models/{wildcards.classifier}.meta.json"}


def all_classifiers(wildcards):
    return [f"results/{wildcards.scene}/models/{CLASSIFIER_FILES[c]}" for c in CLASSIFIER_FILES] + [
        f"results/{wildcards.scene}/models/{c}.meta.json" for c in CLASSIFIER_FILES
    ]


def truth_slice_runtime(wildcards, threads):
    """Minutes: 3x the expected time of the slice's grid points over the workers, at least 5."""
    slice_cfg = FIGURES["truth_slice"]
    points = slice_cfg["tension_steps"] * SCENES[wildcards.scene].c0_per_nm.steps
    return max(5, math.ceil(3 * points * slice_cfg["seconds_per_grid_point"] / threads / 60))


def figure_targets():
    """Every figure's PNG and PDF; speed/accuracy only while the solver benchmark table exists."""
    names = ["data_phase_map", "example_shapes", "truth_slice"]
    names += [f"model_phase_map_{c}" for c in CLASSIFIER_FILES]
    names += [f"regression_errors_{v}" for v in REGRESSORS]
    targets = expand("results/{scene}/figures/{name}.{ext}", scene=SCENE_NAMES, name=names, ext=["png", "pdf"])
    targets += expand("results/{scene}/metrics/truth_slice_agreement.json", scene=SCENE_NAMES)
    if Path(FIGURES["solver_benchmark"]).exists():
        targets += ["results/figures/speed_accuracy.png", "results/figures/speed_accuracy.pdf"]
    return targets


rule truth_slice:
    output:
        "results/{scene}/truth_slice.parquet",
    params:
        scene=scene_dict,
        at=slice_at,
        tension_steps=FIGURES["truth_slice"]["tension_steps"],
        preset=config["solver"]["preset"],
    log:
        "results/{scene}/logs/truth_slice.log",
    benchmark:
        "results/{scene}/benchmarks/truth_slice.tsv"
    threads: 4
    resources:
        mem_mb=2000,
        runtime=truth_slice_runtime,
    conda:
        "../../envs/figures.yaml"
    script:
        "../scripts/truth_slice.py"


rule truth_slice_agreement:
    input:
        slice="results/{scene}/truth_slice.parquet",
        models=all_classifiers,
    output:
        "results/{scene}/metrics/truth_slice_agreement.json",
    params:
        at=slice_at,
        classifiers=list(CLASSIFIER_FILES),
        threshold=FIGURES["threshold"],
        band_steps=FIGURES["truth_slice"]["band_steps"],
        target=FIGURES["truth_slice"]["target_agreement"],
        preset=config["solver"]["preset"],
    log:
        "results/{scene}/logs/truth_slice_agreement.log",
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    conda:
        "../../envs/figures.yaml"
    script:
        "../scripts/truth_slice_agreement.py"


rule plot_truth_slice:
    input:
        slice="results/{scene}/truth_slice.parquet",
        agreement="results/{scene}/metrics/truth_slice_agreement.json",
        models=all_classifiers,
    output:
        png=report(
            "results/{scene}/figures/truth_slice.png",
            caption="../report/truth_slice.rst",
            category="Phase maps against the solver",
            subcategory="{scene}",
            labels={"scene": "{scene}", "figure": "truth slice"},
        ),
        pdf="results/{scene}/figures/truth_slice.pdf",
    params:
        threshold=FIGURES["threshold"],
        band_steps=FIGURES["truth_slice"]["band_steps"],
    log:
        "results/{scene}/logs/plot_truth_slice.log",
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    conda:
        "../../envs/figures.yaml"
    script:
        "../scripts/plot_truth_slice.py"


rule plot_data_phase_map:
    input:
        "results/{scene}/dataset.parquet",
    output:
        png=report(
            "results/{scene}/figures/data_phase_map.png",
            caption="../report/data_phase_map.rst",
            category="Data phase maps",
            subcategory="{scene}",
            labels={"scene": "{scene}", "figure": "data phase map"},
        ),
        pdf="results/{scene}/figures/data_phase_map.pdf",
    params:
        scene=scene_dict,
        radius_bins=FIGURES["radius_bins"],
    log:
        "results/{scene}/logs/plot_data_phase_map.log",
    threads: 1
    resources:
        mem_mb=4000,
        runtime=10,
    conda:
        "../../envs/figures.yaml"
    script:
        "../scripts/plot_data_phase_map.py"


rule plot_example_shapes:
    input:
        "results/{scene}/dataset.parquet",
    output:
        png=report(
            "results/{scene}/figures/example_shapes.png",
            caption="../report/example_shapes.rst",
            category="Example shapes",
            subcategory="{scene}",
            labels={"scene": "{scene}", "figure": "example shapes"},
        ),
        pdf="results/{scene}/figures/example_shapes.pdf",
    params:
        scene=scene_dict,
    log:
        "results/{scene}/logs/plot_example_shapes.log",
    threads: 1
    resources:
        mem_mb=4000,
        runtime=10,
    conda:
        "../../envs/figures.yaml"
    script:
        "../scripts/plot_example_shapes.py"


rule plot_model_phase_map:
    input:
        unpack(classifier_model),
        dataset="results/{scene}/dataset.parquet",
    output:
        png=report(
            "results/{scene}/figures/model_phase_map_{classifier}.png",
            caption="../report/model_phase_map.rst",
            category="Model phase maps",
            subcategory="{scene}",
            labels={"scene": "{scene}", "figure": "model phase map", "model": "{classifier}"},
        ),
        pdf="results/{scene}/figures/model_phase_map_{classifier}.pdf",
    params:
        scene=scene_dict,
        normalised_radii=FIGURES["normalised_radii"],
        fourth_value=fourth_value,
        threshold=FIGURES["threshold"],
        points=FIGURES["map_points"],
    log:
        "results/{scene}/logs/plot_model_phase_map_{classifier}.log",
    threads: 1
    resources:
        mem_mb=4000,
        runtime=10,
    conda:
        "../../envs/figures.yaml"
    script:
        "../scripts/plot_model_phase_map.py"


rule plot_regression_errors:
    input:
        model="results/{scene}/models/regressor_{variant}.pt",
        sidecar="results/{scene}/models/regressor_{variant}.meta.json",
        dataset="results/{scene}/dataset.parquet",
    output:
        png=report(
            "results/{scene}/figures/regression_errors_{variant}.png",
            caption="../report/regression_errors.rst",
            category="Regression errors",
            subcategory="{scene}",
            labels={"scene": "{scene}", "figure": "regression errors", "model": "regressor_{variant}"},
        ),
        pdf="results/{scene}/figures/regression_errors_{variant}.pdf",
    params:
        flat_height_nm=config["training"]["flat_height_nm"],
    log:
        "results/{scene}/logs/plot_regression_errors_{variant}.log",
    threads: 1
    resources:
        mem_mb=4000,
        runtime=10,
    conda:
        "../../envs/figures.yaml"
    script:
        "../scripts/plot_regression_errors.py"


rule plot_speed_accuracy:
    input:
        FIGURES["solver_benchmark"],
    output:
        png=report(
            "results/figures/speed_accuracy.png",
            caption="../report/speed_accuracy.rst",
            category="Solver presets",
            labels={"figure": "speed against accuracy"},
        ),
        pdf="results/figures/speed_accuracy.pdf",
    params:
        default_preset=config["solver"]["preset"],
    log:
        "results/logs/plot_speed_accuracy.log",
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    conda:
        "../../envs/figures.yaml"
    script:
        "../scripts/plot_speed_accuracy.py"
