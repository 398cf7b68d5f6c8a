"""`budmap infer` on synthetic observations from the solver at parameters the models never saw.

For each scene: combinations of the dataset's test split, grid points chosen (seeded) across hills
and omegas, small and large patches, and omegas on fold branches (branch_id 2) where the dataset
has them. Each truth is re-solved with --truth-preset (default accurate, not the search's own
preset: budmap.folds.trace_branches on the scene's c0 grid; the shape at the row's step and
branch), observed in each of --kinds (observe: a micrograph's cropped, noisy, unordered trace; a
polyline of 30-60 clicked points interpolated to 120; the full domain; the clicked points
alone), and inferred with budmap.inverse.infer
(models loaded per profile, as the CLI does). Each row holds the truth and the truth's own chi2
against its observation; the summary gives, per kind, the truth inside every interval among the
cases whose truth is itself consistent, the false "nothing reproduces", and, where nothing fits at
--sigma-nm, whether the set `budmap infer` then reports (a second search at the noise the data
need, the Birge ratio x sigma) contains the truth, and whether the intervals reported either
way hold it. Files written before a kind was added resume: only the missing kinds run
(--kinds). --search-seeds, --walk-solves, --refine-evals
and --samples override the search's Budget.

    OMP_NUM_THREADS=1 PYTHONPATH=workflow/scripts python benchmarks/inverse.py \
        --results benchmarks/out/inverse_models --cases 12 --out benchmarks/out/inverse.csv

--results holds {scene}/dataset.parquet (with a split column) and {scene}/models/ (a default run's
results/, or benchmarks/inverse_models.py's output). Prints, and writes beside --out as .md: the
share of cases whose truth lies inside every reported interval, the largest rms / sigma, the
median seconds per profile with the machine's load average, and per scene and label the median
interval width per parameter as a fraction of its range.

--cli runs `budmap infer` itself per case (a fresh process: imports, both searches, fit.json), so
the seconds are the whole command's; --handmade runs it instead on traces no solver made
(HANDMADE: a sphere on a neck, a cone, a flattened dome, a U on a raised, rising baseline, ...),
against each scene's models:

    OMP_NUM_THREADS=1 PYTHONPATH=workflow/scripts python benchmarks/inverse.py --results results \
        --handmade --out benchmarks/out/inverse_handmade.csv
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np
import pandas as pd

from budmap.contour import Contour
from budmap.folds import trace_branches
from budmap.inverse import Budget, contour_nm, infer, search_space
from budmap.observation import synthetic_profile
from budmap.params import MembraneParams
from budmap.presets import get_preset

PHYSICAL = ("radius_nm", "tension_pN_per_nm", "pressure_pN_per_nm2", "rigidity_ratio", "kappa_pN_nm",
            "edge_steepness", "gaussian_modulus_step")
MIN_HEIGHT_NM = 10.0  # a hill lower than this is flat at 1 nm noise: no shape to fit


def pick_cases(frame: pd.DataFrame, n: int, rng: np.random.Generator, first_step: bool = False) -> pd.DataFrame:
    """Test-split rows: up to n, spread over (label, small/large patch), fold-branch omegas first."""
    rows = frame[(frame["split"] == "test") & frame["converged"].astype(bool)].copy()
    height = rows["z_nm"].map(lambda z: float(z[0]))  # the pole's height over the flat membrane
    rows = rows[(rows["label"] == "omega") | (height >= MIN_HEIGHT_NM)]
    mid = rows["radius_nm"].median()
    rows["size"] = np.where(rows["radius_nm"] <= mid, "small", "large")
    picked = []
    fold = rows[(rows["branch_id"] == 2) & (rows["label"] == "omega")]
    if len(fold):
        picked.append(fold.sample(min(2, len(fold)), random_state=rng.integers(1 << 31)))
    groups = [g for _, g in rows.groupby(["label", "size"])]
    per = int(np.ceil((n - sum(len(p) for p in picked)) / max(1, len(groups))))
    for g in groups:
        if not first_step:  # (first_step: the selection of the first run, the lowest grid point of each)
            g = g.sample(frac=1.0, random_state=rng.integers(1 << 31))
        g = g.drop_duplicates("combo_id")  # one grid point per combination in each group
        picked.append(g.sample(min(per, len(g)), random_state=rng.integers(1 << 31)))
    out = pd.concat(picked).drop_duplicates(["combo_id", "step", "branch_id"]).head(n)
    return out.reset_index(drop=True)


def truth_contour(row, scene_grid: np.ndarray, preset: str):
    params = MembraneParams(**{k: float(row[k]) for k in PHYSICAL})
    c0 = float(row["c0_per_nm"])
    top = min(scene_grid[-1], max(1.5 * c0, c0 + 0.25 * (scene_grid[-1] - scene_grid[0])))
    grid = scene_grid[scene_grid <= top + 1e-12]
    traced = trace_branches(params, grid, preset)
    for rec, res in zip(traced.records, traced.results):
        if res is not None and rec["step"] == int(row["step"]) and rec["branch_id"] == int(row["branch_id"]):
            p = params.with_c0(rec["c0_per_nm"])
            r, z, _ = contour_nm(p, res, get_preset(preset))
            return p, r, z, rec["label"]
    return None


KINDS = ("micrograph", "polyline", "full", "clicks")


def observe(r: np.ndarray, z: np.ndarray, kind: str, sigma_nm: float, rng: np.random.Generator) -> pd.DataFrame:
    """The observation of a truth contour as `kind`:

    - micrograph: the visibly deformed part (z above 10% of the bud height plus a skirt of a
      quarter of that arc length), 120 points, N(0, sigma^2) on r and z, in random order;
    - polyline: the same part clicked at 30-60 points along it and interpolated linearly to 120
      (chord errors on a curved bud), then the same noise and shuffle;
    - full: the whole domain, 100-150 points in order, with the noise (the earlier benchmark's
      cases);
    - clicks: the polyline's clicked points themselves (30-60 on the contour, equally spaced in
      arc length), with the noise and the shuffle: what a user who gives infer the clicks rather
      than the interpolated line hands it."""
    if kind == "full":
        return synthetic_profile(r, z, sigma_nm, int(rng.integers(100, 151)), rng, crop_fraction=0.0, skirt_fraction=0.0)
    if kind == "micrograph":
        obs = synthetic_profile(r, z, sigma_nm, 120, rng)
    elif kind == "clicks":
        obs = synthetic_profile(r, z, sigma_nm, int(rng.integers(30, 61)), rng)
    elif kind == "polyline":
        clicks = synthetic_profile(r, z, 0.0, int(rng.integers(30, 61)), rng)  # exact points on the contour
        s = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(clicks["r_nm"]), np.diff(clicks["z_nm"])))])
        si = np.linspace(0.0, s[-1], 120)
        ri, zi = np.interp(si, s, clicks["r_nm"]), np.interp(si, s, clicks["z_nm"])
        obs = pd.DataFrame({"r_nm": np.abs(ri + rng.normal(0.0, sigma_nm, 120)), "z_nm": zi + rng.normal(0.0, sigma_nm, 120)})
    else:
        raise ValueError(f"kind {kind!r} not in {KINDS}")
    return obs.sample(frac=1.0, random_state=int(rng.integers(1 << 31))).reset_index(drop=True)


def truth_chi2(r: np.ndarray, z: np.ndarray, obs: pd.DataFrame, sigma_nm: float) -> float:
    """The truth's own misfit: sum of squared distances of the observed points to its contour / sigma^2."""
    near = Contour(r, z).nearest(obs["r_nm"].to_numpy(), obs["z_nm"].to_numpy())
    return float(np.sum(near.distance_nm**2) / sigma_nm**2)


