# Figures per scene (paper Fig. 1C, 3-9), the dense truth slice that checks the classifiers
# against the solver itself, and the solver presets' speed against accuracy. Every figure is a
# PNG (in the report) and a PDF beside it. Settings: config["figures"]. One job draws all of a
# scene's figures (SCENE_FIGURES in common.smk): a process per figure spent more time starting
# than drawing (16 s against about 26 s of job time per scene, docs/tiers.md).
report: "../report/workflow.rst"


rule truth_slice:
    input:
        solver_kernel,
    output:
        "results/{scene}/truth_slice.parquet",
    log:
        "results/{scene}/logs/truth_slice.log",
    benchmark:
        "results/{scene}/benchmarks/truth_slice.tsv"
    conda:
        "../../envs/figures.yaml"
    threads: 4
    resources:
        mem_mb=truth_slice_mem_mb,
        runtime=truth_slice_runtime,
    params:
        scene=scene_dict,
        at=slice_at,
        tension_steps=FIGURES["truth_slice"]["tension_steps"],
        preset=config["solver"]["preset"],
        backend=config["solver"]["backend"],
        follow_folds=FOLLOW_FOLDS,
        label_policy=config["solver"]["label_policy"],
        work_budget=config["solver"]["fold_work_budget"],
    script:
        "../scripts/truth_slice.py"


rule truth_slice_agreement:
    input:
        slice="results/{scene}/truth_slice.parquet",
        models=all_classifiers,
        metrics=classifier_metrics,
    output:
        "results/{scene}/metrics/truth_slice_agreement.json",
    log:
        "results/{scene}/logs/truth_slice_agreement.log",
    conda:
        "../../envs/figures.yaml"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    params:
        at=slice_at,
        classifiers=list(CLASSIFIER_FILES),
        threshold=FIGURES["threshold"],
        band_steps=FIGURES["truth_slice"]["band_steps"],
        target=FIGURES["truth_slice"]["target_agreement"],
        preset=config["solver"]["preset"],
    script:
        "../scripts/truth_slice_agreement.py"


rule plot_scene:
    input:
        unpack(scene_figure_inputs),
    output:
        **scene_figure_outputs(),
    log:
        "results/{scene}/logs/plot_scene.log",
    benchmark:
        "results/{scene}/benchmarks/plot_scene.tsv"
    conda:
        "../../envs/figures.yaml"
    threads: 1
    resources:
        mem_mb=4000,
        runtime=30,
    params:
        scene=scene_dict,
        classifiers=list(CLASSIFIER_FILES),
        regressors=REGRESSORS,
        policies=list(LABEL_POLICIES),
        radius_bins=FIGURES["radius_bins"],
        normalised_radii=FIGURES["normalised_radii"],
        held_values=held_values,
        threshold=FIGURES["threshold"],
        points=FIGURES["map_points"],
        band_steps=FIGURES["truth_slice"]["band_steps"],
        flat_height_nm=config["training"]["flat_height_nm"],
        phase_radii=FIGURES["phase_diagram"]["radii_nm"],
        phase_points=FIGURES["phase_diagram"]["points"],
        phase_held=phase_diagram_held,
    script:
        "../scripts/plot_scene.py"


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
    log:
        "results/logs/plot_speed_accuracy.log",
    conda:
        "../../envs/figures.yaml"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    params:
        default_preset=config["solver"]["preset"],
    script:
        "../scripts/plot_speed_accuracy.py"


rule plot_tiers:
    input:
        FIGURES["tier_benchmark"],
    output:
        png=report(
            "results/figures/tiers.png",
            caption="../report/tiers.rst",
            category="Speed against accuracy",
            labels={"figure": "tiers"},
        ),
        pdf="results/figures/tiers.pdf",
    log:
        "results/logs/plot_tiers.log",
    conda:
        "../../envs/figures.yaml"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    script:
        "../scripts/plot_tiers.py"
