"""Where a sweep's CPU time goes: converged c0 steps, failing steps, fold passing, the rest.

A sweep (budmap.continuation.sweep_branches) is run with its step primitives wrapped, and the CPU
time (time.process_time: other jobs on a shared machine do not inflate it) of every call is booked:

- `step_ok` / `step_failed`: one natural-continuation advance (budmap.steps.advance) to a grid point,
  all its tries included (halvings, the sub-steps that converged short of the grid point); failed:
  it did not reach the grid point,
- `arc_ok` / `arc_failed`: one pseudo-arclength try round a fold (budmap.folds; failed: the arc
  length is halved), `arc_grid`: the solves at the grid points an arc crosses,
- `initial`: the shape at c0 = 0, `other`: the rest of the sweep (records, summaries, bookkeeping).

The figure of merit is the failing-step ratio: the CPU time of a failing advance over the median of
the converged ones in the same run. Default: the combination of issue 17, the plain sweep
(follow_folds=False) and the default one (fold passing), 7 runs each, medians:

    OMP_NUM_THREADS=1 PYTHONPATH=workflow/scripts python benchmarks/step_cost.py --repeats 7

--compare-with runs another version of the library in the same process, interleaved run by run
(timings compare only within one run on a shared machine), for example the commit before:

    git archive 4a42601 workflow/scripts/budmap | tar -x -C /tmp/base
    OMP_NUM_THREADS=1 PYTHONPATH=workflow/scripts python benchmarks/step_cost.py --repeats 7 \
        --compare-with /tmp/base/workflow/scripts/budmap

`Ledger` is what benchmarks/solver.py uses to count a sweep's time.
"""

from __future__ import annotations

import argparse
import importlib.machinery
import importlib.util
import sys
import time
from collections import defaultdict
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "workflow" / "scripts"))

from budmap import continuation, folds  # noqa: E402
from budmap.params import MembraneParams  # noqa: E402

ISSUE_COMBO = dict(radius_nm=179.375, tension_pN_per_nm=0.038483, pressure_pN_per_nm2=6.2e-05)

KINDS = ("initial", "step_ok", "step_failed", "arc_ok", "arc_failed", "arc_grid", "other")


def _wrapped(cont, fold):
    """(module, attribute) of every step primitive a sweep calls by name; each must exist, so a
    refactoring that renames one makes this benchmark fail instead of silently count less."""
    # (solve_arclength was folds' private _solve_arclength up to 49c86d3: either name, for
    # --compare-with an older copy)
    arc = "solve_arclength" if hasattr(fold, "solve_arclength") else "_solve_arclength"
    return [(cont, "advance"), (fold, "advance"), (cont, "initial_shape"),
            (fold, "initial_shape"), (fold, arc), (fold, "solve_shape")]


class Ledger:
    """CPU seconds per kind of call, and each advance's cost, over the sweeps run inside `count()`."""

    def __init__(self, modules=(continuation, folds)):
        self.modules = modules
        self.seconds: dict[str, float] = defaultdict(float)
        self.calls: dict[str, int] = defaultdict(int)
        self.steps: list[tuple[bool, float]] = []  # (reached its grid point, CPU s) per advance
        self.total = 0.0

    def book(self, kind: str, seconds: float) -> None:
        self.seconds[kind] += seconds
        self.calls[kind] += 1

    @contextmanager
    def count(self):
        saved = [(mod, name, getattr(mod, name)) for mod, name in _wrapped(*self.modules)]
        for mod, name, fn in saved:
            setattr(mod, name, self._wrap(name, fn))
        t0 = time.process_time()
        inner0 = sum(self.seconds.values())
        try:
            yield self
        finally:
            for mod, name, fn in saved:
                setattr(mod, name, fn)
            spent = time.process_time() - t0
            self.total += spent
            self.seconds["other"] += spent - (sum(self.seconds.values()) - inner0)

    def _wrap(self, name, fn):
        def timed(*args, **kwargs):
            t = time.process_time()
            out = fn(*args, **kwargs)
            dt = time.process_time() - t
            if name == "advance":
                c0 = args[3] if len(args) > 3 else kwargs["c0"]
                ok = out.result.converged and out.history[-1].c0_per_nm == c0
                self.steps.append((ok, dt))
                self.book("step_ok" if ok else "step_failed", dt)
            elif name == "initial_shape":
                self.book("initial", dt)
            elif name in ("solve_arclength", "_solve_arclength"):
                self.book("arc_ok" if out[0].converged else "arc_failed", dt)
            else:
                self.book("arc_grid", dt)
            return out
        return timed

    def summary(self) -> dict:
        ok = [s for good, s in self.steps if good]
        bad = [s for good, s in self.steps if not good]
        med = float(np.median(ok)) if ok else float("nan")
        out = {"cpu_s": self.total, "converged_step_s": med, "failing_steps": len(bad),
               "failing_step_s": float(np.median(bad)) if bad else float("nan"),
               "failing_step_max_s": max(bad, default=float("nan"))}
        out["failing_ratio"] = out["failing_step_s"] / med
        out["failing_ratio_max"] = out["failing_step_max_s"] / med
        out.update({f"{k}_s": self.seconds.get(k, 0.0) for k in KINDS})
        out.update({f"{k}_calls": self.calls.get(k, 0) for k in KINDS if k != "other"})
        return out