EXAMPLE = dict(radius_nm=45.0, tension_pN_per_nm=0.02, c0_per_nm=0.0175)
"""The shipped example: an omega past two folds (branch 2), where a U coexists at the same parameters."""


def write_example(path: Path, sigma_nm: float, seed: int) -> None:
    """resources/inverse_example_profile.csv (+ _truth.json): a solver shape with noise, saying so."""
    params = MembraneParams(radius_nm=EXAMPLE["radius_nm"], tension_pN_per_nm=EXAMPLE["tension_pN_per_nm"])
    c0 = EXAMPLE["c0_per_nm"]
    grid = np.union1d(np.linspace(0.0, 0.07, 100)[:40], [c0])
    traced = trace_branches(params, grid, "balanced")
    step = int(np.searchsorted(grid, c0))
    rec, res = next((r, s) for r, s in zip(traced.records, traced.results)
                    if s is not None and r["step"] == step and r["branch_id"] == 2)
    p = params.with_c0(c0)
    r, z, _ = contour_nm(p, res, get_preset("balanced"))
    obs = synthetic_profile(r, z, sigma_nm, 120, np.random.default_rng(seed))
    header = (f"# Synthetic profile made by budmap (benchmarks/inverse.py --example), not a measurement: the solver's\n"
              f"# {rec['label']} on branch {rec['branch_id']} (past two folds; a U coexists) at radius_nm = {p.radius_nm:g}, "
              f"tension_pN_per_nm = {p.tension_pN_per_nm:g},\n"
              f"# pressure_pN_per_nm2 = 0, c0_per_nm = {c0:g} (preset balanced), cropped to z > 10% of the bud height plus a\n"
              f"# skirt, 120 points, noise N(0, {sigma_nm:g} nm^2) on r and z (seed {seed}). Truth: {path.stem}_truth.json.\n")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(header + obs.to_csv(index=False, float_format="%.4f"))
    truth = {n: p.as_dict()[n] for n in ("c0_per_nm", "tension_pN_per_nm", "radius_nm", "pressure_pN_per_nm2")}
    path.with_name(path.stem + "_truth.json").write_text(json.dumps(truth, indent=2) + "\n")
    print(f"wrote {path} and its truth")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--results", type=Path, help="{scene}/dataset.parquet and {scene}/models/")
    ap.add_argument("--example", type=Path, default=None, help="only write the example profile here and stop")
    ap.add_argument("--first-step", action="store_true", help="pick cases as the first run did (lowest grid point per combination)")
    ap.add_argument("--walk-solves", type=int, default=None, help="override Budget.walk_solves (exploration)")
    ap.add_argument("--refine-evals", type=int, default=None, help="override Budget.refine_evals (least squares)")
    ap.add_argument("--search-seeds", type=int, default=None, help="override Budget.seeds (traces from proposals)")
    ap.add_argument("--samples", type=int, default=None, help="override Budget.samples (inside the linearised set)")
    ap.add_argument("--only", nargs="*", default=None, help="only these cases, as scene:combo_id:step:branch_id")
    ap.add_argument("--table", type=Path, nargs="*", default=None, help="only summarise these earlier --out tables")
    ap.add_argument("--scenes", nargs="*", default=["pressure", "rigidity"])
    ap.add_argument("--cases", type=int, default=12, help="cases per scene")
    ap.add_argument("--sigma-nm", type=float, default=1.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--preset", default="balanced", help="the search's solver preset")
    ap.add_argument("--truth-preset", default="accurate",
                    help="the preset the truth shapes are made with (not the search's: default accurate)")
    ap.add_argument("--kinds", nargs="*", default=list(KINDS), choices=KINDS, help="kinds of observation per case")
    ap.add_argument("--out", type=Path, default=Path("benchmarks/out/inverse.csv"))
    ap.add_argument("--cli", action="store_true",
                    help="run the command itself per case, in a fresh process: its wall time is the whole command's")
    ap.add_argument("--handmade", action="store_true",
                    help="only the hand-made traces (HANDMADE), through the command, against each of --scenes' models")
    ap.add_argument("--handmade-sigma", default=None, help="--sigma-nm for the hand-made traces (default: each one's jitter)")
    args = ap.parse_args(argv)
    if args.example is not None:
        write_example(args.example, args.sigma_nm, args.seed)
        return 0
    if args.table:
        table = pd.concat([pd.read_csv(p) for p in args.table], ignore_index=True)
        print(summary(table, args.sigma_nm) + "\n\n" + by_kind(table, args.sigma_nm))
        return 0
    if args.results is None:
        ap.error("--results is required (or --example, --table)")
    if args.handmade:
        run_handmade(args.results, args.scenes, args.out, args.seed, args.handmade_sigma)
        return 0
    results = []
    if args.out.exists():
        results = pd.read_csv(args.out).to_dict("records")  # resume: cases already done are kept
    done = {(r["scene"], r["combo_id"], r["step"], r["branch_id"], r.get("kind", "full")) for r in results}
    for scene in args.scenes:
        models = args.results / scene / "models"
        frame = pd.read_parquet(args.results / scene / "dataset.parquet")
        space, _ = search_space(models)
        cases = pick_cases(frame, args.cases, np.random.default_rng(args.seed), args.first_step)  # per scene: resumable
        for _, row in cases.iterrows():
            key = (scene, int(row["combo_id"]), int(row["step"]), int(row["branch_id"]))
            if args.only and ":".join(map(str, key)) not in args.only:
                continue
            if all((*key, kind) in done for kind in args.kinds):
                continue
            truth = truth_contour(row, space.c0_grid, args.truth_preset)
            if truth is None:
                print(f"{key}: the shape was not found again by the {args.truth_preset} trace; skipped")
                continue
            params, r, z, label = truth
            for kind in args.kinds:
                if (*key, kind) in done:
                    continue
                case_rng = np.random.default_rng([args.seed, *key[1:], KINDS.index(kind)])
                obs = observe(r, z, kind, args.sigma_nm, case_rng)
                results.append(_infer_case(models, obs, args, space, scene, key, kind, label, params,
                                           truth_chi2(r, z, obs, args.sigma_nm)))
                args.out.parent.mkdir(parents=True, exist_ok=True)
                pd.DataFrame(results).to_csv(args.out, index=False)
    table = pd.DataFrame(results)
    text = summary(table, args.sigma_nm) + "\n\n" + by_kind(table, args.sigma_nm)
    print(text)
    args.out.with_suffix(".md").write_text(text + "\n")
    return 0


def _infer_case(models, obs, args, space, scene, key, kind, label, params, chi2_truth) -> dict:
    """One inference of one observation as `budmap infer` answers it (both searches where nothing
    fits at --sigma-nm: budmap.inverse.infer), scored against its truth: a CSV row. With --cli the
    command itself runs, in a fresh process, and its wall time is the whole command's."""
    load0 = os.getloadavg()[0]
    overrides = {k: v for k, v in (("walk_solves", args.walk_solves), ("refine_evals", args.refine_evals),
                                   ("seeds", args.search_seeds), ("samples", args.samples)) if v is not None}
    if args.cli:
        if overrides:
            raise SystemExit("--cli runs the command's own budget: drop the budget overrides")
        fit, seconds, cpu = run_cli(models, obs, args.sigma_nm, args.seed)
    else:
        t0, c0 = time.perf_counter(), time.process_time()
        fit = infer(models, obs, args.sigma_nm, seed=args.seed, budget=Budget(**overrides)).to_json()
        seconds, cpu = time.perf_counter() - t0, time.process_time() - c0
    true = {n: params.as_dict()[n] for n in space.names}
    first = fit["searches"][0]

    def inside_of(answer):
        return {n: bool(answer["intervals"] and answer["intervals"][n][0] <= true[n] <= answer["intervals"][n][1])
                for n in space.names}

    # the first search's own answer at --sigma-nm, and, where nothing fitted there, the second's
    # at the noise the data need (the Birge ratio x sigma), which `budmap infer` reports
    at_given = first["n_consistent"] > 0
    inside = inside_of(fit) if at_given else {n: False for n in space.names}
    needed = {"needed_sigma_nm": np.nan, "needed_consistent": None, "needed_all_inside": None}
    if len(fit["searches"]) > 1:
        needed = {"needed_sigma_nm": fit["sigma_nm"], "needed_consistent": fit["consistent"],
                  "needed_all_inside": all(inside_of(fit).values())}
    rec = {"scene": scene, "combo_id": key[1], "step": key[2], "branch_id": key[3], "kind": kind, "label": label,
           "truth_chi2": chi2_truth,
           "n_points": len(obs), "consistent": at_given, "found_label": fit.get("label"),
           "found_branch": fit.get("branch"), "rms_nm": fit["rms_nm"],
           "chi2": first["best_chi2"], "chi2_threshold": fit["chi2_threshold"], "n_consistent": first["n_consistent"],
           "all_inside": all(inside.values()), "seconds": seconds, "cpu_seconds": cpu, "load_avg_1min": load0,
           "n_traces": sum(s["n_traces"] for s in fit["searches"]), "n_solved": sum(s["n_solved"] for s in fit["searches"]),
           "n_solves": sum(s["n_solves"] for s in fit["searches"]),
           "n_failed_solves": sum(s["n_failed_solves"] for s in fit["searches"]),
           "may_extend": ",".join(fit.get("may_extend") or []), **needed}
    for n in space.names:
        rec[f"true_{n}"] = true[n]
        rec[f"inside_{n}"] = inside[n]
        rec[f"width_{n}"] = fit["range_fraction"][n] if at_given and fit["range_fraction"] else np.nan
    print(json.dumps({k: rec[k] for k in ("scene", "combo_id", "step", "branch_id", "kind", "label", "consistent",
                                           "truth_chi2", "chi2_threshold", "found_label", "rms_nm", "all_inside",
                                           "seconds", "cpu_seconds")}, default=str), flush=True)
    return rec


def run_cli(models: Path, obs: pd.DataFrame, sigma_nm, seed: int = 0, extra: tuple[str, ...] = ()) -> tuple[dict, float, float]:
    """`budmap infer` in a fresh process on the observation: its fit.json, the command's wall time
    and its CPU time (user + system, from the child's resource usage)."""
    import resource
    import subprocess
    import sys
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        profile, out = Path(tmp) / "obs.csv", Path(tmp) / "fit.json"
        obs.to_csv(profile, index=False)
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        done = subprocess.run([sys.executable, "-m", "budmap.cli", "infer", "--models-dir", str(models), "--profile",
                               str(profile), "--sigma-nm", str(sigma_nm), "--seed", str(seed), "--out", str(out), *extra],
                              capture_output=True, text=True)
        wall = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        if done.returncode != 0:
            raise RuntimeError(f"budmap infer failed ({done.returncode}): {done.stderr[-2000:]}")
        fit = json.loads(out.read_text())
        fit["console"] = done.stdout
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return fit, wall, cpu


# ----------------------------------------------------------------------------- traces no solver made


def _clicks(r: np.ndarray, z: np.ndarray, n: int, jitter_nm: float, rng: np.random.Generator) -> pd.DataFrame:
    """n points equally spaced in arc length along the contour (r, z), pole first, as clicked,
    with N(0, jitter^2) on r and z (r reflected at the axis)."""
    s = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(r), np.diff(z)))])
    si = np.linspace(0.0, s[-1], n)
    ri, zi = np.interp(si, s, r), np.interp(si, s, z)
    return pd.DataFrame({"r_nm": np.abs(ri + rng.normal(0.0, jitter_nm, n)), "z_nm": zi + rng.normal(0.0, jitter_nm, n)})


