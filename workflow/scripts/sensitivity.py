"""Sobol' indices of each classifier's omega probability and onset c0 (budmap.sensitivity) -> CSV."""

import logging

from budmap.config import Scene
from budmap.joblog import run_logged
from budmap.models.io import load_for_evaluation
from budmap.sensitivity import scene_sensitivity


def main(smk) -> None:
    scene = Scene.from_dict(smk.params.scene)
    models = [load_for_evaluation(p) for p in smk.input.models if not p.endswith(".meta.json")]
    table = scene_sensitivity(scene, models, threshold=smk.params.threshold, seed=smk.params.seed)
    table.to_csv(smk.output[0], index=False)
    logging.info("scene %s:\n%s", scene.name, table.to_string(index=False))


run_logged(main, snakemake)  # noqa: F821 (injected by Snakemake)
