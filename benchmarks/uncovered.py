"""Where fold passing leaves grid points without a checked shape, and whether any other path reaches them.

For each combination the c0 grid (100 points, 0-0.07 1/nm) is traced with fold passing
(budmap.folds, balanced preset). The uncovered grid points above the highest c0 with a checked
shape (`top`) are put under one reason (`reason`), those below it are `gaps`:

- `laplace`: no shape at c0 = 0, the pressure above 2 tension / radius (no equilibrium expected),
- `no_start`: no shape at c0 = 0 otherwise,
- `fold_top`: `top` is an upper fold: the branch from the flat membrane turns back there, and no
  branch traced after it (U, unstable, omega, ...) comes back above it,
- otherwise the reason the trace ended, going up in c0 at `top` (`end`, from its message):
  - `neck_closes`: the branch ends where its contour would cross itself,
  - `pinching_neck`: the mesh grew past budmap.folds.PINCH_GROWTH (a neck narrowing to a point),
  - `max_folds`: the trace passed max_folds folds and the next c0 step failed again,
  - `budget`: the fold-passing work budget was spent,
  - `other`: anything else (arclength steps shrank, the branch left the grid).

`end` is recorded for every combination, `fold_top` ones included: how the trace ended after its
last fold (its message). --no-paths stops here (the census), without the paths below.

Then a second parameter is tried as the path to the points past the highest c0 the trace reached
(the first such point, 5 and 20 grid points on): at that c0, a membrane of higher tension (0.15
pN/nm or twice the combination's, traced from the flat membrane) is relaxed to the combination's
tension in geometric steps; in the pressure scene also the unpressurised membrane is inflated to
the combination's pressure. A path that reaches the target is a shape the trace missed; one that
stalls (steps halved below 1/512 of the path) shows how far along the path shapes exist.

    OMP_NUM_THREADS=1 PYTHONPATH=workflow/scripts python benchmarks/uncovered.py --jobs 1 \\
        --from resources/folds_benchmark_paper60.csv resources/folds_benchmark_paper40.csv \\
        --out resources/uncovered_paper96.csv

--from takes the combinations of earlier benchmark tables (scene, paper_index); without it,
--combos samples the paper's files as benchmarks/folds.py does.
"""

from __future__ import annotations

import argparse
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "workflow" / "scripts"))

from budmap.steps import problem_at  # noqa: E402
from budmap.dataset import above_snap_through  # noqa: E402
from budmap.folds import fold_records, trace_branches  # noqa: E402
from budmap.params import MembraneParams  # noqa: E402
from budmap.presets import get_preset  # noqa: E402
from budmap.solve import cpu_deadline, solve_shape  # noqa: E402
from paper_combos import paper_combinations, write_table  # noqa: E402

REASONS = [  # (reason, a fragment of the trace's failure message), first match wins
    ("laplace", "exceeds 2 tension / radius"),
    ("no_start", "no shape at c0 = 0"),
    ("neck_closes", "self_crossing"),
    ("neck_closes", "crosses itself"),
    ("pinching_neck", "pinching neck"),
    ("budget", "budget"),
    ("max_folds", "max_folds"),
]
OFFSETS = (1, 5, 20)
MIN_PATH_STEP = 1.0 / 512


def reason_of(message: str) -> str:
    return next((name for name, fragment in REASONS if fragment in message), "other")


def covered_shapes(params: MembraneParams, grid: np.ndarray) -> dict[int, object]:
    """Checked shapes of a fold-passing trace by grid index (the first found at each)."""
    traced = trace_branches(params, grid, "balanced")
    shapes: dict[int, object] = {}
    for rec, res in zip(traced.records, traced.results):
        if rec["converged"]:
            shapes.setdefault(rec["step"], res)
    return shapes


def follow_path(path, c0: float, start, preset) -> float:
    """Solve along path(f), f from 0 to 1, at fixed c0, from the shape `start` at f = 0; steps
    halve on failure down to MIN_PATH_STEP. Returns how far along the path shapes were found."""
    done, h, last = 0.0, 0.125, start
    while done < 1.0:
        f = min(1.0, done + h)
        res = solve_shape(problem_at(path(f), c0, preset), last.a, last.u, preset, cpu_deadline(preset.time_limit_s))
        if res.converged:
            done, last, h = f, res, h * 1.5
        else:
            h *= 0.5
            if h < MIN_PATH_STEP:
                break
    return done