def _arc(cx, cz, radius, a0, a1, n=200):
    """A circular arc round (cx, cz), angles a0 -> a1 (radians, from +r, counter-clockwise)."""
    t = np.linspace(a0, a1, n)
    return cx + radius * np.cos(t), cz + radius * np.sin(t)


def sphere_on_neck(height_nm: float, radius_nm: float, neck_radius_nm: float, flat_to_nm: float):
    """A sphere of radius_nm on a neck of neck_radius_nm, height_nm tall from the flat membrane:
    the sphere from the pole down past its equator, then a fillet circle, tangent to the sphere and
    to the flat membrane, that closes to the neck and opens onto the flat; then flat to flat_to_nm."""
    from scipy.optimize import brentq

    R = radius_nm

    def neck(phi):  # the fillet's radius from the height, and the neck it makes
        rho = height_nm / (1.0 - np.cos(phi)) - R
        return R * np.sin(phi) - rho * (1.0 - np.sin(phi)) - neck_radius_nm, rho

    phi = brentq(lambda p: neck(p)[0], np.pi / 2 + 1e-3, np.pi - 1e-3)
    rho = neck(phi)[1]
    t1, t2 = np.linspace(0.0, phi, 300), np.linspace(phi, 0.0, 300)
    r1, z1 = R * np.sin(t1), R * np.cos(t1) - R
    r2 = r1[-1] - rho * (np.sin(t2) - np.sin(phi))
    z2 = z1[-1] - rho * (np.cos(t2) - np.cos(phi))
    r, z = np.concatenate([r1, r2, [flat_to_nm]]), np.concatenate([z1, z2, [z2[-1]]])
    return r, z - z[-1]


