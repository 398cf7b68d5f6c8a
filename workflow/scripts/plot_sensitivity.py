"""Draw the scene's Sobol' indices (first order and total, per quantity and classifier)."""

import logging

import pandas as pd

from budmap.joblog import run_logged
from budmap.plots.adaptive import plot_sensitivity
from budmap.plots.common import save


def main(smk) -> None:
    fig = plot_sensitivity(pd.read_csv(smk.input[0]), smk.wildcards.scene)
    save(fig, smk.output.png, smk.output.pdf)
    logging.info("wrote %s and %s", smk.output.png, smk.output.pdf)


run_logged(main, snakemake)  # noqa: F821 (injected by Snakemake)
