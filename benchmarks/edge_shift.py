"""How the patch edge moves the omega onset and the end of the open shapes off the collapse: one
group point solved at small and large radii, the shift in c0 r against the edge's width over the
bending length u = R0^2 / (2 g r) / sqrt(kappa / tension) (budmap.groups.edge_over_bending_length).

    OMP_NUM_THREADS=1 PYTHONPATH=workflow/scripts python benchmarks/edge_shift.py --jobs 2

Per group point (L, P / 2L, rigidity ratio; POINTS) and radius (15, 25 and 250 nm): a sweep over 400
points in c0 r (balanced, fold passing, fates past the snap-through not resolved, as predict
--verify), the onset's and the end's brackets each refined 40 times finer. The slope is
(c0 r at r / c0 r at 250 nm - 1) / u, per boundary: a constant slope is a first-order shift
c0 r (1 + slope u), which budmap.groups.EDGE_SHIFT states (docs/boundary.md). Prints one row per
group point and radius, and the slopes' median and spread.
"""

from __future__ import annotations

import argparse
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "workflow" / "scripts"))
sys.path.insert(0, str(ROOT / "benchmarks"))

from boundary import solve_case  # noqa: E402

from budmap import groups  # noqa: E402

POINTS = [(L, f, d) for L in (1.0, 3.0, 10.0, 30.0, 100.0)
          for f, d in ((0.0, 1.0), (0.2, 1.0), (0.4, 1.0), (0.6, 1.0), (0.0, 0.25), (0.0, 0.5), (0.0, 0.75),
                       (0.0, 1.25))]
"""Group points (L, P / 2L, rigidity ratio): both scenes' kinds over their ranges."""
RADII = (15.0, 25.0, 250.0)
"""The last is the reference: its edge moves the onset by under 0.2% (u <= 1.6e-3 at L = 100),
and its fates are resolved more often than at 1,000 nm (docs/groups.md)."""


def case(L: float, f: float, d: float, radius: float) -> dict:
    tension = L * 320.0 / radius**2
    return {"radius_nm": radius, "tension_pN_per_nm": tension, "pressure_pN_per_nm2": f * 2.0 * tension / radius,
            "rigidity_ratio": d, "kappa_pN_nm": 320.0, "edge_steepness": 20.0, "gaussian_modulus_step": 0.0}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    jobs = [(L, f, d, r) for L, f, d in POINTS for r in RADII]
    tops = [2.8 * np.sqrt(L / d**1.5) + 3.0 for L, f, d, r in jobs]
    with ProcessPoolExecutor(args.jobs) as pool:
        solved = list(pool.map(solve_case, [(case(*j), t, "balanced") for j, t in zip(jobs, tops)]))
    rows = []
    for (L, f, d, r), got in zip(jobs, solved):
        u = float(groups.edge_over_bending_length(20.0, r, L * 320.0 / r**2))
        rows.append({"L": L, "P/2L": f, "delta": d, "radius_nm": r, "u": u, "onset": got["onset"], "end": got["end"],
                     "end_outcome": got["end_outcome"]})
    t = pd.DataFrame(rows)
    for what in ("onset", "end"):
        ref = t[t["radius_nm"] == RADII[-1]].set_index(["L", "P/2L", "delta"])[what]
        t[f"{what}_slope"] = [(row[what] / ref.loc[(row["L"], row["P/2L"], row["delta"])] - 1.0) / row["u"]
                              if row["radius_nm"] != RADII[-1] else np.nan for _, row in t.iterrows()]
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        t.to_csv(args.out, index=False)
    with pd.option_context("display.width", 200, "display.max_rows", 200):
        print(t.round(4).to_string(index=False))
    for what in ("onset", "end"):
        rows = t[np.isfinite(t[f"{what}_slope"])]
        s = rows[f"{what}_slope"]
        print(f"{what} slope: median {s.median():.3f}, 10th-90th percentile {s.quantile(0.1):.3f} .. {s.quantile(0.9):.3f} "
              f"over {len(s)} (group point, radius) pairs")
        fit_slope(rows, what)


def fit_slope(rows: pd.DataFrame, what: str) -> None:
    """slope = s0 + s1 log10 L + s2 P / 2L + s3 (1 - delta), least squares: budmap.groups.EDGE_SHIFT's
    form; with the residual's standard deviation and the shift's error at the largest u."""
    design = np.column_stack([np.ones(len(rows)), np.log10(rows["L"]), rows["P/2L"], 1.0 - rows["delta"]])
    coef, *_ = np.linalg.lstsq(design, rows[f"{what}_slope"].to_numpy(), rcond=None)
    residual = rows[f"{what}_slope"].to_numpy() - design @ coef
    shift = np.abs(residual * rows["u"].to_numpy()) * 100
    print(f"  fit s0 + s1 log10 L + s2 P/2L + s3 (1 - delta): {np.round(coef, 4).tolist()}, residual sd "
          f"{residual.std(ddof=len(coef)):.4f}; the shift's error: median {np.median(shift):.3f}%, largest {shift.max():.3f}%")



if __name__ == "__main__":
    main()
