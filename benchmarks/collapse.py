"""The scale symmetry, tested: one point of the dimensionless groups (budmap.groups) solved at
several radii, compared shape by shape, label by label and outcome by outcome.

    OMP_NUM_THREADS=1 PYTHONPATH=workflow/scripts python benchmarks/collapse.py --jobs 2 \
        --out benchmarks/out/collapse.csv

With kappa fixed, a shape at radius r depends on tension, pressure and c0 only through
L = tension r^2 / kappa, P = pressure r^3 / kappa and c0 r (with the rigidity ratio); the patch
edge, whose width is fixed in area, is the one term that breaks it (its width over r falls as
1 / r^2). Each group point is swept over the same grid of c0 r at every radius (c0 = (c0 r) / r)
with the workflow's solver settings (preset balanced, fold passing). Per group point and radius,
against the reference radius: the largest |z/r| and |r/r| difference of the 50-point profiles
over the grid points where both have a shape, the grid points whose label or outcome differ,
and the omega onset (c0 r of the first omega). One CSV row per (group point, radius).
"""

from __future__ import annotations

import argparse
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pandas as pd
from threadpoolctl import threadpool_limits

from budmap.groups import edge_group, physical_from_groups
from budmap.params import MembraneParams

RADII_NM = (25.0, 50.0, 100.0, 250.0, 500.0, 1000.0)
REFERENCE_RADIUS_NM = 250.0

GROUP_POINTS = (
    # (tension_group L, pressure_group P, rigidity_ratio): both scenes' kinds, hills and omegas,
    # narrow omega windows near the snap-through, the Laplace bound's neighbourhood (P / 2L)
    {"tension_group": 0.05, "pressure_group": 0.0, "rigidity_ratio": 1.0},
    {"tension_group": 0.78, "pressure_group": 0.0, "rigidity_ratio": 1.0},
    {"tension_group": 3.0, "pressure_group": 0.0, "rigidity_ratio": 1.0},
    {"tension_group": 10.0, "pressure_group": 0.0, "rigidity_ratio": 1.0},
    {"tension_group": 30.0, "pressure_group": 0.0, "rigidity_ratio": 1.0},
    {"tension_group": 1.0, "pressure_group": 0.2, "rigidity_ratio": 1.0},
    {"tension_group": 3.0, "pressure_group": 0.5, "rigidity_ratio": 1.0},
    {"tension_group": 3.0, "pressure_group": 4.5, "rigidity_ratio": 1.0},
    {"tension_group": 10.0, "pressure_group": 15.0, "rigidity_ratio": 1.0},
    {"tension_group": 0.3, "pressure_group": 0.5, "rigidity_ratio": 1.0},
    {"tension_group": 1.0, "pressure_group": 0.0, "rigidity_ratio": 0.25},
    {"tension_group": 1.0, "pressure_group": 0.0, "rigidity_ratio": 0.5},
    {"tension_group": 5.0, "pressure_group": 0.0, "rigidity_ratio": 1.25},
    {"tension_group": 0.1, "pressure_group": 0.0, "rigidity_ratio": 0.125},
    {"tension_group": 20.0, "pressure_group": 0.0, "rigidity_ratio": 0.5},
)


def solve_group_point(groups: dict, radius_nm: float, c0r_grid: np.ndarray, preset: str = "balanced") -> pd.DataFrame:
    """The primary rows of one sweep of a group point at radius r over c0 r grid (columns step,
    c0r, converged, label, outcome, r_over_radius, z_over_radius: the profiles over r)."""
    from budmap.continuation import sweep

    values = physical_from_groups(groups, radius_nm)
    values.pop("c0_per_nm", None)
    params = MembraneParams(**values)
    with threadpool_limits(limits=1):
        records = sweep(params, np.asarray(c0r_grid, dtype=float) / radius_nm, preset)
    rows = pd.DataFrame([r for r in records if r["primary"]]).sort_values("step").reset_index(drop=True)
    scale = 1.0 / radius_nm
    return pd.DataFrame({
        "step": rows["step"], "c0r": np.asarray(c0r_grid)[rows["step"]], "converged": rows["converged"].astype(bool),
        "label": rows["label"], "outcome": rows["outcome"],
        "r_over_radius": [np.asarray(v) * scale if v is not None else None for v in rows["r_nm"]],
        "z_over_radius": [np.asarray(v) * scale if v is not None else None for v in rows["z_nm"]],
    })


