"""One classifier's phase map, confusion matrix and precision-recall curve (paper Fig. 5-8)."""

import logging

from threadpoolctl import threadpool_limits

from budmap.config import Scene
from budmap.dataset import read_dataset
from budmap.joblog import run_logged
from budmap.models.io import load_for_evaluation
from budmap.plots.common import save
from budmap.plots.model_phase_map import plot_model_phase_map


def main(smk) -> None:
    threadpool_limits(smk.threads)
    classifier = load_for_evaluation(smk.input.model)
    fig = plot_model_phase_map(
        classifier, read_dataset(smk.input.dataset), Scene.from_dict(smk.params.scene), smk.wildcards.scene,
        smk.params.normalised_radii, smk.params.held_values, smk.params.threshold, smk.params.points,
    )
    save(fig, smk.output.png, smk.output.pdf)
    logging.info("wrote %s and %s", smk.output.png, smk.output.pdf)


run_logged(main, snakemake)  # noqa: F821 (injected by Snakemake)
