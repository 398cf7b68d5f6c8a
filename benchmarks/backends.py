"""The solver's backends side by side: CPU seconds per accepted c0 step of the compiled kernel
(budmap.kernel), the numpy path (budmap.bvp) and, with --compare-with, another version of the
library (e.g. 49c86d3's, before the kernel), per preset, with fold passing and without; and
whether the compiled path gives what the numpy path gives.

    OMP_NUM_THREADS=1 PYTHONPATH=workflow/scripts python benchmarks/backends.py \\
        --compare-with /path/to/49c86d3/workflow/scripts/budmap --out benchmarks/out/backends.csv

Speed: each sweep (budmap.continuation.sweep_branches, the library's entry point) is timed in
CPU seconds (time.process_time: other jobs on a shared machine do not inflate it), the versions
interleaved sweep by sweep (timings compare only within one run), --repeats times; a step's cost
counts everything the sweep does (failing steps, fold passing, records), divided by the grid
points where solve_bvp accepted a shape (benchmarks/solver.py's count). The kernel is loaded
(or compiled) before the clock starts: that cost is once per machine, budmap.compiled.

Agreement (--agreement, on the same combinations and presets): budmap.folds.trace_branches and
budmap.continuation.trace on both backends, record by record: status, nodes, branch, outcome,
label; the traces' work (Jacobian evaluations x nodes, which budgets fold passing) and folds;
the largest height, profile and neck differences (nm) and relative energy difference.

Combinations: a small patch with folds (45 nm, tension 0.02, the hysteresis tests'), the 179 nm
pressure patch past a snap-through (benchmarks/step_cost.py's), the 476 nm pressure patch
(benchmarks/solver.py's), a 452.5 nm rigidity patch (rigidity ratio 0.2), then --combos random
paper combinations of both scenes.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "workflow" / "scripts"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from budmap import compiled, continuation  # noqa: E402
from budmap.folds import trace_branches  # noqa: E402
from budmap.params import MembraneParams  # noqa: E402
from budmap.presets import get_preset  # noqa: E402
from solver import NAMED, RESOURCES  # noqa: E402
from step_cost import load_version  # noqa: E402

COMBOS = [
    ("small patch (45 nm)", dict(radius_nm=45.0, tension_pN_per_nm=0.02)),
    ("snap-through, pressure (179 nm)", NAMED[0]),
    ("large patch, pressure (476 nm)", NAMED[1]),
    ("large patch, rigidity 0.2 (452.5 nm)", dict(radius_nm=452.5, tension_pN_per_nm=0.0081, rigidity_ratio=0.2)),
]


def combinations(n_random: int, seed: int) -> list[tuple[str, MembraneParams]]:
    out = [(name, MembraneParams(**c)) for name, c in COMBOS]
    if n_random:
        pool = pd.concat([pd.read_csv(RESOURCES / f"paper_combos_{s}.csv").assign(scene=s)
                          for s in ("pressure", "rigidity")], ignore_index=True)
        cols = ["radius_nm", "tension_pN_per_nm", "pressure_pN_per_nm2", "rigidity_ratio"]
        for _, row in pool.sample(n=n_random, random_state=seed).iterrows():
            out.append((f"{row['scene']} {int(row['paper_index'])}", MembraneParams(**{k: float(row[k]) for k in cols})))
    return out


def accepted(records) -> int:
    return len({r["step"] for r in records if r["bvp_converged"]})


def speed(combos, grid, presets, repeats, base) -> pd.DataFrame:
    rows = []
    for rep in range(repeats):
        for name, params in combos:
            for preset in presets:
                for folds in (False, True):
                    versions = [("compiled", None), ("numpy", None)] + ([("base", base)] if base else [])
                    for version, module in versions:  # interleaved: a load change hits all alike
                        t0 = time.process_time()
                        if module is None:
                            records, _ = continuation.sweep_branches(params, grid, get_preset(preset, backend=version),
                                                                     follow_folds=folds)
                        else:
                            records, _ = module.sweep_branches(params, grid, preset, follow_folds=folds)
                        rows.append(dict(run=rep, combo=name, preset=preset, folds=folds, version=version,
                                         cpu_s=time.process_time() - t0, accepted=accepted(records)))
            print(f"  run {rep}: {name} done", flush=True)
    return pd.DataFrame(rows)


def _records_agree(a, b) -> tuple[int, int, dict]:
    keys = ("step", "status", "n_nodes", "branch_id", "outcome", "label", "primary")
    same = sum(all(ra[k] == rb[k] for k in keys) for ra, rb in zip(a, b)) if len(a) == len(b) else 0
    both = [(ra, rb) for ra, rb in zip(a, b) if ra["converged"] and rb["converged"]] if len(a) == len(b) else []
    diff = dict(
        height_nm=max((abs(ra["height_nm"] - rb["height_nm"]) for ra, rb in both), default=0.0),
        profile_nm=max((float(np.max(np.abs(np.subtract(ra["r_nm"], rb["r_nm"])) + np.abs(np.subtract(ra["z_nm"], rb["z_nm"]))))
                        for ra, rb in both), default=0.0),
        neck_nm=max((abs(ra["neck_radius_nm"] - rb["neck_radius_nm"]) for ra, rb in both
                     if np.isfinite(ra["neck_radius_nm"]) or np.isfinite(rb["neck_radius_nm"])), default=0.0),
        energy_rel=max((abs(ra["energy_pN_nm"] - rb["energy_pN_nm"]) / abs(ra["energy_pN_nm"]) for ra, rb in both
                        if ra["energy_pN_nm"] != 0), default=0.0),
    )
    return same, len(a), diff


def agreement(combos, grid, presets) -> pd.DataFrame:
    rows = []
    for name, params in combos:
        for preset in presets:
            out = {b: trace_branches(params, grid, get_preset(preset, backend=b)) for b in ("numpy", "compiled")}
            a, b = out["numpy"], out["compiled"]
            same, n, diff = _records_agree(a.records, b.records)
            rows.append(dict(combo=name, preset=preset, sweep="folds", records=n, records_compiled=len(b.records),
                             same_records=same, same_work=(a.work_sweep, a.work_folds) == (b.work_sweep, b.work_folds),
                             same_folds=[(f.kind, f.branch_before) for f in a.folds] == [(f.kind, f.branch_before) for f in b.folds],
                             same_end=a.end == b.end, **diff))
            plain = {b: continuation.trace(params, grid, get_preset(preset, backend=b)) for b in ("numpy", "compiled")}
            recs = {b: [r for r, _ in plain[b]] for b in plain}
            work = {b: [res.work if res is not None else -1 for _, res in plain[b]] for b in plain}
            same, n, diff = _records_agree(recs["numpy"], recs["compiled"])
            rows.append(dict(combo=name, preset=preset, sweep="plain", records=n, records_compiled=len(recs["compiled"]),
                             same_records=same, same_work=work["numpy"] == work["compiled"], same_folds=True,
                             same_end=True, **diff))
            r = rows[-2]
            print(f"  {name}, {preset}: folds {r['same_records']}/{r['records']} records the same, work "
                  f"{'same' if r['same_work'] else 'DIFFERS'}, max height {r['height_nm']:.2g} nm, profile "
                  f"{r['profile_nm']:.2g} nm; plain {rows[-1]['same_records']}/{rows[-1]['records']}", flush=True)
    return pd.DataFrame(rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--combos", type=int, default=0, help="random paper combinations besides the named four")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--c0-max", type=float, default=0.07)
    ap.add_argument("--presets", default="fast,balanced,accurate")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--compare-with", type=Path, default=None, help="another version's budmap package directory")
    ap.add_argument("--agreement", action="store_true", help="compare the backends' results instead of timing")
    ap.add_argument("--out", type=Path, default=None, help="CSV: one row per sweep (speed) or per trace (agreement)")
    args = ap.parse_args(argv)
    presets = args.presets.split(",")
    for p in presets:
        get_preset(p)
    grid = np.linspace(0.0, args.c0_max, args.steps)
    combos = combinations(args.combos, args.seed)
    info = compiled.warm()
    print(f"kernel {'compiled' if info['compiled'] else 'loaded'} in {info['seconds']:.1f} s ({info['cache_dir']})", flush=True)
    if args.agreement:
        df = agreement(combos, grid, presets)
        print(df.to_string(index=False, float_format=lambda v: f"{v:.3g}"))
        total = df["records"].sum()
        print(f"records the same: {df['same_records'].sum()} of {total}; work the same in {df['same_work'].sum()} of "
              f"{len(df)} traces; folds and ends the same in {(df['same_folds'] & df['same_end']).sum()}; largest "
              f"height difference {df['height_nm'].max():.3g} nm, profile {df['profile_nm'].max():.3g} nm, neck "
              f"{df['neck_nm'].max():.3g} nm, energy {df['energy_rel'].max():.3g} relative")
    else:
        base = load_version(args.compare_with)[0] if args.compare_with else None
        df = speed(combos, grid, presets, args.repeats, base)
        tot = df.groupby(["preset", "folds", "version"], sort=False)[["cpu_s", "accepted"]].sum()
        tot["ms_per_step"] = 1e3 * tot["cpu_s"] / tot["accepted"].clip(lower=1)
        table = tot["ms_per_step"].unstack("version")
        for v in table.columns:
            if v != "compiled":
                table[f"{v} / compiled"] = table[v] / table["compiled"]
        print(f"CPU ms per accepted c0 step, {len(combos)} combinations x {args.steps} steps, {args.repeats} runs:")
        print(table.to_string(float_format=lambda v: f"{v:.3f}"))
        steps = tot["accepted"].unstack("version")
        print("accepted steps:\n" + steps.to_string())
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        df.to_csv(args.out, index=False)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
