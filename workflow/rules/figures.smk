# Figures per scene (paper Fig. 1C, 3-9), the dense truth slice that checks the classifiers
# against the solver itself, and the solver presets' speed against accuracy. Every figure is a
# PNG (in the report) and a PDF beside it. Settings: config["figures"].
report: "../report/workflow.rst"


wildcard_constraints:
    classifier="|".join(CLASSIFIER_FILES),
    policy="|".join(LABEL_POLICIES),


rule truth_slice:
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
        follow_folds=FOLLOW_FOLDS,
        label_policy=config["solver"]["label_policy"],
        work_budget=config["solver"]["fold_work_budget"],
    script:
        "../scripts/truth_slice.py"


rule truth_slice_agreement:
    input:
        slice="results/{scene}/truth_slice.parquet",
        models=all_classifiers,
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
    log:
        "results/{scene}/logs/plot_truth_slice.log",
    conda:
        "../../envs/figures.yaml"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    params:
        threshold=FIGURES["threshold"],
        band_steps=FIGURES["truth_slice"]["band_steps"],
    script:
        "../scripts/plot_truth_slice.py"


rule plot_data_phase_map:
    input:
        dataset="results/{scene}/dataset.parquet",
        folds="results/{scene}/folds.parquet",
    output:
        png=report(
            "results/{scene}/figures/data_phase_map_{policy}.png",
            caption="../report/data_phase_map.rst",
            category="Data phase maps",
            subcategory="{scene}",
            labels={
                "scene": "{scene}",
                "figure": "data phase map",
                "label policy": "{policy}",
            },
        ),
        pdf="results/{scene}/figures/data_phase_map_{policy}.pdf",
    log:
        "results/{scene}/logs/plot_data_phase_map_{policy}.log",
    conda:
        "../../envs/figures.yaml"
    threads: 1
    resources:
        mem_mb=4000,
        runtime=10,
    params:
        scene=scene_dict,
        radius_bins=FIGURES["radius_bins"],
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
    log:
        "results/{scene}/logs/plot_example_shapes.log",
    conda:
        "../../envs/figures.yaml"
    threads: 1
    resources:
        mem_mb=4000,
        runtime=10,
    params:
        scene=scene_dict,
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
            labels={
                "scene": "{scene}",
                "figure": "model phase map",
                "model": "{classifier}",
            },
        ),
        pdf="results/{scene}/figures/model_phase_map_{classifier}.pdf",
    log:
        "results/{scene}/logs/plot_model_phase_map_{classifier}.log",
    conda:
        "../../envs/figures.yaml"
    threads: 1
    resources:
        mem_mb=4000,
        runtime=10,
    params:
        scene=scene_dict,
        normalised_radii=FIGURES["normalised_radii"],
        held_values=held_values,
        threshold=FIGURES["threshold"],
        points=FIGURES["map_points"],
    script:
        "../scripts/plot_model_phase_map.py"


rule plot_onset_map:
    input:
        unpack(onset_map_inputs),
        dataset="results/{scene}/dataset.parquet",
    output:
        png=report(
            "results/{scene}/figures/onset_map.png",
            caption="../report/onset_map.rst",
            category="Onset maps",
            subcategory="{scene}",
            labels={"scene": "{scene}", "figure": "onset map"},
        ),
        pdf="results/{scene}/figures/onset_map.pdf",
    log:
        "results/{scene}/logs/plot_onset_map.log",
    conda:
        "../../envs/figures.yaml"
    threads: 1
    resources:
        mem_mb=4000,
        runtime=10,
    params:
        scene=scene_dict,
        held_values=held_values,
        points=FIGURES["map_points"],
    script:
        "../scripts/plot_onset_map.py"


rule plot_collapse:
    input:
        dataset="results/{scene}/dataset.parquet",
    output:
        png=report(
            "results/{scene}/figures/collapse.png",
            caption="../report/collapse.rst",
            category="Collapse in the groups",
            subcategory="{scene}",
            labels={"scene": "{scene}", "figure": "collapse"},
        ),
        pdf="results/{scene}/figures/collapse.pdf",
    log:
        "results/{scene}/logs/plot_collapse.log",
    conda:
        "../../envs/figures.yaml"
    threads: 1
    resources:
        mem_mb=4000,
        runtime=10,
    params:
        scene=scene_dict,
    script:
        "../scripts/plot_collapse.py"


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
            labels={
                "scene": "{scene}",
                "figure": "regression errors",
                "model": "regressor_{variant}",
            },
        ),
        pdf="results/{scene}/figures/regression_errors_{variant}.pdf",
    log:
        "results/{scene}/logs/plot_regression_errors_{variant}.log",
    conda:
        "../../envs/figures.yaml"
    threads: 1
    resources:
        mem_mb=4000,
        runtime=10,
    params:
        flat_height_nm=config["training"]["flat_height_nm"],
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
