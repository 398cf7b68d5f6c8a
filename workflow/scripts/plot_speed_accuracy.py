"""Solver presets: seconds per step against profile error, from benchmarks/solver.py's table."""

import logging

from budmap.joblog import run_logged
from budmap.plots.common import save
from budmap.plots.speed_accuracy import plot_speed_accuracy, read_benchmark


def main(smk) -> None:
    table = read_benchmark(smk.input[0])
    save(plot_speed_accuracy(table, smk.params.default_preset), smk.output.png, smk.output.pdf)
    logging.info("%d presets -> %s, %s", len(table), smk.output.png, smk.output.pdf)


run_logged(main, snakemake)  # noqa: F821 (injected by Snakemake)
