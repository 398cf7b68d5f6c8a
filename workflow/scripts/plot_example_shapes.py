"""A hill and an omega from a scene's dataset, in nm, neck marked (paper Fig. 1C)."""

import logging

from budmap.config import Scene
from budmap.dataset import read_dataset
from budmap.joblog import run_logged
from budmap.plots.common import save
from budmap.plots.example_shapes import plot_example_shapes


def main(smk) -> None:
    scene = Scene.from_dict(smk.params.scene)
    fig = plot_example_shapes(read_dataset(smk.input[0]), smk.wildcards.scene, list(scene.vary))
    save(fig, smk.output.png, smk.output.pdf)
    logging.info("wrote %s and %s", smk.output.png, smk.output.pdf)


run_logged(main, snakemake)  # noqa: F821 (injected by Snakemake)