def compare(reference: pd.DataFrame, other: pd.DataFrame) -> dict:
    """Differences of one radius's rows from the reference radius's, grid point by grid point."""
    both = reference["converged"].to_numpy() & other["converged"].to_numpy()
    dz = [float(np.max(np.abs(a - b))) for a, b, ok in
          zip(reference["z_over_radius"], other["z_over_radius"], both) if ok]
    dr = [float(np.max(np.abs(a - b))) for a, b, ok in
          zip(reference["r_over_radius"], other["r_over_radius"], both) if ok]
    label_ref = reference["label"].where(reference["converged"], None).to_numpy(dtype=object)
    label_oth = other["label"].where(other["converged"], None).to_numpy(dtype=object)
    return {
        "shapes_compared": int(both.sum()),
        "max_dz_over_radius": max(dz) if dz else np.nan,
        "median_dz_over_radius": float(np.median(dz)) if dz else np.nan,
        "max_dr_over_radius": max(dr) if dr else np.nan,
        "labels_differ": int(np.sum(both & (label_ref != label_oth))),
        "shape_found_differs": int(np.sum(reference["converged"].to_numpy() != other["converged"].to_numpy())),
        "outcomes_differ": int(np.sum(reference["outcome"].to_numpy() != other["outcome"].to_numpy())),
        "outcome_changes": "; ".join(
            f"{c:.3g}: {a}->{b}" for c, a, b in zip(reference["c0r"], reference["outcome"], other["outcome"]) if a != b),
    }


def omega_onset_c0r(rows: pd.DataFrame) -> float:
    """c0 r of the first omega (NaN: none on the grid)."""
    omega = rows["converged"] & (rows["label"] == "omega")
    return float(rows.loc[omega, "c0r"].iloc[0]) if omega.any() else np.nan


def _job(args):
    index, groups, radius, grid, preset = args
    t0 = time.process_time()
    rows = solve_group_point(groups, radius, grid, preset)
    return index, radius, rows, time.process_time() - t0


def run(points, radii, reference_radius: float, grid: np.ndarray, preset: str, jobs: int) -> pd.DataFrame:
    radii = sorted(set(radii) | {reference_radius})
    tasks = [(i, g, r, grid, preset) for i, g in enumerate(points) for r in radii]
    solved, cpu = {}, {}
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        for index, radius, rows, seconds in pool.map(_job, tasks):
            solved[index, radius], cpu[index, radius] = rows, seconds
    out = []
    for i, g in enumerate(points):
        ref = solved[i, reference_radius]
        for r in radii:
            rows = solved[i, r]
            out.append({"point": i, **g, "laplace_fraction": g["pressure_group"] / (2 * g["tension_group"]),
                        "radius_nm": r, "edge_group": float(edge_group(20.0, r)), "cpu_s": round(cpu[i, r], 2),
                        "converged": int(rows["converged"].sum()), "omega": int((rows["label"] == "omega").sum()),
                        "omega_onset_c0r": omega_onset_c0r(rows),
                        **({} if r == reference_radius else compare(ref, rows))})
    return pd.DataFrame(out)


def summary(table: pd.DataFrame) -> pd.DataFrame:
    """Per group point: the largest differences over every radius, and the onsets by radius."""
    others = table[table["max_dz_over_radius"].notna() | table["shapes_compared"].notna()]
    g = others.groupby("point")
    out = table.groupby("point")[["tension_group", "pressure_group", "rigidity_ratio"]].first()
    out["max_dz_over_radius"] = g["max_dz_over_radius"].max()
    out["median_dz_over_radius"] = g["median_dz_over_radius"].median()
    out["labels_differ"] = g["labels_differ"].sum()
    out["outcomes_differ"] = g["outcomes_differ"].sum()
    out["onsets_c0r"] = table.groupby("point").apply(
        lambda t: " ".join(f"{o:.3g}" if np.isfinite(o) else "-" for o in t["omega_onset_c0r"]), include_groups=False)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--radii-nm", type=float, nargs="+", default=list(RADII_NM))
    ap.add_argument("--reference-radius-nm", type=float, default=REFERENCE_RADIUS_NM)
    ap.add_argument("--c0r-max", type=float, default=6.0, help="the c0 r grid's end (default 6)")
    ap.add_argument("--steps", type=int, default=61, help="points of the c0 r grid, from 0 (default 61)")
    ap.add_argument("--points", type=int, nargs="+", help="indices into GROUP_POINTS (default: all)")
    ap.add_argument("--preset", default="balanced")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--out", type=Path)
    ap.add_argument("--table", type=Path, help="summarise an earlier --out table instead of solving")
    args = ap.parse_args()
    if args.table:
        table = pd.read_csv(args.table)
    else:
        points = [GROUP_POINTS[i] for i in (args.points or range(len(GROUP_POINTS)))]
        grid = np.linspace(0.0, args.c0r_max, args.steps)
        t0 = time.perf_counter()
        table = run(points, args.radii_nm, args.reference_radius_nm, grid, args.preset, args.jobs)
        print(f"{len(table)} sweeps in {time.perf_counter() - t0:.0f} s wall")
        if args.out:
            args.out.parent.mkdir(parents=True, exist_ok=True)
            table.to_csv(args.out, index=False)
    with pd.option_context("display.width", 200, "display.max_columns", 20):
        print(summary(table).to_string())
        changed = table[table["outcomes_differ"].fillna(0) > 0]
        if len(changed):
            print("\noutcome changes against the reference radius (c0 r: reference -> this radius):")
            for _, row in changed.iterrows():
                print(f"  point {row['point']} r = {row['radius_nm']:g} nm: {row['outcome_changes']}")


if __name__ == "__main__":
    main()
