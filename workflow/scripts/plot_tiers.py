"""Whole-run tiers: wall time against accuracy, from benchmarks/tiers.py's table."""

import logging

from budmap.joblog import run_logged
from budmap.plots.common import save
from budmap.plots.tiers import plot_tiers, read_tiers


def main(smk) -> None:
    table = read_tiers(smk.input[0])
    save(plot_tiers(table), smk.output.png, smk.output.pdf)
    logging.info("%d tiers -> %s, %s", table["tier"].nunique(), smk.output.png, smk.output.pdf)


run_logged(main, snakemake)  # noqa: F821 (injected by Snakemake)
