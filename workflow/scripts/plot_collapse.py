"""The collapse figure of a scene: the solver's onsets and ends of the open shapes in the groups."""

import logging

from budmap.config import Scene
from budmap.dataset import read_dataset
from budmap.joblog import run_logged
from budmap.plots.collapse import plot_collapse
from budmap.plots.common import save


def main(smk) -> None:
    frame = read_dataset(smk.input.dataset)
    fig = plot_collapse(frame, Scene.from_dict(smk.params.scene), smk.wildcards.scene)
    save(fig, smk.output.png, smk.output.pdf)
    logging.info("%d rows -> %s, %s", len(frame), smk.output.png, smk.output.pdf)


run_logged(main, snakemake)  # noqa: F821 (injected by Snakemake)
