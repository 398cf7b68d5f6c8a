"""The onset map of a scene: omega onset c0 over tension x radius from the best classifier (by test
average precision), the solver's onsets on the scene's combinations as points."""

import json
import logging

from threadpoolctl import threadpool_limits

from budmap.config import Scene
from budmap.dataset import read_dataset
from budmap.joblog import run_logged
from budmap.models.io import load_for_evaluation
from budmap.plots.common import save
from budmap.plots.onset_map import plot_onset_map
from budmap.scan import classifier_score


def main(smk) -> None:
    threadpool_limits(smk.threads)
    scores = {path: classifier_score(json.loads(open(m).read())) for path, m in zip(smk.input.models, smk.input.metrics)}
    best = max(scores, key=scores.get)  # ties: the first listed (xgb)
    logging.info("test average precision: %s; drawing %s", scores, best)
    fig = plot_onset_map(load_for_evaluation(best), read_dataset(smk.input.dataset), Scene.from_dict(smk.params.scene),
                         smk.wildcards.scene, smk.params.held_values, smk.params.points)
    save(fig, smk.output.png, smk.output.pdf)
    logging.info("wrote %s and %s", smk.output.png, smk.output.pdf)


run_logged(main, snakemake)  # noqa: F821 (injected by Snakemake)
