# Helpers shared by the rule files; the config is validated first, so nothing below runs on a bad one.
import math
import sys
from pathlib import Path

# The scripts import budmap from workflow/scripts; so does the workflow itself, for the
# config checks and the shard count (a `pip install -e .` makes this a no-op).
sys.path.insert(0, str(Path(workflow.basedir) / "workflow" / "scripts"))

from budmap.config import (
    ConfigError,
    fill_defaults,
    held_parameters,
    load_config,
    validate_config,
)
from budmap.dataset import LABEL_POLICIES
from budmap.models.features import scene_features
from budmap.sampling import adaptive, round_sizes, scene_shard_sizes, shard_rounds
from budmap.presets import get_preset
from budmap.truth import check_slice, default_slice

# A --configfile that replaces config/config.yaml (--replace-workflow-config) still gets every
# key it leaves out from it, except the scenes: a file with just a scene runs just that scene.
fill_defaults(config, load_config(Path(workflow.basedir) / "config" / "config.yaml"))
try:
    # Fills the schema's defaults into `config` in place, so later stages read them directly.
    SCENES = validate_config(config, base_dir=Path.cwd())
except ConfigError as err:
    raise WorkflowError(str(err)) from None

SCENE_NAMES = sorted(SCENES)
# The paper's protocol stops at the first failure by definition: fold passing never applies to it.
FOLLOW_FOLDS = (
    config["solver"]["follow_folds"] and config["solver"]["preset"] != "paper"
)
COMBOS_PER_SHARD = config["sharding"]["combos_per_shard"]
SHARD_SIZES = {
    name: scene_shard_sizes(scene, COMBOS_PER_SHARD).tolist()
    for name, scene in SCENES.items()
}
# Adaptive scenes (sampling.adaptive, adaptive.smk): their rounds and the round of each shard.
ADAPTIVE_SCENES = sorted(name for name, scene in SCENES.items() if adaptive(scene))
LAST_ROUND = {name: len(round_sizes(SCENES[name])) - 1 for name in ADAPTIVE_SCENES}
SHARD_ROUNDS = {
    name: shard_rounds(SCENES[name], COMBOS_PER_SHARD).tolist()
    for name in ADAPTIVE_SCENES
}


def _scene_pattern(names):
    """A wildcard pattern matching exactly these scene names (none: a pattern nothing matches)."""
    return "|".join(names) if names else "(?!)"


SAMPLED_SCENE = _scene_pattern([n for n in SCENE_NAMES if n not in ADAPTIVE_SCENES])
ADAPTIVE_SCENE = _scene_pattern(ADAPTIVE_SCENES)


wildcard_constraints:
    scene="|".join(SCENE_NAMES),
    shard=r"\d+",
    round=r"\d+",


def scene_dict(wildcards):
    """The resolved scene as rule params (a change of it reruns the rule)."""
    return SCENES[wildcards.scene].as_dict()


def combos_input(wildcards):
    """The scene's combos file, when it has one, so that editing the file reruns sampling."""
    sampling = SCENES[wildcards.scene].sampling
    return [sampling["combos_file"]] if "combos_file" in sampling else []


def shard_samples(wildcards):
    """The sample table a solve job reads: its round's (cumulative) table in an adaptive scene,
    so that round k's shards wait only on round k's picks."""
    if wildcards.scene in ADAPTIVE_SCENES:
        k = SHARD_ROUNDS[wildcards.scene][int(wildcards.shard)]
        return f"results/{wildcards.scene}/rounds/{k}/samples.parquet"
    return f"results/{wildcards.scene}/samples.parquet"


def _round_shards(wildcards, pattern):
    rounds = SHARD_ROUNDS[wildcards.scene]
    upto = int(wildcards.round)
    shards = [s for s, k in enumerate(rounds) if k <= upto]
    return expand(pattern, scene=wildcards.scene, shard=shards)


def round_shard_files(wildcards):
    """Every shard of rounds 0..round (the data the next round's models learn from)."""
    return _round_shards(wildcards, "results/{scene}/shards/{shard}.parquet")


def round_fold_shard_files(wildcards):
    return _round_shards(wildcards, "results/{scene}/shards/{shard}.folds.parquet")


def round_event_shard_files(wildcards):
    return _round_shards(wildcards, "results/{scene}/shards/{shard}.events.parquet")


