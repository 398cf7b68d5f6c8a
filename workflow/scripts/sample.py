"""Sample a scene's combinations (from its combos file or a seeded grid draw) with their shards."""

import logging

from budmap.config import Scene
from budmap.dataset import samples_table, write_parquet_atomic
from budmap.joblog import run_logged
from budmap.sampling import sample


def main(smk) -> None:
    scene = Scene.from_dict(smk.params.scene)
    samples = sample(scene, smk.params.combos_per_shard)
    write_parquet_atomic(samples_table(samples), smk.output[0])
    logging.info(
        "scene %s: %d combinations in %d shards -> %s",
        scene.name,
        len(samples),
        samples["shard"].nunique(),
        smk.output[0],
    )


run_logged(main, snakemake)  # noqa: F821 (injected by Snakemake)