def cone(height_nm: float, base_radius_nm: float, tip_radius_nm: float, flat_to_nm: float):
    """A cone height_nm tall on a base of base_radius_nm, its tip rounded (tip_radius_nm), then flat."""
    slope = np.arctan2(height_nm, base_radius_nm)  # the side's angle to the flat
    rt, zt = _arc(0.0, height_nm - tip_radius_nm / np.cos(slope), tip_radius_nm, np.pi / 2, slope, 100)
    r = np.concatenate([rt, [base_radius_nm, flat_to_nm]])
    z = np.concatenate([zt, [0.0, 0.0]])
    return r, z


def flattened_dome(height_nm: float, radius_nm: float, flat_to_nm: float):
    """z = height (1 - (r / radius)^4) inside radius_nm: a dome with a flat top, then flat."""
    r = np.linspace(0.0, radius_nm, 300)
    return np.concatenate([r, [flat_to_nm]]), np.concatenate([height_nm * (1.0 - (r / radius_nm) ** 4), [0.0]])


def u_shape(height_nm: float, radius_nm: float, fillet_nm: float, flat_to_nm: float):
    """A U (a capsule): a hemispherical cap of radius_nm on straight walls, height_nm tall, its base
    rounded into the flat membrane by a fillet of fillet_nm, then flat."""
    rc, zc = _arc(0.0, height_nm - radius_nm, radius_nm, np.pi / 2, 0.0, 150)
    rf, zf = _arc(radius_nm + fillet_nm, fillet_nm, fillet_nm, np.pi, 1.5 * np.pi, 60)
    r = np.concatenate([rc, rf, [flat_to_nm]])
    z = np.concatenate([zc, zf, [0.0]])
    return r, z


