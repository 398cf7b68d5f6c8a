"""Outcome census: how many grid points get each physical outcome (budmap.outcomes), with and
without following the branch past a snap-through (budmap.folds RESOLVE_*), and what it costs.

    OMP_NUM_THREADS=1 PYTHONPATH=workflow/scripts python benchmarks/outcomes.py --combos 40 --seed 3 \
        --jobs 1 --out resources/outcomes_benchmark40.csv

One row per (combination, protocol): the outcome counts of its 100 grid points, the CPU seconds,
how the trace ended, and the narrowest neck radius (nm) on each traced branch (branch order),
which shows the neck narrowing along a snaking branch. The summary prints the unresolved share
per scene and the CPU ratio of resolving to not resolving.
"""

from __future__ import annotations

import argparse
import json
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pandas as pd
from paper_combos import paper_combinations, write_table
from threadpoolctl import threadpool_limits

from budmap.folds import trace_branches
from budmap.outcomes import OUTCOMES
from budmap.params import MembraneParams

GRID = np.linspace(0.0, 0.07, 100)  # the default config's c0 grid


def one(args):
    scene, index, values, resolve = args
    with threadpool_limits(limits=1):
        t0 = time.process_time()
        tr = trace_branches(MembraneParams(**values), GRID, "balanced", resolve=resolve)
        cpu = time.process_time() - t0
    df = pd.DataFrame(tr.records)
    counts = df[df["primary"]]["outcome"].value_counts()
    necks = df[df["converged"]].groupby("branch_id")["neck_radius_nm"].min()
    row = {"scene": scene, "paper_index": index, **values, "resolve": resolve, "cpu_s": cpu,
           "end": tr.end.value, "folds": len(tr.folds), "extended": tr.followed_on,
           "neck_min_by_branch_nm": json.dumps([None if np.isnan(v) else round(float(v), 2) for v in necks])}
    row |= {o: int(counts.get(o, 0)) for o in OUTCOMES}
    return row


def summary(table: pd.DataFrame) -> pd.DataFrame:
    g = table.groupby(["scene", "resolve"])
    out = g[list(OUTCOMES)].sum()
    out = out.div(out.sum(axis=1), axis=0).round(4)
    out["combinations"] = g.size()
    out["cpu_s"] = g["cpu_s"].sum().round(1)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--combos", type=int, default=40, help="paper combinations, half per scene (0: all 830)")
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--protocols", default="resolve,noresolve", help="resolve, noresolve or both")
    ap.add_argument("--out", type=Path)
    ap.add_argument("--table", type=Path, help="summarise an earlier --out table instead of running")
    args = ap.parse_args()
    if args.table:
        print(summary(pd.read_csv(args.table)).to_string())
        return
    protocols = [p == "resolve" for p in args.protocols.split(",")]
    jobs = [(s, i, v, r) for s, i, v in paper_combinations(args.combos, args.seed) for r in protocols]
    rows = []
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        for n, row in enumerate(pool.map(one, jobs), 1):
            rows.append(row)
            print(f"{n}/{len(jobs)} {row['scene']} {row['paper_index']} resolve={row['resolve']} {row['end']} "
                  f"cpu {row['cpu_s']:.1f} s unresolved {row['unresolved']} necks {row['neck_min_by_branch_nm']}", flush=True)
            write_table(pd.DataFrame(rows), args.out)
    print(summary(pd.DataFrame(rows)).to_string())


if __name__ == "__main__":
    main()
