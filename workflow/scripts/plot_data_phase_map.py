"""The solver's phase map of a scene's dataset (paper Fig. 3 / 4), under one label policy."""

import logging

import pandas as pd

from budmap.config import Scene
from budmap.dataset import read_dataset
from budmap.joblog import run_logged
from budmap.plots.common import save
from budmap.plots.data_phase_map import plot_data_phase_map


def main(smk) -> None:
    frame = read_dataset(smk.input.dataset)
    folds = pd.read_parquet(smk.input.folds)
    fig = plot_data_phase_map(
        frame, Scene.from_dict(smk.params.scene), smk.wildcards.scene, smk.params.radius_bins, smk.wildcards.policy,
        folds,
    )
    save(fig, smk.output.png, smk.output.pdf)
    logging.info("%d rows -> %s, %s", len(frame), smk.output.png, smk.output.pdf)


run_logged(main, snakemake)  # noqa: F821 (injected by Snakemake)
