"""Fold passing: coverage of checked shapes and cost, against the paper protocol and the default sweep.

For each sampled combination of the paper's files (both scenes), the c0 grid (100 points,
0-0.07 1/nm) is swept three ways:

- `paper`: the paper's protocol (its solve_bvp settings; descent rows included),
- `default`: the balanced preset, natural continuation stopping at the first failure,
- `folds`: the balanced preset with fold passing (budmap.folds).

A grid point is covered when at least one of its shapes passed the a-posteriori check
(residual on points that resolve the patch edge) -- solve_bvp's own word does not count.
Printed: covered and uncovered grid points per protocol, the ratio of uncovered points
(target: folds leaves at most half as many as paper), folds found, and seconds per
combination (target: folds at most 2x default).

    PYTHONPATH=workflow/scripts python benchmarks/folds.py --combos 40 --jobs 2 --out benchmarks/out/folds.csv

The paper protocol takes about 40 s per combination (9 core-hours for all 830), so the committed
tables split the work: `resources/folds_benchmark_830.csv` is default and folds on all 830,
`resources/folds_benchmark_paper60.csv` and `..._paper40.csv` the paper protocol on 60
(--combos 60 --seed 5) and 40 (--combos 40 --seed 7; 4 in both), and --paper-from compares a run
with paper tables on their shared combinations:

    OMP_NUM_THREADS=1 PYTHONPATH=workflow/scripts python benchmarks/folds.py --combos 0 --jobs 1 \
        --protocols default,folds --paper-from resources/folds_benchmark_paper60.csv resources/folds_benchmark_paper40.csv

A longer paper-protocol run can be cut short: --out is rewritten after every combination, and
--shuffle runs the combinations in a seeded random order (both scenes mixed), so what finished is a
random sample; --skip-from leaves out the combinations of earlier tables (or of the cut-short run,
to resume it). `resources/folds_benchmark_paper_more.csv` is such a run:

    OMP_NUM_THREADS=1 PYTHONPATH=workflow/scripts python benchmarks/folds.py --combos 0 --seed 21 --jobs 2 \
        --protocols paper --shuffle --skip-from resources/folds_benchmark_paper60.csv \
        resources/folds_benchmark_paper40.csv --out resources/folds_benchmark_paper_more.csv
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "workflow" / "scripts"))

from budmap.continuation import sweep  # noqa: E402
from budmap.folds import trace_branches  # noqa: E402
from budmap.params import MembraneParams  # noqa: E402
from paper_combos import paper_combination_keys, paper_combinations, write_table  # noqa: E402


def one(args) -> dict:
    scene, idx, values, steps, protocols, work_budget = args
    params = MembraneParams(**values)
    grid = np.linspace(0.0, 0.07, steps)
    out = dict(scene=scene, paper_index=idx, **values)
    for name in protocols:
        t0 = time.perf_counter()
        if name == "folds":
            traced = trace_branches(params, grid, "balanced", work_budget=work_budget)
            records, n_folds = traced.records, len(traced.folds)
            out["folds_budget_reached"] = traced.budget_reached
            out["folds_several"] = sum(n > 1 for n in pd.Series([r["step"] for r in records if r["converged"]]).value_counts())
        else:
            records, n_folds = sweep(params, grid, "paper" if name == "paper" else "balanced", follow_folds=False), 0
        out[f"{name}_seconds"] = time.perf_counter() - t0
        out[f"{name}_covered"] = len({r["step"] for r in records if r["converged"]})
        out[f"{name}_bvp_only"] = len({r["step"] for r in records if r["bvp_converged"]}) - out[f"{name}_covered"]
        out[f"{name}_folds"] = n_folds
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--combos", type=int, default=40, help="combinations sampled (half per scene); 0 = all 830")
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--protocols", default="paper,default,folds")
    ap.add_argument("--work-budget", type=float, default=3.0, help="trace_branches(work_budget=...)")
    ap.add_argument("--paper-from", type=Path, nargs="+", default=None,
                    help="tables of earlier --protocols paper runs: coverage compared on the shared combinations")
    ap.add_argument("--skip-from", type=Path, nargs="+", default=None,
                    help="tables of earlier runs: their combinations are not run again")
    ap.add_argument("--shuffle", action="store_true",
                    help="run the combinations in a seeded random order, both scenes mixed: a run cut short "
                         "(--out is written after every combination) is then a random sample")
    ap.add_argument("--table", type=Path, default=None,
                    help="summarise this earlier run's table instead of running (with --paper-from: compare it)")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    if args.table is not None:
        df = pd.read_csv(args.table)
        summarise(df, [p for p in ("paper", "default", "folds") if f"{p}_covered" in df], args)
        return 0
    protocols = args.protocols.split(",")
    tasks = [(scene, idx, values, args.steps, protocols, args.work_budget)
             for scene, idx, values in paper_combinations(args.combos, args.seed)]
    if args.skip_from:
        done = set(paper_combination_keys(args.skip_from))
        tasks = [t for t in tasks if (t[0], t[1]) not in done]
    if args.shuffle:
        tasks = [tasks[i] for i in np.random.default_rng(args.seed).permutation(len(tasks))]
    rows = []
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        for row in pool.map(one, tasks):  # in task order, so a cut-short run keeps a prefix
            rows.append(row)
            write_table(pd.DataFrame(rows), args.out)
    summarise(pd.DataFrame(rows), protocols, args)
    return 0


def summarise(df: pd.DataFrame, protocols: list[str], args) -> None:
    total = len(df) * args.steps
    print(f"{len(df)} combinations x {args.steps} c0 grid points = {total} grid points")
    for name in protocols:
        cov = int(df[f"{name}_covered"].sum())
        print(f"  {name:8s} covered {cov:6d} ({cov / total:.1%})  uncovered {total - cov:6d}  "
              f"solve_bvp-only (failed the check) {int(df[f'{name}_bvp_only'].sum()):5d}  "
              f"folds {int(df[f'{name}_folds'].sum()):4d}  "
              f"seconds/combination {df[f'{name}_seconds'].mean():.2f} (max {df[f'{name}_seconds'].max():.2f})")
    if {"paper", "folds"} <= set(protocols):
        up, uf = total - df["paper_covered"].sum(), total - df["folds_covered"].sum()
        print(f"uncovered folds / uncovered paper = {uf / max(up, 1):.3f} (target <= 0.5)")
    if {"default", "folds"} <= set(protocols):
        ratio = df["folds_seconds"] / df["default_seconds"]
        print(f"time folds / default per combination: mean of sums {df['folds_seconds'].sum() / df['default_seconds'].sum():.2f}, "
              f"median {ratio.median():.2f}, max {ratio.max():.2f} (target <= 2)")
        print(f"combinations whose trace spent its work budget ({args.work_budget:g} x the plain sweep): "
              f"{int(df['folds_budget_reached'].sum())} of {len(df)}; grid points with several solutions: "
              f"{int(df['folds_several'].sum())}")
    if args.paper_from is not None and "folds" in protocols:
        paper = pd.concat([pd.read_csv(path) for path in args.paper_from]).drop_duplicates(["scene", "paper_index"])
        paper = paper[["scene", "paper_index", "paper_covered", "paper_bvp_only"]]
        both = paper.merge(df[["scene", "paper_index", "folds_covered"]], on=["scene", "paper_index"])
        if both.empty:
            raise SystemExit(f"no combination of this run is in {', '.join(map(str, args.paper_from))}")
        grid_points = len(both) * args.steps
        up, uf = grid_points - both["paper_covered"].sum(), grid_points - both["folds_covered"].sum()
        lo, hi = bootstrap_ratio(args.steps - both["folds_covered"].to_numpy(), args.steps - both["paper_covered"].to_numpy())
        print(f"on the {len(both)} combinations of {', '.join(map(str, args.paper_from))}: uncovered paper {up}, folds {uf}, "
              f"folds / paper = {uf / max(up, 1):.3f} (target <= 0.5; 95% bootstrap interval over combinations "
              f"{lo:.3f}-{hi:.3f})")
        for scene, part in both.groupby("scene"):
            n = len(part) * args.steps
            up_s, uf_s = n - part["paper_covered"].sum(), n - part["folds_covered"].sum()
            print(f"  {scene}: {len(part)} combinations, paper covers {1 - up_s / n:.1%} and folds {1 - uf_s / n:.1%}; "
                  f"uncovered paper {up_s}, folds {uf_s}, folds / paper = {uf_s / max(up_s, 1):.3f}")


def bootstrap_ratio(ours: np.ndarray, paper: np.ndarray, n: int = 10000, seed: int = 0) -> tuple[float, float]:
    """95% percentile interval of sum(ours) / sum(paper) over combinations drawn with replacement."""
    idx = np.random.default_rng(seed).integers(0, len(ours), size=(n, len(ours)))
    ratios = ours[idx].sum(axis=1) / np.maximum(paper[idx].sum(axis=1), 1)
    lo, hi = np.percentile(ratios, [2.5, 97.5])
    return float(lo), float(hi)


if __name__ == "__main__":
    raise SystemExit(main())
