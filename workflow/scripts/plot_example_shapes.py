"""A hill and an omega from a scene's dataset, in nm, neck marked (paper Fig. 1C)."""

import logging
import sys

from budmap.config import Scene
from budmap.dataset import read_dataset
from budmap.plots.common import save
from budmap.plots.example_shapes import plot_example_shapes


def main(smk) -> None:
    logging.basicConfig(filename=smk.log[0], filemode="w", level=logging.INFO, format="%(asctime)s %(message)s")
    sys.stderr = open(smk.log[0], "a")
    scene = Scene.from_dict(smk.params.scene)
    fig = plot_example_shapes(read_dataset(smk.input[0]), smk.wildcards.scene, list(scene.vary))
    save(fig, smk.output.png, smk.output.pdf)
    logging.info("wrote %s and %s", smk.output.png, smk.output.pdf)


main(snakemake)  # noqa: F821 (injected by Snakemake)