def previous_round(wildcards):
    """What round k's picks read: round k-1's samples, merged data and classifiers."""
    stem = f"results/{wildcards.scene}/rounds/{int(wildcards.round) - 1}"
    return {
        "samples": f"{stem}/samples.parquet",
        "dataset": f"{stem}/dataset.parquet",
        "models": [f"{stem}/models/{CLASSIFIER_FILES[c]}" for c in CLASSIFIER_FILES]
        + [f"{stem}/models/{c}.meta.json" for c in CLASSIFIER_FILES],
    }


def last_round_samples(wildcards):
    k = LAST_ROUND[wildcards.scene]
    return f"results/{wildcards.scene}/rounds/{k}/samples.parquet"


def _every_shard(wildcards, pattern):
    n = len(SHARD_SIZES[wildcards.scene])
    return expand(pattern, scene=wildcards.scene, shard=range(n))


def shard_files(wildcards):
    return _every_shard(wildcards, "results/{scene}/shards/{shard}.parquet")


def fold_shard_files(wildcards):
    return _every_shard(wildcards, "results/{scene}/shards/{shard}.folds.parquet")


def event_shard_files(wildcards):
    return _every_shard(wildcards, "results/{scene}/shards/{shard}.events.parquet")


def _shard_grid_points(wildcards):
    scene = SCENES[wildcards.scene]
    return SHARD_SIZES[wildcards.scene][int(wildcards.shard)] * scene.c0_per_nm.steps


# The largest mesh the solver preset lets solve_bvp grow (SolverPreset.node_limit): about
# 100 MB for balanced, 1 GB for paper. Every job that solves shapes asks for it per worker.
SOLVER_MEM_MB = math.ceil(get_preset(config["solver"]["preset"]).mesh_mb)

SOLVER_KERNEL = "results/solver_kernel.json"
"""compile_solver's record (compiled or loaded, where the cache lies): the jobs that solve wait
for it, so a first run compiles the kernel before any of them (budmap.compiled)."""


def solver_kernel(wildcards):
    """compile_solver's record, for every job that solves (none with solver.backend: numpy).
    compile_solver has no input: it runs where the record is missing (a first run), and a job
    made to wait for a file another job of the run rewrites would rerun with it; ancient: the
    record's age reruns nothing either. After kernel.py changes, numba's cache misses once and
    the first job that solves compiles (its log says so; `budmap compile` does it ahead).
    """
    return [ancient(SOLVER_KERNEL)] if config["solver"]["backend"] == "compiled" else []


def solve_mem_mb(wildcards):
    """One shard's rows (~10 kB per grid point), the libraries and one solver's mesh."""
    return 500 + SOLVER_MEM_MB + math.ceil(_shard_grid_points(wildcards) * 0.01)


def truth_slice_mem_mb(wildcards, threads):
    """The libraries and the slice's rows, and one solver's mesh per worker."""
    return 1500 + threads * SOLVER_MEM_MB


def solve_runtime(wildcards):
    """Minutes: 3x the expected solve time of the shard, at least 5."""
    seconds = _shard_grid_points(wildcards) * config["solver"]["seconds_per_grid_point"]
    return max(5, math.ceil(3 * seconds / 60))


def _scene_grid_points(wildcards):
    scene = SCENES[wildcards.scene]
    return sum(SHARD_SIZES[wildcards.scene]) * scene.c0_per_nm.steps


def merge_mem_mb(wildcards):
    """The merge holds the scene's rows twice (shards and the sorted table), ~1.1 kB each."""
    return 1000 + math.ceil(_scene_grid_points(wildcards) * 2.2e-3)


def merge_runtime(wildcards):
    """Minutes: about 1 per million rows, at least 10."""
    return max(10, math.ceil(_scene_grid_points(wildcards) / 1e6))


def dataset_targets():
    return expand(
        "results/{scene}/{table}.parquet", scene=SCENE_NAMES, table=("dataset", "folds")
    )


# Models (train.smk): the active training preset and the regressors it names.
TRAINING = config["training"]
if TRAINING["preset"] not in TRAINING["presets"]:
    raise WorkflowError(
        f"training.preset: {TRAINING['preset']!r} is not one of training.presets "
        f"{sorted(TRAINING['presets'])}"
    )
TRAINING_PRESET = TRAINING["presets"][TRAINING["preset"]]
# regressor_paper (the paper's architecture) only as a comparison, on request
REGRESSORS = sorted(
    v
    for v in TRAINING_PRESET["regressors"]
    if v != "paper" or TRAINING["compare_with_paper"]
)


def model_features(wildcards):
    """What the scene's models learn on (training.features: the groups it varies, or c0 and its
    varied parameters; budmap.models.features.scene_features)."""
    scene = SCENES[wildcards.scene]
    return list(scene_features(scene.vary, scene.fixed, TRAINING["features"]))


