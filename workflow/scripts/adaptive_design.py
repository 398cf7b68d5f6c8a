"""Round 0 of an adaptive scene: the initial space-filling design, with its shards."""

import logging

from budmap.config import Scene
from budmap.sampling import sample, write_round_samples


def main(smk) -> None:
    logging.basicConfig(filename=smk.log[0], filemode="w", level=logging.INFO, format="%(asctime)s %(message)s")
    scene = Scene.from_dict(smk.params.scene)
    samples = sample(scene, smk.params.combos_per_shard)
    write_round_samples(samples, smk.output[0])
    logging.info("scene %s: initial design of %d combinations in shards %s -> %s", scene.name, len(samples),
                 sorted(samples["shard"].unique().tolist()), smk.output[0])


main(snakemake)  # noqa: F821 (injected by Snakemake)
