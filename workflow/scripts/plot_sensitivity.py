"""Draw the scene's Sobol' indices (first order and total, per quantity and classifier)."""

import logging

import pandas as pd

from budmap.plots.adaptive import plot_sensitivity
from budmap.plots.common import save


def main(smk) -> None:
    logging.basicConfig(filename=smk.log[0], filemode="w", level=logging.INFO, format="%(asctime)s %(message)s")
    fig = plot_sensitivity(pd.read_csv(smk.input[0]), smk.wildcards.scene)
    save(fig, smk.output.png, smk.output.pdf)
    logging.info("wrote %s and %s", smk.output.png, smk.output.pdf)


main(snakemake)  # noqa: F821 (injected by Snakemake)
