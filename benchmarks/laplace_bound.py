"""How far past the Laplace bound bending holds a patch: the largest pressure at which the solver
finds a shape at c0 = 0, by bisection, over the tension group, at several radii.

    OMP_NUM_THREADS=1 PYTHONPATH=workflow/scripts python benchmarks/laplace_bound.py --jobs 2 \
        --out benchmarks/out/laplace_bound.csv

--rigidity-ratios and --gaussian-steps repeat it for a patch stiffer or softer than the membrane,
or with a Gaussian-modulus step. A patch of area 4 pi r^2 holds at most 2 tension / r on tension
alone (budmap.params), i.e.
P = 2 L in the groups (budmap.groups: P = pressure r^3 / kappa, L = tension r^2 / kappa). Bending
adds about kappa / r^3, a constant in P; under tension the branch from the flat membrane ends
before the bound. For each (L, r) the benchmark bisects P on whether a sweep over c0 = {0} has a
shape there (the workflow's start: budmap.steps.initial_shape, pressure ramped from 0), in
[2 L, 2 L + 2] when 2 L holds and [0, 2 L] when it does not, to `--tolerance` in P, and prints
P_max - 2 L, the slack. For the rigidity ratio 1 without a Gaussian-modulus step it fits
P_max = 2 L + a - b L^c to the largest P_max over the radii and prints (a, b, c) and the fit's
largest error: budmap.groups.BOUND_FIT (docs/groups.md).
"""

from __future__ import annotations

import argparse
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.optimize import least_squares
from threadpoolctl import threadpool_limits

from budmap.groups import physical_from_groups
from budmap.params import MembraneParams

TENSION_GROUPS = (0.006, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0, 30.0, 100.0)
RADII_NM = (25.0, 100.0, 400.0)


def has_start(tension_group: float, pressure_group: float, radius_nm: float, preset: str = "balanced",
              others: dict | None = None) -> bool:
    """Whether the solver finds a shape at c0 = 0 for these groups at this radius (others: the
    rigidity ratio and Gaussian-modulus step, default 1 and 0)."""
    from budmap.continuation import sweep

    values = physical_from_groups({"tension_group": tension_group, "pressure_group": pressure_group, **(others or {})},
                                  radius_nm)
    with threadpool_limits(limits=1):
        rows = sweep(MembraneParams(**values), np.array([0.0]), preset)
    return any(r["converged"] for r in rows)


def bisect_bound(args) -> dict:
    tension_group, radius_nm, tolerance, preset, others = args
    t0 = time.process_time()
    low, high = 2.0 * tension_group, 2.0 * tension_group + 2.0
    held_low = has_start(tension_group, low, radius_nm, preset, others)
    if not held_low:  # the bound itself not reached: bisect below it instead
        low, high = 0.0, low
    solves = 1
    while high - low > tolerance:
        mid = 0.5 * (low + high)
        if has_start(tension_group, mid, radius_nm, preset, others):
            low = mid
        else:
            high = mid
        solves += 1
    return {"tension_group": tension_group, "radius_nm": radius_nm, **others, "pressure_group_max": low,
            "slack": low - 2.0 * tension_group, "fraction_max": low / (2.0 * tension_group),
            "held_at_bound": held_low, "solves": solves, "cpu_s": round(time.process_time() - t0, 2)}


def fit_bound(table: pd.DataFrame) -> tuple[np.ndarray, float] | None:
    """(a, b, c) of P_max = 2 L + a - b L^c, least squares on the largest P_max over the radii of
    the rigidity ratio 1 without a Gaussian-modulus step, and the fit's largest error in P."""
    plain = table[(table["rigidity_ratio"] == 1.0) & (table["gaussian_modulus_step"] == 0.0)]
    if plain["tension_group"].nunique() < 4:
        return None
    worst = plain.groupby("tension_group")["slack"].max()
    L, slack = worst.index.to_numpy(dtype=float), worst.to_numpy()
    fit = least_squares(lambda q: q[0] - q[1] * L ** q[2] - slack, x0=[0.25, 0.35, 0.35])
    return fit.x, float(np.max(np.abs(fit.fun)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tension-groups", type=float, nargs="+", default=list(TENSION_GROUPS))
    ap.add_argument("--radii-nm", type=float, nargs="+", default=list(RADII_NM))
    ap.add_argument("--rigidity-ratios", type=float, nargs="+", default=[1.0])
    ap.add_argument("--gaussian-steps", type=float, nargs="+", default=[0.0])
    ap.add_argument("--tolerance", type=float, default=0.002, help="bisection tolerance in P (default 0.002)")
    ap.add_argument("--preset", default="balanced")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    tasks = [(L, r, args.tolerance, args.preset, {"rigidity_ratio": d, "gaussian_modulus_step": k})
             for d in args.rigidity_ratios for k in args.gaussian_steps for r in args.radii_nm for L in args.tension_groups]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        table = pd.DataFrame(list(pool.map(bisect_bound, tasks)))
    print(f"{len(table)} bisections, {int(table['solves'].sum())} sweeps, {time.perf_counter() - t0:.0f} s wall")
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        table.to_csv(args.out, index=False)
    with pd.option_context("display.width", 200):
        print(table.pivot_table(index="tension_group", columns=["rigidity_ratio", "gaussian_modulus_step", "radius_nm"],
                                values="slack").round(4).to_string())
        print(f"largest slack P_max - 2 L: {table['slack'].max():.4f}; smallest: {table['slack'].min():.4f}")
    fitted = fit_bound(table)
    if fitted is not None:
        (a, b, c), error = fitted
        print(f"P_max = 2 L + a - b L^c: a = {a:.4f}, b = {b:.4f}, c = {c:.4f}; largest error {error:.4f} in P "
              "(budmap.groups.BOUND_FIT)")


if __name__ == "__main__":
    main()
