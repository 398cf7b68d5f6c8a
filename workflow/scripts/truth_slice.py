"""Solve the scene's dense truth slice directly (every varied parameter but tension fixed, tension x c0)."""

import logging

from budmap.config import Scene
from budmap.dataset import records_to_table, write_parquet_atomic
from budmap.joblog import run_logged
from budmap.presets import get_preset
from budmap.truth import solve_slice


def main(smk) -> None:
    scene = Scene.from_dict(smk.params.scene)
    logging.info(
        "scene %s: truth slice at %s, %d tensions x %d c0 steps, preset %s (%s backend), %d workers",
        scene.name, smk.params.at, smk.params.tension_steps, scene.c0_per_nm.steps, smk.params.preset,
        smk.params.backend, smk.threads,
    )
    records = solve_slice(
        scene, smk.params.at, smk.params.tension_steps, get_preset(smk.params.preset, backend=smk.params.backend),
        workers=smk.threads,
        follow_folds=smk.params.follow_folds, label_policy=smk.params.label_policy, work_budget=smk.params.work_budget,
    )
    write_parquet_atomic(records_to_table(records), smk.output[0])
    logging.info("wrote %d rows to %s", len(records), smk.output[0])


run_logged(main, snakemake)  # noqa: F821 (injected by Snakemake)