def gaussian_bump(height_nm: float, width_nm: float, flat_to_nm: float):
    r = np.linspace(0.0, flat_to_nm, 400)
    return r, height_nm * np.exp(-0.5 * (r / width_nm) ** 2)


HANDMADE = {
    # name: (contour, points, jitter nm, offset nm, slope nm per nm)
    "sphere_on_neck": (lambda: sphere_on_neck(70.0, 33.0, 10.0, 110.0), 35, 2.0, 0.0, 0.0),
    "small_sphere_on_neck": (lambda: sphere_on_neck(45.0, 20.0, 7.0, 80.0), 30, 1.5, 0.0, 0.0),
    "cone": (lambda: cone(40.0, 60.0, 8.0, 150.0), 30, 2.0, 0.0, 0.0),
    "flattened_dome": (lambda: flattened_dome(25.0, 80.0, 200.0), 32, 1.0, 0.0, 0.0),
    "u_on_a_raised_tilted_baseline": (lambda: u_shape(90.0, 30.0, 10.0, 150.0), 34, 2.5, 12.0, 0.02),
    "tilted_bump": (lambda: gaussian_bump(30.0, 25.0, 150.0), 28, 3.0, 0.0, 0.03),
}
"""Traces a user might hand `budmap infer` that no Helfrich solver made: a roughly spherical bud
on a neck (the shape the issue that asked for these measurements traced: 70 nm tall, 33 nm in
radius, a neck 20 nm wide, 35 points, 2 nm jitter), a smaller one, a cone, a flattened dome, a U on
a baseline 12 nm up that rises 0.02 nm per nm (a tomogram slice's), a tilted bump."""


