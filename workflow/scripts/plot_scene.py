"""Every figure of one scene (rule plot_scene): the solver's phase maps, example shapes and
collapse (its events with the boundary models' surfaces), each classifier's phase map, the onset
map (the boundary models beside the best classifier), the phase diagram at the configured radii,
each served regressor's errors and the truth slice. One process reads the dataset and the models once and draws them all:
a process per figure spent more time starting than drawing."""

import json
import logging
from pathlib import Path

import pandas as pd
from threadpoolctl import threadpool_limits

from budmap.boundary import load_boundaries
from budmap.config import Scene
from budmap.dataset import read_dataset
from budmap.joblog import run_logged
from budmap.models.io import load_for_evaluation
from budmap.models.portable import outcome_probabilities
from budmap.plots.collapse import plot_collapse
from budmap.plots.common import save
from budmap.plots.data_phase_map import plot_data_phase_map
from budmap.plots.example_shapes import plot_example_shapes
from budmap.plots.model_phase_map import plot_model_phase_map
from budmap.plots.onset_map import plot_onset_map
from budmap.plots.phase_diagram import plot_phase_diagram
from budmap.plots.regression_errors import plot_regression_errors
from budmap.plots.truth_slice import plot_truth_slice
from budmap.scan import best_classifier
from budmap.truth import read_slice


def main(smk) -> None:
    threadpool_limits(smk.threads)
    p, name = smk.params, smk.wildcards.scene
    scene = Scene.from_dict(p.scene)

    def draw(figure: str, fig) -> None:
        save(fig, smk.output[f"{figure}_png"], smk.output[f"{figure}_pdf"])
        logging.info("wrote %s and %s", smk.output[f"{figure}_png"], smk.output[f"{figure}_pdf"])

    frame = read_dataset(smk.input.dataset)
    folds = pd.read_parquet(smk.input.folds)
    events = pd.read_parquet(smk.input.events)
    boundary = load_boundaries(smk.input.boundary)
    for policy in p.policies:
        draw(f"data_phase_map_{policy}", plot_data_phase_map(frame, scene, name, p.radius_bins, policy, folds))
    draw("example_shapes", plot_example_shapes(frame, name, list(scene.vary)))
    draw("collapse", plot_collapse(frame, scene, name, boundary, events))
    draw("phase_diagram", plot_phase_diagram(boundary, events, scene, name, p.phase_held, p.phase_radii,
                                             p.phase_points))

    classifiers = {c: load_for_evaluation(path) for c, path in zip(p.classifiers, smk.input.classifiers)}
    for c, model in classifiers.items():
        draw(f"model_phase_map_{c}", plot_model_phase_map(model, frame, scene, name, p.normalised_radii,
                                                          p.held_values, p.threshold, p.points))
    metrics = {c: json.loads(Path(m).read_text()) for c, m in zip(p.classifiers, smk.input.metrics)}
    best, why = best_classifier(metrics)  # the one rule (budmap.scan), as truth_slice_agreement.json's and predict's
    logging.info("the onset map draws %s%s", best, f" ({why})" if why else "")
    draw("onset_map", plot_onset_map(None if best is None else classifiers[best], frame, scene, name, p.held_values,
                                     p.points, boundary, events, why))

    for variant, path in zip(p.regressors, smk.input.regressors):
        draw(f"regression_errors_{variant}", plot_regression_errors(load_for_evaluation(path), frame, name,
                                                                    p.flat_height_nm))

    slice_ = read_slice(smk.input.slice)
    summary = json.loads(Path(smk.input.agreement).read_text())
    probabilities = {model.name: outcome_probabilities(model, slice_) for model in classifiers.values()}
    draw("truth_slice", plot_truth_slice(slice_, probabilities, summary["classifiers"], summary["at"], name,
                                         p.threshold, p.band_steps, summary["slice"]["preset"]))


run_logged(main, snakemake)  # noqa: F821 (injected by Snakemake)
