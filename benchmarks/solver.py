"""Solver presets: speed against accuracy, measured side by side in one run.

For each parameter combination, reference shapes (every shape the `accurate` continuation
accepted, polished with preset `reference`: tol 1e-5 on a refined graded mesh, and two
verified by one more refinement of the mesh) are the converged truth; every preset then sweeps the same c0 grid and is scored on the grid points where
solve_bvp accepted its shape:

- CPU seconds (time.process_time, all of this process's time: other jobs on a shared machine do
  not inflate it) per combination, counting everything the sweep does: the shape at c0 = 0, every
  converged and failing step with its halvings, records; and per accepted c0 grid point (that
  total / grid points where solve_bvp accepted a shape),
- the cost of a failing step (one natural-continuation advance that did not reach its grid point,
  all its tries): median CPU seconds, and as a ratio to the median converged step of the same sweep
  (benchmarks/step_cost.py books the time; docs/solver.md),
- the same sweep with fold passing (the library's default, budmap.folds, except for `paper`): CPU
  seconds per combination and per accepted grid point, fold passing included,
- largest and median distance (nm) between its profile and the reference at equal area,
- agreement of omega/hill labels with the reference,
- the fraction of grid points it reports as converged (a-posteriori check passed).

    PYTHONPATH=workflow/scripts python benchmarks/solver.py --combos 6 --steps 100 --out benchmarks/out/solver.csv

The accuracy columns score the plain sweep (follow_folds=False: the branch from the flat membrane,
which the references follow).

Run it with one BLAS thread (OMP_NUM_THREADS=1) so the timings are comparable.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "workflow" / "scripts"))

from budmap.continuation import polish, sweep_branches, trace  # noqa: E402
from budmap.steps import problem_at  # noqa: E402
from budmap.params import MembraneParams  # noqa: E402
from budmap.presets import PRESETS, get_preset  # noqa: E402
from budmap.shapes import label_of, profile_distance_nm, summarise  # noqa: E402
from step_cost import Ledger  # noqa: E402

RESOURCES = Path(__file__).resolve().parents[1] / "resources"

# Named combinations from the issue and the paper's files: a mid-size pressure bud, the
# 476 nm patch whose edge the paper's mesh misses, a small patch, and a 452.5 nm rigidity patch.
NAMED = [
    dict(radius_nm=179.375, tension_pN_per_nm=0.03848275862068967, pressure_pN_per_nm2=6.206896551724137e-05, rigidity_ratio=1.0),
    dict(radius_nm=476.25, tension_pN_per_nm=0.1043793103448276, pressure_pN_per_nm2=3.1034482758620685e-05, rigidity_ratio=1.0),
]


def combos(n_random: int, seed: int) -> list[MembraneParams]:
    out = [MembraneParams(**c) for c in NAMED]
    if n_random:
        frames = [pd.read_csv(RESOURCES / f"paper_combos_{s}.csv") for s in ("pressure", "rigidity")]
        pool = pd.concat(frames, ignore_index=True)
        pick = pool.sample(n=n_random, random_state=seed)
        cols = ["radius_nm", "tension_pN_per_nm", "pressure_pN_per_nm2", "rigidity_ratio"]
        out += [MembraneParams(**{k: float(row[k]) for k in cols}) for _, row in pick.iterrows()]
    return out


def timed_trace(params, grid, preset):
    """The plain sweep's records and results, and its Ledger (CPU time of everything it did)."""
    ledger = Ledger()
    with ledger.count():
        out = trace(params, grid, preset)
    return out, ledger


def timed_default_sweep(params, grid, preset) -> dict:
    """CPU time of the library's default sweep (fold passing) and the grid points it covers."""
    if get_preset(preset).protocol == "paper":  # fold passing does not apply to it
        return {}
    ledger = Ledger()
    with ledger.count():
        records, found = sweep_branches(params, grid, preset, follow_folds=True)[:2]
    cost = ledger.summary()
    return dict(folds_cpu_s=cost["cpu_s"], folds_accepted_steps=len({r["step"] for r in records if r["bvp_converged"]}),
                folds_failing_s=cost["step_failed_s"] + cost["arc_failed_s"], folds=len(found))


