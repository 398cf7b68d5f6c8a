"""The onset question, answered by one `budmap predict` command: how long it takes, and whether it
agrees with the solver's fine-grid onset.

    # "a 200 nm patch at 0.05 pN/nm, no pressure, rigidity ratio 1: where does an omega first appear?"
    OMP_NUM_THREADS=1 PYTHONPATH=workflow/scripts python benchmarks/predict.py \
        --models-dir results/rigidity/models --repeat 3 [--point rigidity_ratio=1]
    # is every converged profile of a dataset (or of shards) plausible by budmap.scan.implausible?
    PYTHONPATH=workflow/scripts python benchmarks/predict.py --check-dataset 'results/*/dataset.parquet'

Runs the command in a fresh interpreter (as a user does), from the models alone and with
--verify, --repeat times each, and prints the median wall and CPU time (user + system of the
child) of each, its omega onsets, and their distance from the solver's fine-grid onset (the
midpoint of its last hill and first omega on a fine grid: --reference-hill / --reference-omega,
by default the issue's 0.024212 and 0.024470 1/nm, both from budmap sweep with 300 points), in
units of the command's c0 grid step. Targets: < 2 s from the models, < 10 s with --verify,
within one grid step.
"""

from __future__ import annotations

import argparse
import glob
import re
import resource
import statistics
import subprocess
import sys
import time

import numpy as np

GRID = "0:0.07:100"


def timed(cmd: list[str]) -> tuple[float, float, str]:
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode:
        raise SystemExit(f"{' '.join(cmd)} failed ({done.returncode}):\n{done.stderr}")
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime), done.stdout


def check_dataset(pattern: str) -> None:
    import pandas as pd
    import pyarrow.parquet as pq

    from budmap.scan import implausible

    paths = sorted(p for p in glob.glob(pattern) if not p.endswith(".folds.parquet"))
    flagged, total = [], 0
    for path in paths:
        frame = pq.read_table(path, columns=["converged", "radius_nm", "r_nm", "z_nm", "c0_per_nm"]).to_pandas()
        frame = frame[frame["converged"]]
        for row in frame.itertuples():
            total += 1
            why = implausible(np.asarray(row.r_nm), np.asarray(row.z_nm), row.radius_nm)
            if why:
                flagged.append((path, row.radius_nm, row.c0_per_nm, why))
    print(f"{len(paths)} file(s), {total} converged profiles, {len(flagged)} flagged implausible")
    for item in flagged[:20]:
        print("  ", item)
    _ = pd


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--models-dir", default=None)
    parser.add_argument("--point", action="append", default=[],
                        help="flag=value for a varied parameter besides tension and radius, e.g. rigidity_ratio=1 or pressure_pN_per_nm2=0")
    parser.add_argument("--grid", default=GRID)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--reference-hill", type=float, default=0.024212)
    parser.add_argument("--reference-omega", type=float, default=0.024470)
    parser.add_argument("--check-dataset", default=None, help="glob of datasets or shards: count implausible converged profiles")
    args = parser.parse_args()
    if args.check_dataset:
        check_dataset(args.check_dataset)
        return
    extra = []
    for item in args.point:
        name, value = item.split("=")
        extra += ["--" + name.replace("_", "-"), value]
    base = [sys.executable, "-m", "budmap.cli", "predict", "--models-dir", args.models_dir, "--radius-nm", "200",
            "--tension-pN-per-nm", "0.05", "--c0-per-nm", args.grid, *extra]
    grid = np.linspace(*map(float, args.grid.split(":")[:2]), int(args.grid.split(":")[2]))
    step = float(np.diff(grid)[0])
    truth = 0.5 * (args.reference_hill + args.reference_omega)
    print(f"reference (solver, fine grid): last hill {args.reference_hill}, first omega {args.reference_omega}; "
          f"onset {truth:.6f} 1/nm; grid {args.grid}, step {step:.3g}")
    # the imports predict cannot avoid (its models are pandas, torch and xgboost, which loads
    # scikit-learn and scipy.stats), timed the same way: on a loaded machine compare against this
    imports = [sys.executable, "-c", "import pandas, torch, xgboost"]
    runs = [timed(imports) for _ in range(args.repeat)]
    print(f"\nimports only (python -c 'import pandas, torch, xgboost'): median wall {statistics.median(r[0] for r in runs):.2f} s, "
          f"CPU {statistics.median(r[1] for r in runs):.2f} s")
    for label, cmd in (("models only", base), ("--verify", [*base, "--verify"])):
        runs = [timed(cmd) for _ in range(args.repeat)]
        wall = statistics.median(r[0] for r in runs)
        cpu = statistics.median(r[1] for r in runs)
        out = runs[-1][2]
        print(f"\n{label}: median wall {wall:.2f} s, CPU {cpu:.2f} s over {args.repeat} run(s)\n  $ {' '.join(cmd[2:])}")
        for line in out.splitlines():
            print("   | " + line)
        for name, value in re.findall(r"^  (\w+)\s+([0-9.]+) 1/nm \(unsure", out, flags=re.M):
            off = float(value) - truth
            print(f"  {name}: onset {value}, {off:+.3g} 1/nm from the reference = {abs(off) / step:.2f} grid steps")
        solved = re.search(r"refined .*?last hill ([0-9.]+), first omega ([0-9.]+)", out)
        if solved:
            hill, omega = map(float, solved.groups())
            inside = hill <= args.reference_omega and omega >= args.reference_hill
            print(f"  solver refined bracket [{hill}, {omega}] {'overlaps' if inside else 'MISSES'} the reference bracket")


if __name__ == "__main__":
    main()
