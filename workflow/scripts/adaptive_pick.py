"""Round k of an adaptive scene: round k-1's table plus the combinations its classifiers are
least sure about (budmap.adaptive), and every candidate's score."""

import logging

from budmap.adaptive import next_round_samples
from budmap.config import Scene
from budmap.dataset import read_dataset
from budmap.joblog import run_logged
from budmap.models.io import load_for_evaluation
from budmap.sampling import read_round_samples, write_round_samples


def main(smk) -> None:
    scene = Scene.from_dict(smk.params.scene)
    models = [load_for_evaluation(p) for p in smk.input.models if not p.endswith(".meta.json")]
    round_ = int(smk.wildcards.round)
    samples, scored = next_round_samples(scene, read_round_samples(smk.input.samples), models, round_,
                                         smk.params.combos_per_shard, read_dataset(smk.input.dataset))
    write_round_samples(samples, smk.output.samples)
    scored.to_parquet(smk.output.candidates, index=False)
    picked = scored[scored["picked"]]
    logging.info("scene %s round %d: %d of %d candidates picked (acquisition %.3g-%.3g, candidates' median %.3g) -> %s",
                 scene.name, round_, len(picked), len(scored), picked["acquisition"].min(), picked["acquisition"].max(),
                 scored["acquisition"].median(), smk.output.samples)


run_logged(main, snakemake)  # noqa: F821 (injected by Snakemake)