def regressor_features(wildcards):
    """What regressor {variant} learns on: the scene's model features, but the physical
    parameters for one that predicts coordinates in nm (the paper's: the groups hold no length).
    """
    target = TRAINING_PRESET["regressors"][wildcards.variant].get("target", "nm")
    scene = SCENES[wildcards.scene]
    kind = "raw" if target == "nm" else TRAINING["features"]
    return list(scene_features(scene.vary, scene.fixed, kind))


def training_params(wildcards):
    """The training section with the active preset only, so editing another preset reruns nothing."""
    settings = {k: v for k, v in TRAINING.items() if k != "presets"}
    return settings | {"presets": {TRAINING["preset"]: TRAINING_PRESET}}


def boundary_edge_table(wildcards):
    """The patch edge's measured shifts the boundary models read ([] for none: "")."""
    path = TRAINING["boundary"]["edge_table"]
    return [path] if path else []


def model_targets():
    names = ["xgb", "nn_classifier", *(f"regressor_{v}" for v in REGRESSORS)]
    names += ["boundary", "boundary_vs_classifiers"]
    return expand("results/{scene}/metrics/{name}.json", scene=SCENE_NAMES, name=names)


# Figures (figures.smk): settings, checked against each scene before any job runs.
FIGURES = config["figures"]
CLASSIFIER_FILES = {"xgb": "xgb.ubj", "nn_classifier": "nn_classifier.pt"}


def _figure_settings_problems():
    """Each scene varies tension and radius, and its figures.at (default:
    budmap.truth.default_slice) lies inside its ranges."""
    problems = []
    for name, scene in SCENES.items():
        try:
            held_parameters(scene)  # raises unless it varies both
            FIGURES["at"].setdefault(name, default_slice(scene))
        except ValueError as err:
            problems.append(f"scenes.{name}: {err}")
            continue
        try:
            check_slice(scene, FIGURES["at"][name])
        except ValueError as err:
            problems.append(f"figures.at.{name} = {FIGURES['at'][name]!r}: {err}")
    return problems


_FIGURE_PROBLEMS = _figure_settings_problems()
if _FIGURE_PROBLEMS:
    raise WorkflowError("invalid config:\n  " + "\n  ".join(_FIGURE_PROBLEMS))


def slice_at(wildcards):
    return dict(FIGURES["at"][wildcards.scene])


def held_values(wildcards):
    """Where the model phase maps and the onset map hold the varied parameters besides
    tension and radius: the truth slice's figures.at values, by name ({} if none)."""
    at = FIGURES["at"][wildcards.scene]
    return {name: at[name] for name in held_parameters(SCENES[wildcards.scene])}


def phase_diagram_held(wildcards):
    """What the phase diagram holds besides tension and radius: figures.phase_diagram.at's entry
    for the scene, else the onset map's (held_values); checked to name exactly those parameters.
    """
    scene = SCENES[wildcards.scene]
    names = held_parameters(scene)
    given = FIGURES["phase_diagram"]["at"].get(wildcards.scene)
    if given is None:
        return held_values(wildcards)
    if sorted(given) != sorted(names):
        raise WorkflowError(
            f"figures.phase_diagram.at.{wildcards.scene}: scene '{wildcards.scene}' holds "
            f"{names} besides tension and radius: give a value for each, got {given}"
        )
    return dict(given)


def all_classifiers(wildcards):
    return [
        f"results/{wildcards.scene}/models/{CLASSIFIER_FILES[c]}"
        for c in CLASSIFIER_FILES
    ] + [f"results/{wildcards.scene}/models/{c}.meta.json" for c in CLASSIFIER_FILES]


# Every figure plot_scene draws per scene: name -> (caption file, report category, labels).
SCENE_FIGURES = {
    **{
        f"data_phase_map_{p}": (
            "data_phase_map",
            "Data phase maps",
            {"figure": "data phase map", "label policy": p},
        )
        for p in LABEL_POLICIES
    },
    "example_shapes": (
        "example_shapes",
        "Example shapes",
        {"figure": "example shapes"},
    ),
    "collapse": ("collapse", "Collapse in the groups", {"figure": "collapse"}),
    **{
        f"model_phase_map_{c}": (
            "model_phase_map",
            "Model phase maps",
            {"figure": "model phase map", "model": c},
        )
        for c in CLASSIFIER_FILES
    },
    "onset_map": ("onset_map", "Onset maps", {"figure": "onset map"}),
    "phase_diagram": (
        "phase_diagram",
        "Onset maps",
        {"figure": "phase diagram at any radius"},
    ),
    **{
        f"regression_errors_{v}": (
            "regression_errors",
            "Regression errors",
            {"figure": "regression errors", "model": f"regressor_{v}"},
        )
        for v in REGRESSORS
    },
    "truth_slice": (
        "truth_slice",
        "Phase maps against the solver",
        {"figure": "truth slice"},
    ),
}


