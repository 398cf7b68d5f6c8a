"""Draw where each round of an adaptive scene put its combinations."""

import logging

from budmap.config import Scene
from budmap.dataset import read_dataset
from budmap.joblog import run_logged
from budmap.plots.adaptive import plot_rounds
from budmap.plots.common import save
from budmap.sampling import read_round_samples


def main(smk) -> None:
    scene = Scene.from_dict(smk.params.scene)
    fig = plot_rounds(scene, read_round_samples(smk.input.samples), read_dataset(smk.input.dataset))
    save(fig, smk.output.png, smk.output.pdf)
    logging.info("wrote %s and %s", smk.output.png, smk.output.pdf)


run_logged(main, snakemake)  # noqa: F821 (injected by Snakemake)
