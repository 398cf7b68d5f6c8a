"""The branch first, the grid second: do events and outcomes depend on the c0 grid or the preset?

For each combination (sampled from the paper's files, both scenes, plus the named cases of the
issue: a 900 nm patch whose omega window is narrower than the README grid's step, a 60 nm patch
with pressure past a snap-through, the 45 nm hysteresis patch), budmap.folds.trace_branches is run

- with the balanced preset on nested grids over 0-0.07 1/nm: 50, 99 and 393 points (every point of
  each lies on the next: steps 0.07/49, /98, /392), and 100 and 199 (the issue's pair);
- with the accurate preset on the 99-point grid.

Printed: for every event, the largest disagreement in c0 r between the grids (target: within 2e-4
in c0 r or 0.1% of its c0, whichever is larger); the grid points whose outcome differs between
nested grids (target: none); balanced against accurate: the grid points both resolve whose
outcome differs, and the events' c0 r differences; unresolved grid points per grid; CPU seconds
per combination. --compare-with DIR (another copy of the budmap package, e.g. a clone at an older
commit) also runs that copy's trace_branches on the 100- and 199-point grids in the same process:
its outcome changes between them and its CPU time.

    OMP_NUM_THREADS=1 PYTHONPATH=workflow/scripts python benchmarks/branch_grid.py --combos 20 \
        --compare-with /path/to/old/workflow/scripts/budmap --out benchmarks/out/branch_grid.csv
"""

from __future__ import annotations

import argparse
import importlib
import importlib.machinery
import importlib.util
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "workflow" / "scripts"))

from budmap.folds import trace_branches  # noqa: E402
from budmap.params import MembraneParams  # noqa: E402
from paper_combos import paper_combinations  # noqa: E402

NAMED = [
    ("named", -1, dict(radius_nm=900.0, tension_pN_per_nm=0.0008, pressure_pN_per_nm2=0.0, rigidity_ratio=1.0)),
    ("named", -2, dict(radius_nm=60.0, tension_pN_per_nm=0.05, pressure_pN_per_nm2=1e-4, rigidity_ratio=1.0)),
    ("named", -3, dict(radius_nm=45.0, tension_pN_per_nm=0.02, pressure_pN_per_nm2=0.0, rigidity_ratio=1.0)),
]
NESTED = (50, 99, 393)
PAIR = (100, 199)


def load_copy(path: Path, name: str = "budmap_other"):
    """Another copy of the budmap package (a directory) imported under `name`: its folds module."""
    spec = importlib.machinery.ModuleSpec(name, None, is_package=True)
    spec.submodule_search_locations = [str(path)]
    pkg = importlib.util.module_from_spec(spec)
    sys.modules[name] = pkg
    return importlib.import_module(f"{name}.folds")


def grid(n: int) -> np.ndarray:
    return np.linspace(0.0, 0.07, n)


def primary_outcomes(traced) -> np.ndarray:
    rows = sorted((r for r in traced.records if r["primary"]), key=lambda r: r["step"])
    return np.array([r["outcome"] for r in rows])


def shared(coarse: int, fine: int) -> tuple[np.ndarray, np.ndarray]:
    """Indices of the coarse grid's points and of the same points on the fine grid."""
    k = (fine - 1) // (coarse - 1)
    assert k * (coarse - 1) == fine - 1
    return np.arange(coarse), np.arange(coarse) * k


def event_keys(events) -> dict:
    """Events keyed by (kind, branch, rank among same kind and branch)."""
    out, seen = {}, {}
    for e in events:
        key = (e["kind"], e["branch_id"])
        seen[key] = seen.get(key, -1) + 1
        out[(*key, seen[key])] = e
    return out


def event_spread(runs: dict) -> tuple[float, int, list[str]]:
    """Largest disagreement of an event's c0 r between runs, its allowance ratio (>1: over target),
    and events missing from some run."""
    keyed = {name: event_keys(tr.events) for name, tr in runs.items()}
    keys = set().union(*keyed.values())
    worst, over, missing = 0.0, 0, []
    for key in sorted(keys, key=str):
        got = [k[key]["c0_r"] for k in keyed.values() if key in k]
        if len(got) < len(keyed):
            missing.append(str(key))
            continue
        spread = max(got) - min(got)
        allowance = max(2e-4, 1e-3 * max(abs(g) for g in got))
        worst = max(worst, spread)
        over += spread > allowance
    return worst, over, missing


