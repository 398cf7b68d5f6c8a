"""Trace paper combinations with the library on the path, or compare two such runs point by point.

What a solver change does to the dataset, before any workflow run: every record of the default
trace (budmap.folds.trace_branches, `balanced`, the default c0 grid) of N paper combinations, and
its CPU time. Run once per version of the library (PYTHONPATH picks it), then compare:

    git archive <commit> workflow/scripts/budmap | tar -x -C /tmp/base
    OMP_NUM_THREADS=1 PYTHONPATH=/tmp/base/workflow/scripts python benchmarks/traces.py --combos 40 --seed 3 --out /tmp/before
    OMP_NUM_THREADS=1 PYTHONPATH=workflow/scripts python benchmarks/traces.py --combos 40 --seed 3 --out /tmp/after
    python benchmarks/traces.py --compare /tmp/before /tmp/after

The comparison prints the primary grid points' outcomes (before x after), the shapes gained and
lost, the largest height change (nm) where both have a shape, the grid points whose height moved by
more than 1e-3 nm, the combinations whose trace ended differently, and the CPU ratio.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import pandas as pd
from paper_combos import paper_combinations
from threadpoolctl import threadpool_limits

GRID = np.linspace(0.0, 0.07, 100)  # the default config's c0 grid
KEYS = ["scene", "paper_index", "step"]


def trace(n: int, seed: int) -> tuple[pd.DataFrame, pd.DataFrame]:
    from budmap.folds import trace_branches
    from budmap.params import MembraneParams

    records, combos = [], []
    with threadpool_limits(limits=1):
        for scene, index, values in paper_combinations(n, seed):
            t0 = time.process_time()
            traced = trace_branches(MembraneParams(**values), GRID, "balanced")
            combos.append({"scene": scene, "paper_index": index, "cpu_s": time.process_time() - t0,
                           "end": traced.end.value, "folds": len(traced.folds)})
            records += [{"scene": scene, "paper_index": index, **{k: r[k] for k in
                         ("step", "branch_id", "primary", "status", "converged", "outcome", "height_nm")}}
                        for r in traced.records]
            print(f"{scene} {index}: {combos[-1]['cpu_s']:.2f} CPU s, {traced.end.value}", flush=True)
    return pd.DataFrame(records), pd.DataFrame(combos)


def compare(before: Path, after: Path) -> None:
    ra, rb = (pd.read_parquet(p.with_suffix(".records.parquet")) for p in (before, after))
    ca, cb = (pd.read_csv(p.with_suffix(".combos.csv")) for p in (before, after))
    pa, pb = (r[r["primary"]] for r in (ra, rb))
    both = pa.merge(pb, on=KEYS, how="outer", suffixes=("_before", "_after")).set_index(KEYS)
    print(pd.crosstab(both["outcome_before"], both["outcome_after"]).to_string())
    # (a grid point missing on one side is NaN there after the outer merge: no shape, not True)
    shaped = both["converged_before"].eq(True) & both["converged_after"].eq(True)
    moved = (both["height_nm_before"] - both["height_nm_after"]).abs()
    print(f"grid points with a shape: {int(pa['converged'].sum())} -> {int(pb['converged'].sum())}; "
          f"shapes in all: {int(ra['converged'].sum())} -> {int(rb['converged'].sum())}; "
          f"largest height change where both have one: {moved[shaped].max():.3g} nm")
    shifted = both[shaped & (moved > 1e-3)][["height_nm_before", "height_nm_after"]]
    print(f"grid points whose height moved by more than 1e-3 nm: {len(shifted)}")
    if len(shifted):
        print(shifted.to_string())
    ends = ca.merge(cb, on=["scene", "paper_index"], suffixes=("_before", "_after"))
    ended = ends[ends["end_before"] != ends["end_after"]][["scene", "paper_index", "end_before", "end_after"]]
    print(f"combinations whose trace ended differently: {len(ended)}")
    if len(ended):
        print(ended.to_string(index=False))
    ratio = ends["cpu_s_after"] / ends["cpu_s_before"]
    print(f"CPU s {ca['cpu_s'].sum():.1f} -> {cb['cpu_s'].sum():.1f} (ratio {cb['cpu_s'].sum() / ca['cpu_s'].sum():.3f}); "
          f"per combination, median {ratio.median():.2f} (10-90%: {ratio.quantile(0.1):.2f}-{ratio.quantile(0.9):.2f})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--combos", type=int, default=40, help="paper combinations, half per scene")
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--out", type=Path, help="prefix of the .records.parquet and .combos.csv written")
    ap.add_argument("--compare", type=Path, nargs=2, metavar=("BEFORE", "AFTER"), help="two --out prefixes")
    args = ap.parse_args()
    if args.compare:
        compare(*args.compare)
        return
    if args.out is None:
        ap.error("--out or --compare is required")
    records, combos = trace(args.combos, args.seed)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    records.to_parquet(args.out.with_suffix(".records.parquet"), index=False)
    combos.to_csv(args.out.with_suffix(".combos.csv"), index=False)


if __name__ == "__main__":
    main()
