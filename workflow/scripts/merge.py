"""Merge a scene's shards into its dataset (checks, split by combination, provenance metadata),
and its fold and event tables into one each."""

import logging

from budmap.dataset import (
    merge_event_shards,
    merge_fold_shards,
    merge_shards,
    provenance,
    read_samples,
    shard_arithmetic,
    with_provenance,
    write_parquet_atomic,
)
from budmap.joblog import run_logged


def main(smk) -> None:
    scene = smk.params.scene
    samples = read_samples(smk.input.samples)
    table = merge_shards(
        smk.input.shards,
        samples,
        n_steps=scene["c0_per_nm"]["steps"],
        split=smk.params.split,
    )
    paths = shard_arithmetic(smk.input.shards)
    if len(paths) > 1:
        logging.warning(
            "the shards were solved on %d floating-point paths (%s): their shapes may differ in the last bits, "
            "and a trace at the edge of convergence may resolve on one and not on another "
            "(docs/outcomes.md)", len(paths), "; ".join(f"shards {p['shards']}: {p['arithmetic']}" for p in paths))
    info = provenance(scene, smk.params.preset, smk.params.split, smk.params.repo_dir, paths)
    folds = merge_fold_shards(smk.input.fold_shards, samples)
    events = merge_event_shards(smk.input.event_shards, samples)
    write_parquet_atomic(with_provenance(folds, info), smk.output.folds)
    write_parquet_atomic(with_provenance(events, info), smk.output.events)
    write_parquet_atomic(with_provenance(table, info), smk.output.dataset)
    counts = table.group_by("split").aggregate([("combo_id", "count_distinct")]).to_pylist()
    logging.info("%d rows from %d shards -> %s; combinations per split: %s", table.num_rows, len(smk.input.shards), smk.output.dataset, counts)
    logging.info("%d folds -> %s; %d events -> %s", folds.num_rows, smk.output.folds, events.num_rows, smk.output.events)


run_logged(main, snakemake)  # noqa: F821 (injected by Snakemake)