def scene_figure_outputs():
    """plot_scene's outputs: {name}_png (in the report, with its caption) and {name}_pdf per figure.
    Called in the rule itself, so the captions resolve against figures.smk's folder."""
    out = {}
    for name, (caption, category, labels) in SCENE_FIGURES.items():
        out[f"{name}_png"] = report(
            f"results/{{scene}}/figures/{name}.png",
            caption=f"../report/{caption}.rst",
            category=category,
            subcategory="{scene}",
            labels={"scene": "{scene}"} | labels,
        )
        out[f"{name}_pdf"] = f"results/{{scene}}/figures/{name}.pdf"
    return out


def classifier_metrics(wildcards):
    """Each classifier's metrics JSON, in CLASSIFIER_FILES order: what budmap.scan.best_classifier
    (the one rule naming the best) reads."""
    return [f"results/{wildcards.scene}/metrics/{c}.json" for c in CLASSIFIER_FILES]


def scene_figure_inputs(wildcards):
    """The dataset, every classifier (with its sidecar and metrics), every served regressor and
    the truth slice with its agreement: all that the scene's figures read."""
    models = f"results/{wildcards.scene}/models"
    return {
        "dataset": f"results/{wildcards.scene}/dataset.parquet",
        "folds": f"results/{wildcards.scene}/folds.parquet",
        "classifiers": [f"{models}/{f}" for f in CLASSIFIER_FILES.values()],
        "classifier_sidecars": [f"{models}/{c}.meta.json" for c in CLASSIFIER_FILES],
        "metrics": classifier_metrics(wildcards),
        "regressors": [f"{models}/regressor_{v}.pt" for v in REGRESSORS],
        "regressor_sidecars": [f"{models}/regressor_{v}.meta.json" for v in REGRESSORS],
        "slice": f"results/{wildcards.scene}/truth_slice.parquet",
        "agreement": f"results/{wildcards.scene}/metrics/truth_slice_agreement.json",
        "events": f"results/{wildcards.scene}/events.parquet",
        "boundary": f"{models}/boundary.meta.json",
        "boundary_arrays": f"{models}/boundary.npz",
    }


def truth_slice_runtime(wildcards, threads):
    """Minutes: 3x the expected solve time of the slice's grid points over the workers, at least 5."""
    steps = FIGURES["truth_slice"]["tension_steps"]
    points = steps * SCENES[wildcards.scene].c0_per_nm.steps
    seconds = points * config["solver"]["seconds_per_grid_point"] / threads
    return max(5, math.ceil(3 * seconds / 60))


def figure_targets():
    """Every figure's PNG and PDF; speed/accuracy and tiers only while their benchmark tables exist."""
    targets = expand(
        "results/{scene}/figures/{name}.{ext}",
        scene=SCENE_NAMES,
        name=list(SCENE_FIGURES),
        ext=["png", "pdf"],
    )
    targets += expand(
        "results/{scene}/metrics/truth_slice_agreement.json", scene=SCENE_NAMES
    )
    if Path(FIGURES["solver_benchmark"]).exists():
        targets += [
            "results/figures/speed_accuracy.png",
            "results/figures/speed_accuracy.pdf",
        ]
    if Path(FIGURES["tier_benchmark"]).exists():
        targets += ["results/figures/tiers.png", "results/figures/tiers.pdf"]
    return targets


def adaptive_targets():
    """Sensitivity (every scene) and the rounds figure (adaptive scenes)."""
    targets = expand(
        "results/{scene}/metrics/sensitivity.csv", scene=SCENE_NAMES
    ) + expand(
        "results/{scene}/figures/sensitivity.{ext}",
        scene=SCENE_NAMES,
        ext=["png", "pdf"],
    )
    return targets + expand(
        "results/{scene}/figures/adaptive_rounds.{ext}",
        scene=ADAPTIVE_SCENES,
        ext=["png", "pdf"],
    )


def final_targets():
    """The default targets (input of `all`): datasets, model metrics, figures."""
    return dataset_targets() + model_targets() + figure_targets() + adaptive_targets()
