"""Merge a scene's shards into its dataset: checks, split by combination, provenance metadata."""

import logging

from budmap.dataset import merge_shards, provenance, read_samples, with_provenance, write_parquet_atomic


def main(smk) -> None:
    logging.basicConfig(filename=smk.log[0], filemode="w", level=logging.INFO, format="%(asctime)s %(message)s")
    scene = smk.params.scene
    table = merge_shards(
        smk.input.shards,
        read_samples(smk.input.samples),
        n_steps=scene["c0_per_nm"]["steps"],
        split=smk.params.split,
    )
    info = provenance(scene, smk.params.preset, smk.params.split, smk.params.repo_dir)
    write_parquet_atomic(with_provenance(table, info), smk.output[0])
    counts = table.group_by("split").aggregate([("combo_id", "count_distinct")]).to_pylist()
    logging.info("%d rows from %d shards -> %s; combinations per split: %s", table.num_rows, len(smk.input.shards), smk.output[0], counts)


main(snakemake)  # noqa: F821 (injected by Snakemake)