def handmade_traces(seed: int = 0) -> dict[str, tuple[pd.DataFrame, float, tuple[str, ...]]]:
    """Each HANDMADE trace clicked (name -> (points, jitter, extra options)), seeded; a trace on a
    raised baseline also as `name --fit-offset`."""
    out = {}
    for i, (name, (contour, n, jitter, offset, slope)) in enumerate(HANDMADE.items()):
        r, z = contour()
        frame = _clicks(r, z, n, jitter, np.random.default_rng([seed, i]))
        frame = frame.assign(z_nm=frame["z_nm"] + offset + slope * frame["r_nm"])
        out[name] = (frame, jitter, ())
        if offset:
            out[f"{name} --fit-offset"] = (frame, jitter, ("--fit-offset",))
    return out


def run_handmade(results: Path, scenes, out: Path, seed: int, sigma: str | None) -> pd.DataFrame:
    """`budmap infer` (the command, a fresh process each) on every hand-made trace against each
    scene's models, at the trace's own jitter as --sigma-nm (or --sigma-nm `sigma`): wall and CPU
    time of the whole command and what it answered."""
    rows = []
    for scene in scenes:
        for name, (frame, jitter, extra) in handmade_traces(seed).items():
            load0 = os.getloadavg()[0]
            given = jitter if sigma is None else sigma
            fit, wall, cpu = run_cli(results / scene / "models", frame, given, seed, extra)
            searches = fit["searches"]
            rows.append({"trace": name, "scene": scene, "points": len(frame), "sigma_given": given,
                         "wall_s": wall, "cpu_s": cpu, "load_avg_1min": load0, "seconds_reported": fit["seconds"],
                         "searches": len(searches), "first_s": searches[0]["seconds"],
                         "birge_first": searches[0]["birge_ratio"], "sigma_nm": fit["sigma_nm"],
                         "n_consistent": fit["n_consistent"], "rms_nm": fit["rms_nm"], "label": fit.get("label"),
                         "branch": fit.get("branch"), "branch_located": fit.get("branch_located"),
                         "n_solves": sum(s["n_solves"] for s in searches),
                         "n_failed_solves": sum(s["n_failed_solves"] for s in searches),
                         "n_traces": sum(s["n_traces"] for s in searches), "offset_nm": fit.get("offset_nm"),
                         "may_extend": ",".join(fit.get("may_extend") or []),
                         "far_field": (fit.get("far_field") or {}).get("message", "")})
            print(json.dumps(rows[-1], default=str), flush=True)
            out.parent.mkdir(parents=True, exist_ok=True)
            pd.DataFrame(rows).to_csv(out, index=False)
    table = pd.DataFrame(rows)
    text = handmade_summary(table)
    print(text)
    out.with_suffix(".md").write_text(text + "\n")
    return table


