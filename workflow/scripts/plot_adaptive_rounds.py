"""Draw where each round of an adaptive scene put its combinations."""

import logging

from budmap.config import Scene
from budmap.dataset import read_dataset
from budmap.plots.adaptive import plot_rounds
from budmap.plots.common import save
from budmap.sampling import read_round_samples


def main(smk) -> None:
    logging.basicConfig(filename=smk.log[0], filemode="w", level=logging.INFO, format="%(asctime)s %(message)s")
    scene = Scene.from_dict(smk.params.scene)
    fig = plot_rounds(scene, read_round_samples(smk.input.samples), read_dataset(smk.input.dataset))
    save(fig, smk.output.png, smk.output.pdf)
    logging.info("wrote %s and %s", smk.output.png, smk.output.pdf)


main(snakemake)  # noqa: F821 (injected by Snakemake)