def primary_by_step(traced):
    return {rec["step"]: (rec, res) for rec, res in traced if rec["primary"]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--combos", type=int, default=4, help="random paper combinations besides the named ones")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--steps", type=int, default=100, help="c0 grid points from 0 to --c0-max")
    ap.add_argument("--c0-max", type=float, default=0.07, help="1/nm")
    ap.add_argument("--presets", default=",".join(p for p in PRESETS if p != "reference"))
    ap.add_argument("--out", type=Path, default=None, help="CSV of the per-preset table")
    args = ap.parse_args(argv)

    grid = np.linspace(0.0, args.c0_max, args.steps)
    names = args.presets.split(",")
    for n in names:
        get_preset(n)
    rows = []
    verify = get_preset("reference", n_bulk=800, pole_nodes=80, edge_spacing=0.05, edge_halfwidth=16.0, node_growth=2.0)
    for params in combos(args.combos, args.seed):
        tag = f"r={params.radius_nm:g} nm, tension={params.tension_pN_per_nm:.4g}, P={params.pressure_pN_per_nm2:.3g}, delta={params.rigidity_ratio:.3g}"
        # Reference: every shape the accurate continuation accepted, polished at tol 1e-5 on a
        # refined mesh; two of them polished once more on a mesh twice as fine to verify it.
        ref = {}
        for s, (rec, res) in primary_by_step(trace(params, grid, "accurate")).items():
            if res is not None and res.bvp_converged:
                pol = polish(params, grid[s], res, "reference")
                if pol.converged:
                    ref[s] = pol
        ref_check = []
        for s in list(ref)[:: max(1, len(ref) // 2)][:2]:
            again = polish(params, grid[s], ref[s], verify)
            if again.converged:
                prob = problem_at(params, grid[s], verify)
                ref_check.append(profile_distance_nm(prob, again.sol, again.a, ref[s].sol, ref[s].a))

        ref_label = {s: summarise(problem_at(params, grid[s], verify), r.sol, r.a).label for s, r in ref.items()}
        print(f"# {tag}: reference at {len(ref)}/{grid.size} steps; "
              f"reference vs refined: max {max(ref_check, default=float('nan')):.2e} nm", flush=True)
        for name in names:
            traced, ledger = timed_trace(params, grid, name)
            cost = ledger.summary()
            seconds = cost["cpu_s"]
            got = primary_by_step(traced)
            accepted = [s for s, (r, _) in got.items() if r["bvp_converged"]]
            errors, agree = [], []
            for s in accepted:
                rec, res = got[s]
                xref = ref.get(s)
                if xref is None:
                    continue
                prob = problem_at(params, grid[s], get_preset(name))
                errors.append(profile_distance_nm(prob, res.sol, res.a, xref.sol, xref.a))
                agree.append(label_of(rec["max_psi_deg"]) == ref_label[s])
            rows.append(dict(
                combo=tag, preset=name, cpu_s=seconds, accepted_steps=len(accepted),
                converged_step_s=cost["converged_step_s"], failing_steps=cost["failing_steps"],
                failing_step_s=cost["failing_step_s"], failing_ratio=cost["failing_ratio"],
                failing_s=cost["step_failed_s"],
                converged_steps=sum(r["converged"] for r, _ in got.values()),
                grid_points=grid.size, compared=len(errors),
                max_error_nm=max(errors, default=np.nan), median_error_nm=float(np.median(errors)) if errors else np.nan,
                label_agreement=float(np.mean(agree)) if agree else np.nan,
                **timed_default_sweep(params, grid, name),
            ))
            r = rows[-1]
            print(f"  {name:9s} {seconds:7.2f} CPU s  failing step {r['failing_ratio']:.3g}x a converged one  "
                  f"folds {r.get('folds_cpu_s', np.nan):.2f} CPU s  accepted {r['accepted_steps']:3d}  converged {r['converged_steps']:3d}  "
                  f"max {r['max_error_nm']:.3g} nm  median {r['median_error_nm']:.3g} nm  labels {r['label_agreement']:.3f}", flush=True)
    df = pd.DataFrame(rows)
    for col in ("folds_cpu_s", "folds_accepted_steps"):
        if col not in df:
            df[col] = np.nan
    summary = df.groupby("preset", sort=False).agg(
        seconds=("cpu_s", "sum"), accepted=("accepted_steps", "sum"), converged=("converged_steps", "sum"),
        failing=("failing_s", "sum"), failing_steps=("failing_steps", "sum"), failing_ratio_max=("failing_ratio", "max"),
        folds_seconds=("folds_cpu_s", "sum"), folds_accepted=("folds_accepted_steps", "sum"),
        grid=("grid_points", "sum"), max_error_nm=("max_error_nm", "max"), median_error_nm=("median_error_nm", "median"),
        label_agreement=("label_agreement", "mean"),
    )
    n_combos = df["combo"].nunique()
    summary["cpu_s_per_combo"] = summary["seconds"] / n_combos
    summary["seconds_per_step"] = summary["seconds"] / summary["accepted"].clip(lower=1)
    summary["failing_step_s"] = summary["failing"] / summary["failing_steps"].where(summary["failing_steps"] > 0)
    summary["failing_share"] = summary["failing"] / summary["seconds"]
    summary["folds_cpu_s_per_combo"] = summary["folds_seconds"].where(summary["folds_accepted"] > 0) / n_combos
    summary["folds_seconds_per_step"] = summary["folds_seconds"] / summary["folds_accepted"].where(summary["folds_accepted"] > 0)
    if "paper" in summary.index:
        summary["speedup_vs_paper"] = summary.loc["paper", "seconds_per_step"] / summary["seconds_per_step"]
    summary["fraction_converged"] = summary["converged"] / summary["grid"]
    cols = ["cpu_s_per_combo", "seconds_per_step", "failing_step_s", "failing_ratio_max", "failing_share",
            "folds_cpu_s_per_combo", "folds_seconds_per_step", "speedup_vs_paper", "max_error_nm", "median_error_nm", "label_agreement", "fraction_converged"]
    cols = [c for c in cols if c in summary]
    print()
    print(summary[cols].to_markdown(floatfmt=".4g") if _has_tabulate() else summary[cols].to_string())
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        summary[cols].reset_index().to_csv(args.out, index=False)
        df.to_csv(args.out.with_name(args.out.stem + "_per_combo.csv"), index=False)
    return 0


def _has_tabulate() -> bool:
    try:
        import tabulate  # noqa: F401
    except ImportError:
        return False
    return True


if __name__ == "__main__":
    raise SystemExit(main())
