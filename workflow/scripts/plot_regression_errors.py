"""A shape regressor's test-split errors (paper Fig. 9)."""

import logging

from threadpoolctl import threadpool_limits

from budmap.dataset import read_dataset
from budmap.joblog import run_logged
from budmap.models.io import load_for_evaluation
from budmap.plots.common import save
from budmap.plots.regression_errors import plot_regression_errors


def main(smk) -> None:
    threadpool_limits(smk.threads)
    regressor = load_for_evaluation(smk.input.model)
    fig = plot_regression_errors(regressor, read_dataset(smk.input.dataset), smk.wildcards.scene, smk.params.flat_height_nm)
    save(fig, smk.output.png, smk.output.pdf)
    logging.info("wrote %s and %s", smk.output.png, smk.output.pdf)


run_logged(main, snakemake)  # noqa: F821 (injected by Snakemake)