def one(task) -> list[dict]:
    scene, idx, values, no_paths = task
    params = MembraneParams(**values)
    grid = np.linspace(0.0, 0.07, 100)
    preset = get_preset("balanced")
    traced = trace_branches(params, grid, "balanced")
    covered = {r["step"] for r in traced.records if r["converged"]}
    message = next((r["message"] for r in traced.records if not r["converged"]), "")
    end = reason_of(message) if message else ""
    top = max(covered) if covered else -1
    frame = pd.DataFrame({"combo_id": 0, "c0_per_nm": [r["c0_per_nm"] for r in traced.records],
                          "converged": [r["converged"] for r in traced.records]})
    folds = pd.DataFrame(fold_records(traced.folds), columns=["kind", "c0_per_nm"]).assign(combo_id=0)
    fold_top = bool(above_snap_through(frame, folds).any())
    base = dict(scene=scene, paper_index=idx, **values, covered=len(covered),
                uncovered=grid.size - len(covered), top=top, gaps=top + 1 - len(covered),
                folds=len(traced.folds), reason="fold_top" if fold_top else end, end=end)
    rows = [dict(base, path="", offset=0, c0_per_nm=np.nan, reached=np.nan, start=False)]
    if no_paths or not covered or len(covered) == grid.size:
        return rows
    targets = sorted({top + o for o in OFFSETS if top + o < grid.size and top + o not in covered})
    tension_high = max(0.15, 2.0 * params.tension_pN_per_nm)
    paths = {"tension": (replace(params, tension_pN_per_nm=tension_high),
                         lambda f: replace(params, tension_pN_per_nm=tension_high * (params.tension_pN_per_nm / tension_high) ** f))}
    if params.pressure_pN_per_nm2 > 0.0:
        paths["pressure"] = (replace(params, pressure_pN_per_nm2=0.0),
                             lambda f: replace(params, pressure_pN_per_nm2=f * params.pressure_pN_per_nm2))
    for name, (origin, path) in paths.items():
        starts = covered_shapes(origin, grid)
        for k in targets:
            start = starts.get(k)
            reached = follow_path(path, float(grid[k]), start, preset) if start is not None else np.nan
            rows.append(dict(base, path=name, offset=k - top, c0_per_nm=float(grid[k]), reached=reached,
                             start=start is not None))
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--from", dest="tables", type=Path, nargs="+", default=None,
                    help="benchmark tables whose (scene, paper_index) combinations to take")
    ap.add_argument("--combos", type=int, default=20, help="without --from: combinations sampled (half per scene)")
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--no-paths", action="store_true", help="the census of reasons only, no second-parameter paths")
    ap.add_argument("--paper-from", type=Path, nargs="+", default=None,
                    help="paper-protocol tables of benchmarks/folds.py: the census against their uncovered points")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    tasks = [(*task, args.no_paths) for task in paper_combinations(args.combos, args.seed, args.tables)]
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        rows = [row for rows in pool.map(one, tasks) for row in rows]
    df = pd.DataFrame(rows)
    write_table(df, args.out)
    summarise(df, args.paper_from)
    return 0


def summarise(df: pd.DataFrame, paper_from: list[Path] | None) -> None:
    combos = df[df["path"] == ""]
    total = int(combos["uncovered"].sum())
    above = combos["uncovered"] - combos["gaps"]
    print(f"{len(combos)} combinations x 100 grid points: {total} uncovered after fold passing, "
          f"{int(combos['gaps'].sum())} of them below the highest c0 with a checked shape")
    for reason, group in combos[above > 0].groupby("reason"):
        ends = ", ".join(f"{e} {n}" for e, n in group["end"].value_counts().items())
        print(f"  {reason:14s} {int(above[group.index].sum()):5d} grid points above it on {len(group):3d} combinations"
              f" (trace ended: {ends})")
    if paper_from:
        paper = pd.concat([pd.read_csv(t) for t in paper_from]).drop_duplicates(["scene", "paper_index"])
        both = combos.merge(paper[["scene", "paper_index", "paper_covered"]], on=["scene", "paper_index"])
        up = int((100 - both["paper_covered"]).sum())
        floor = both["reason"].isin(["laplace", "fold_top"])
        fixed = int((both["uncovered"] - both["gaps"])[floor].sum())
        print(f"on the {len(both)} combinations with a paper-protocol run: paper leaves {up} uncovered, fold passing "
              f"{int(both['uncovered'].sum())} (ratio {both['uncovered'].sum() / max(up, 1):.3f}); above a fold top or "
              f"the Laplace bound: {fixed}, {fixed / max(up, 1):.3f} of the paper's uncovered points")
    tried = df[df["path"] != ""]
    for name, group in tried.groupby("path"):
        started = group[group["start"]]
        reached = started[started["reached"] == 1.0]
        print(f"path in {name}: {len(group)} grid points past the trace's highest c0, {len(started)} with a start; "
              f"reached {len(reached)} (grid points past the top: {sorted(reached['offset'].tolist())}); "
              f"median fraction of the path {started['reached'].median():.2f}")


if __name__ == "__main__":
    raise SystemExit(main())