def handmade_summary(table: pd.DataFrame) -> str:
    lines = ["| trace | scene | points | sigma given | wall s | CPU s | load | sigma answered | consistent | "
             "rms nm | shape | solves (failed) |", "| --- | --- | --: | --: | --: | --: | --: | --: | --: | --: | --- | --: |"]
    for _, r in table.iterrows():
        lines.append(f"| {r['trace']} | {r['scene']} | {r['points']} | {r['sigma_given']:g} | {r['wall_s']:.1f} | "
                     f"{r['cpu_s']:.1f} | {r['load_avg_1min']:.1f} | {r['sigma_nm']:.3g} | {r['n_consistent']} | "
                     f"{r['rms_nm']:.3g} | {r['label']}, branch {r['branch']} | {r['n_solves']} ({r['n_failed_solves']}) |")
    lines.append(f"\nwall: median {table['wall_s'].median():.1f} s, max {table['wall_s'].max():.1f} s; "
                 f"CPU: median {table['cpu_s'].median():.1f} s, max {table['cpu_s'].max():.1f} s")
    return "\n".join(lines)


def by_kind(table: pd.DataFrame, sigma: float) -> str:
    """Per kind of observation: cases, those whose truth is itself consistent (its chi2 within the
    bound), the truth inside every interval among those, a false "nothing reproduces" (no set
    although the truth is consistent), and the median seconds."""
    if "kind" not in table.columns:
        return ""
    lines = ["| kind | scene | cases | truth consistent | truth inside every interval | false 'nothing reproduces' "
             "| answered at the noise needed: truth inside | the intervals reported: truth inside | the truth "
             "within the bound at the noise reported | median s |",
             "| --- | --- | --: | --: | --: | --: | --: | --: | --: | --: |"]
    for (kind, scene), rows in table.groupby(["kind", "scene"]):
        ok = rows["truth_chi2"] <= rows["chi2_threshold"]
        inside = rows.loc[ok, "all_inside"].astype(bool)
        false_none = int((ok & ~rows["consistent"].astype(bool)).sum())
        again = rows.get("needed_all_inside", pd.Series(dtype=object)).dropna().astype(bool)
        reported, reachable = reported_set(rows, sigma)
        lines.append(f"| {kind} | {scene} | {len(rows)} | {int(ok.sum())} | {int(inside.sum())} of {int(ok.sum())} | "
                     f"{false_none} | {int(again.sum())} of {len(again)} | {int(reported.sum())} of {len(rows)} | "
                     f"{int(reachable.sum())} of {len(rows)} | {rows['seconds'].median():.1f} |")
    return "\n".join(lines)