def load_version(path: Path, name: str = "budmap_base"):
    """Another copy of the budmap package (a directory) imported under `name`: its continuation
    and folds modules, for an interleaved comparison in one process."""
    init = Path(path) / "__init__.py"
    if init.exists():
        spec = importlib.util.spec_from_file_location(name, init, submodule_search_locations=[str(path)])
    else:  # budmap is a namespace package (no __init__.py)
        spec = importlib.machinery.ModuleSpec(name, None, is_package=True)
        spec.submodule_search_locations = [str(path)]
    pkg = importlib.util.module_from_spec(spec)
    sys.modules[name] = pkg
    if spec.loader is not None:
        spec.loader.exec_module(pkg)
    return importlib.import_module(f"{name}.continuation"), importlib.import_module(f"{name}.folds")


def run(params: MembraneParams, grid, preset: str, follow_folds: bool, modules=(continuation, folds)) -> dict:
    ledger = Ledger(modules)
    with ledger.count():
        records, found = modules[0].sweep_branches(params, grid, preset, follow_folds=follow_folds)[:2]
    out = ledger.summary()
    out["accepted_points"] = len({r["step"] for r in records if r["converged"]})
    out["shapes"] = sum(r["converged"] for r in records)
    out["folds"] = len(found)
    out["cpu_per_accepted_point_s"] = out["cpu_s"] / max(1, out["accepted_points"])
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--radius-nm", type=float, default=ISSUE_COMBO["radius_nm"])
    ap.add_argument("--tension-pN-per-nm", type=float, default=ISSUE_COMBO["tension_pN_per_nm"])
    ap.add_argument("--pressure-pN-per-nm2", type=float, default=ISSUE_COMBO["pressure_pN_per_nm2"])
    ap.add_argument("--rigidity-ratio", type=float, default=1.0)
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--c0-max", type=float, default=0.07)
    ap.add_argument("--preset", default="balanced")
    ap.add_argument("--repeats", type=int, default=7, help="runs of each sweep; medians are reported")
    ap.add_argument("--out", type=Path, default=None, help="CSV: one row per run")
    ap.add_argument("--compare-with", type=Path, default=None,
                    help="another version's budmap package directory, run interleaved with this one")
    args = ap.parse_args(argv)
    params = MembraneParams(radius_nm=args.radius_nm, tension_pN_per_nm=args.tension_pN_per_nm,
                            pressure_pN_per_nm2=args.pressure_pN_per_nm2, rigidity_ratio=args.rigidity_ratio)
    grid = np.linspace(0.0, args.c0_max, args.steps)
    versions = {"": (continuation, folds)}
    if args.compare_with:
        versions["base "] = load_version(args.compare_with)
    rows = []
    for rep in range(args.repeats):
        for tag, modules in versions.items():
            for ff in (False, True):  # interleaved: a load change hits every sweep alike
                rows.append(dict(sweep=tag + ("folds" if ff else "plain"), run=rep,
                                 **run(params, grid, args.preset, ff, modules)))
    df = pd.DataFrame(rows)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        df.to_csv(args.out, index=False)
    cols = ["cpu_s", "accepted_points", "shapes", "folds", "cpu_per_accepted_point_s", "converged_step_s",
            "failing_steps", "failing_step_s", "failing_ratio", "failing_ratio_max"] + [f"{k}_s" for k in KINDS] + [
        f"{k}_calls" for k in KINDS if k != "other"]
    med = df.groupby("sweep", sort=False)[cols].median().T
    spread = df.groupby("sweep", sort=False)["failing_ratio"].agg(["min", "max"])
    print(f"{params}\n{args.repeats} runs each, medians (CPU seconds, time.process_time):")
    print(med.to_string(float_format=lambda v: f"{v:.4g}"))
    for sweep, (lo, hi) in spread.iterrows():
        print(f"{sweep}: failing-step ratio over runs {lo:.2f} .. {hi:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