def run(scene: str, idx: int, values: dict, other_folds) -> dict:
    params = MembraneParams(**values)
    row = dict(scene=scene, paper_index=idx, **values)
    runs = {}
    for n in sorted(set(NESTED + PAIR)):
        t = time.process_time()
        runs[n] = trace_branches(params, grid(n), "balanced")
        row[f"cpu_s_{n}"] = time.process_time() - t
        row[f"unresolved_{n}"] = int(np.sum(primary_outcomes(runs[n]) == "unresolved"))
    t = time.process_time()
    accurate = trace_branches(params, grid(99), "accurate")
    row["cpu_s_accurate_99"] = time.process_time() - t
    changed = 0
    for coarse, fine in zip(NESTED[:-1], NESTED[1:]):
        a, b = shared(coarse, fine)
        changed += int(np.sum(primary_outcomes(runs[coarse])[a] != primary_outcomes(runs[fine])[b]))
    a, b = shared(*PAIR)
    changed += int(np.sum(primary_outcomes(runs[PAIR[0]])[a] != primary_outcomes(runs[PAIR[1]])[b]))
    row["outcomes_changed_between_grids"] = changed
    worst, over, missing = event_spread({n: runs[n] for n in (*NESTED, *PAIR)})
    row.update(event_spread_c0_r=worst, events_over_target=over, events_missing=";".join(missing),
               n_events=len(runs[99].events))
    bal, acc = primary_outcomes(runs[99]), primary_outcomes(accurate)
    both = (bal != "unresolved") & (acc != "unresolved")
    row["balanced_vs_accurate_outcomes_differ"] = int(np.sum(both & (bal != acc)))
    row["balanced_vs_accurate_both_resolved"] = int(np.sum(both))
    worst, over, missing = event_spread({"balanced": runs[99], "accurate": accurate})
    row.update(balanced_vs_accurate_event_spread_c0_r=worst, balanced_vs_accurate_events_over=over,
               balanced_vs_accurate_events_missing=";".join(missing))
    for kind in ("onset", "end"):
        e = next((e for e in runs[99].events if e["kind"] == kind), None)
        row[f"{kind}_c0_r"] = np.nan if e is None else e["c0_r"]
        row[f"{kind}_how"] = "" if e is None else e["how"]
    if other_folds is not None:
        old = {}
        for n in PAIR:
            t = time.process_time()
            old[n] = other_folds.trace_branches(params, grid(n), "balanced")
            row[f"other_cpu_s_{n}"] = time.process_time() - t
            row[f"other_unresolved_{n}"] = int(np.sum(primary_outcomes(old[n]) == "unresolved"))
        row["other_outcomes_changed_100_199"] = int(np.sum(primary_outcomes(old[PAIR[0]])[a] != primary_outcomes(old[PAIR[1]])[b]))
    return row


def summary(df: pd.DataFrame) -> None:
    n = len(df)
    print(f"{n} combinations ({(df.scene == 'pressure').sum()} pressure, {(df.scene == 'rigidity').sum()} rigidity, "
          f"{(df.scene == 'named').sum()} named)")
    print(f"events: {df.n_events.sum()} on the 99-point grid; largest c0 r spread across the 50/99/393/100/199 grids "
          f"{df.event_spread_c0_r.max():.2e}; over target (2e-4 or 0.1%): {df.events_over_target.sum()}; "
          f"missing on some grid: {(df.events_missing != '').sum()} combinations")
    print(f"grid points whose outcome changes between nested grids (50 in 99 in 393, 100 in 199): "
          f"{df.outcomes_changed_between_grids.sum()}")
    print(f"balanced vs accurate (99 points): {df.balanced_vs_accurate_outcomes_differ.sum()} of "
          f"{df.balanced_vs_accurate_both_resolved.sum()} points both resolve differ; events' c0 r spread max "
          f"{df.balanced_vs_accurate_event_spread_c0_r.max():.2e}, {df.balanced_vs_accurate_events_over.sum()} over target, "
          f"{(df.balanced_vs_accurate_events_missing != '').sum()} combinations with an event only one preset finds")
    for g in (*NESTED, *PAIR):
        print(f"  {g}-point grid: unresolved {df[f'unresolved_{g}'].sum()} of {g * n} ({df[f'unresolved_{g}'].sum() / (g * n):.1%}), "
              f"CPU {df[f'cpu_s_{g}'].sum():.1f} s")
    if "other_cpu_s_100" in df:
        print(f"the other copy: 100-point CPU {df.other_cpu_s_100.sum():.1f} s (this one {df.cpu_s_100.sum():.1f} s, "
              f"ratio {df.cpu_s_100.sum() / df.other_cpu_s_100.sum():.2f}); unresolved 100 / 199: "
              f"{df.other_unresolved_100.sum()} / {df.other_unresolved_199.sum()}; outcomes changed 100 -> 199: "
              f"{df.other_outcomes_changed_100_199.sum()}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--combos", type=int, default=20, help="paper combinations, half per scene (0: all 830)")
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--no-named", action="store_true", help="leave out the issue's named combinations")
    ap.add_argument("--compare-with", type=Path, default=None, help="another copy of the budmap package to time beside")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    other = load_copy(args.compare_with) if args.compare_with else None
    combos = ([] if args.no_named else NAMED) + paper_combinations(args.combos, args.seed)
    rows = []
    for scene, idx, values in combos:
        rows.append(run(scene, idx, values, other))
        r = rows[-1]
        print(f"{scene} {idx}: onset {r['onset_c0_r']:.4f} ({r['onset_how']}), end {r['end_c0_r']:.4f} ({r['end_how']}), "
              f"changed {r['outcomes_changed_between_grids']}, spread {r['event_spread_c0_r']:.1e}, "
              f"bal/acc differ {r['balanced_vs_accurate_outcomes_differ']}, cpu {r['cpu_s_100']:.2f} s", flush=True)
    df = pd.DataFrame(rows)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        df.to_csv(args.out, index=False)
    summary(df)


if __name__ == "__main__":
    main()