def reported_set(rows: pd.DataFrame, sigma: float) -> tuple[pd.Series, pd.Series]:
    """Per case, whether the intervals `budmap infer` reports (at the given sigma where something
    is consistent there, else at the noise the data need) hold the truth; and whether the truth's
    own chi2 at that noise is within the bound (chi2 scales as 1 / sigma^2; the bound depends on
    the points alone). A truth outside the bound is not in the consistent set; it can still lie
    inside every interval, which bound the set's members one parameter at a time."""
    consistent = rows["consistent"].astype(bool)
    needed = rows.get("needed_sigma_nm", pd.Series(np.nan, index=rows.index)).astype(float)
    again = rows.get("needed_all_inside", pd.Series(None, index=rows.index, dtype=object))
    reported = rows["all_inside"].astype(bool).where(consistent, again.fillna(False).astype(bool))
    scale = np.where(consistent | needed.isna(), 1.0, needed / sigma)
    reachable = rows["truth_chi2"] / scale**2 <= rows["chi2_threshold"]
    return reported, reachable


def summary(table: pd.DataFrame, sigma: float) -> str:
    lines = [f"cases: {len(table)} ({', '.join(f'{s} {n}' for s, n in table['scene'].value_counts().sort_index().items())})",
             f"truth inside every interval: {table['all_inside'].mean():.2f} ({int(table['all_inside'].sum())}/{len(table)})",
             f"largest rms / sigma of the best solver shape: {np.nanmax(table['rms_nm']) / sigma:.2f}",
             f"rms / sigma <= 1.5: {int((table['rms_nm'] <= 1.5 * sigma).sum())}/{len(table)}; consistent set found: "
             f"{int(table['consistent'].sum())}/{len(table)}",
             f"median seconds per profile: wall {table['seconds'].median():.1f} (max {table['seconds'].max():.1f}), "
             f"CPU {table['cpu_seconds'].median():.1f} (max {table['cpu_seconds'].max():.1f}); 1-min load average "
             f"during the run: median {table['load_avg_1min'].median():.1f} on 2 cores", ""]
    width_cols = [c for c in table.columns if c.startswith("width_")]
    lines.append("| scene | label | cases | " + " | ".join(c[6:] for c in width_cols) + " |")
    lines.append("| --- | --- | ---: | " + " | ".join("---:" for _ in width_cols) + " |")
    for (scene, label), g in table.groupby(["scene", "label"]):
        cells = [f"{g[c].median():.3f}" if g[c].notna().any() else "" for c in width_cols]
        lines.append(f"| {scene} | {label} | {len(g)} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


if __name__ == "__main__":
    raise SystemExit(main())
