"""Round 0 of an adaptive scene: the initial space-filling design, with its shards."""

import logging

from budmap.config import Scene
from budmap.joblog import run_logged
from budmap.sampling import sample, write_round_samples


def main(smk) -> None:
    scene = Scene.from_dict(smk.params.scene)
    samples = sample(scene, smk.params.combos_per_shard)
    write_round_samples(samples, smk.output[0])
    logging.info("scene %s: initial design of %d combinations in shards %s -> %s", scene.name, len(samples),
                 sorted(samples["shard"].unique().tolist()), smk.output[0])


run_logged(main, snakemake)  # noqa: F821 (injected by Snakemake)
