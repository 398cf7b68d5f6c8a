"""Solve one shard: each of its combinations' branches traced and read at the scene's c0 grid ->
its rows, its folds and its events, one Parquet file each.

A failed solve is a row with its status (budmap.continuation.sweep never raises for one), so the
job fails only on a bug. Progress (combinations done, rate, ETA) goes to the log.
"""

import logging
import time

import pandas as pd
from threadpoolctl import threadpool_limits
from tqdm import tqdm

from budmap.config import Scene
from budmap.continuation import sweep_branches
from budmap.dataset import (
    EVENT_SCHEMA,
    FOLD_SCHEMA,
    PHYSICAL_COLUMNS,
    arithmetic,
    read_samples,
    records_to_table,
    with_provenance,
    write_parquet_atomic,
)
from budmap.folds import fold_records
from budmap.joblog import run_logged
from budmap.params import MembraneParams


def solve_shard(
    samples: pd.DataFrame, scene: Scene, shard: int, preset: str, log: logging.Logger,
    follow_folds: bool = False, label_policy: str = "first", work_budget: float = 3.0,
) -> tuple[list[dict], list[dict], list[dict]]:
    combos = samples[samples["shard"] == shard]
    grid = scene.c0_per_nm.grid()
    log.info("scene %s shard %d: %d combinations x %d c0 points, preset %s", scene.name, shard, len(combos), len(grid), preset)
    records, folds, events, start = [], [], [], time.perf_counter()
    for done, combo in enumerate(combos.itertuples(index=False), start=1):
        params = MembraneParams(**{name: getattr(combo, name) for name in PHYSICAL_COLUMNS})
        rows, found, located = sweep_branches(params, grid, preset=preset, follow_folds=follow_folds,
                                              label_policy=label_policy, work_budget=work_budget)
        keys = dict(
            scene=scene.name,
            combo_id=int(combo.combo_id),
            paper_index=None if pd.isna(combo.paper_index) else int(combo.paper_index),
            shard=shard,
        )
        for row in rows:
            row.update(keys)
        records.extend(rows)
        folds.extend({**keys, **params.as_dict(), **fold} for fold in fold_records(found))
        events.extend({**keys, **params.as_dict(), **event} for event in located)
        points = len({row["step"] for row in rows if row["converged"]})
        meter = tqdm.format_meter(done, len(combos), time.perf_counter() - start, unit="combo")
        log.info("%s | combo %d: %d/%d points with a shape, %d rows, %d folds, %d events", meter, combo.combo_id,
                 points, len(grid), len(rows), len(found), len(located))
    return records, folds, events


def main(smk) -> None:
    log = logging.getLogger("solve")
    # BLAS pools follow the rule's threads, so -j N runs N single-threaded solves side by side.
    with threadpool_limits(limits=smk.threads):
        records, folds, events = solve_shard(
            read_samples(smk.input[0]),
            Scene.from_dict(smk.params.scene),
            int(smk.wildcards.shard),
            smk.params.preset,
            log,
            smk.params.follow_folds,
            smk.params.label_policy,
            smk.params.work_budget,
        )
        # the folds and events first: the shard table is the job's completion mark for a reader
        write_parquet_atomic(records_to_table(folds, FOLD_SCHEMA), smk.output.folds)
        write_parquet_atomic(records_to_table(events, EVENT_SCHEMA), smk.output.events)
        # the merge records which floating-point path(s) the shards were solved on
        write_parquet_atomic(with_provenance(records_to_table(records), {"arithmetic": arithmetic()}), smk.output.rows)
    log.info("wrote %d rows to %s, %d folds to %s and %d events to %s", len(records), smk.output.rows, len(folds),
             smk.output.folds, len(events), smk.output.events)


run_logged(main, snakemake)  # noqa: F821 (injected by Snakemake)
