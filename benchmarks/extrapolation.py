"""Radii outside the trained box, groups inside it: the best classifier's omega onset and
no-open-shape c0 against the solver's own, on grids fine enough to resolve them.

    OMP_NUM_THREADS=1 PYTHONPATH=workflow/scripts python benchmarks/extrapolation.py \
        --results results --points 24 --jobs 2 --out benchmarks/out/extrapolation.csv

Per scene, --points cases at radii drawn log-uniformly from 15-25 nm (a quarter) and 500-1500 nm
(the rest), outside the paper's 25-500 nm box, with L = tension r^2 / kappa drawn log-uniformly
and the third group (P / 2L, or the rigidity ratio) uniformly inside the best classifier's
trained ranges (their inner 90%); seeded, so the same cases come back. Each case is swept by
the solver (the workflow's preset, fold passing, fates past the snap-through not resolved, as
`budmap predict --verify` does) and asked of every classifier of the scene on the same grid: c0 r
from 0 to --c0r-max (clipped to the trained c0 r range) in steps of --step-c0r. "Within" is
|classifier - solver| <= one grid step (c0 r 0.05 by default: 1-7% of the onsets), or neither
finding one; the summary gives the onsets within 3% of the solver's too. --inside draws the radii
from the box instead, the same benchmark where the models were trained. The best classifier is the one the workflow draws (budmap.scan.best_classifier).
Prints a summary per scene and classifier, and writes one CSV row per case and classifier.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pandas as pd
import yaml
from threadpoolctl import threadpool_limits

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "workflow" / "scripts"))

from budmap import scan  # noqa: E402
from budmap.config import validate_config  # noqa: E402
from budmap.models.features import OutsideTrainingRange  # noqa: E402
from budmap.models.io import load_classifier  # noqa: E402
from budmap.models.portable import outcome_probabilities  # noqa: E402
from budmap.models.predict import CLASSIFIER_FILES  # noqa: E402
from budmap.params import MembraneParams  # noqa: E402

THIRD = {"pressure": ("laplace_fraction", "pressure_pN_per_nm2"), "rigidity": ("rigidity_ratio", "rigidity_ratio")}


def _classifiers(models_dir: Path, metrics_dir: Path) -> list[tuple[str, object, float]]:
    """(name, model, test score) of each classifier, the best by the workflow's one rule
    (budmap.scan.best_classifier) first, the rest by their scores."""
    out, metrics = [], {}
    for name in CLASSIFIER_FILES:
        path = models_dir / name
        if path.exists():
            model = load_classifier(path)
            metrics_path = metrics_dir / f"{model.name}.json"
            metrics[model.name] = json.loads(metrics_path.read_text()) if metrics_path.exists() else None
            out.append((model.name, model, scan.classifier_score(metrics[model.name])))
    if not out:
        raise SystemExit(f"no classifier in {models_dir}")
    best, _ = scan.best_classifier(metrics)
    return sorted(out, key=lambda item: (item[0] != best, -item[2]))


def draw_cases(scene: str, model, fixed: dict, n: int, seed: int, inside: bool = False) -> list[dict]:
    """Physical points at radii outside [25, 500] nm (inside it, log-uniformly, with `inside`: the
    same benchmark in the box, for comparison) whose groups lie inside model's trained ranges."""
    if "log10_tension_group" not in model.features:
        raise SystemExit(f"{model.name} of scene {scene} learns on raw features {list(model.features)}: "
                         "this benchmark asks group models (training.features: groups)")
    rng = np.random.default_rng(seed)
    ranges = model.training_ranges
    lo, hi = ranges["log10_tension_group"]
    third, column = THIRD[scene]
    t_lo, t_hi = ranges[third]
    kappa = float(fixed.get("kappa_pN_nm", 320.0))
    cases = []
    for i in range(n):
        small = i < n // 4
        if inside:
            radius = float(np.exp(rng.uniform(np.log(25.0), np.log(500.0))))
        else:
            radius = float(np.exp(rng.uniform(np.log(15.0), np.log(25.0)) if small
                                  else rng.uniform(np.log(500.0), np.log(1500.0))))
        log_L = rng.uniform(lo + 0.05 * (hi - lo), hi - 0.05 * (hi - lo))
        value = rng.uniform(t_lo + 0.05 * (t_hi - t_lo), t_hi - 0.05 * (t_hi - t_lo))
        tension = 10.0**log_L * kappa / radius**2
        point = {**fixed, "radius_nm": radius, "tension_pN_per_nm": tension}
        point[column] = value * 2.0 * tension / radius if third == "laplace_fraction" else value
        cases.append({"scene": scene, "case": i, "tension_group": 10.0**log_L, third: value, **point})
    return cases


def solve_case(args) -> dict:
    """The solver's onset and first c0 without a shape on the case's grid (c0 in 1/nm)."""
    case, grid, preset = args
    from budmap.continuation import sweep

    params = MembraneParams(**{k: v for k, v in case.items() if k in MembraneParams.__dataclass_fields__})
    started = time.perf_counter()
    with threadpool_limits(limits=1):
        got = scan.solver_onset(sweep(params, grid, preset, resolve=False))
    return {"onset": got.onset_per_nm, "no_shape": got.no_shape_per_nm, "seconds": time.perf_counter() - started}


def _steps_off(model_value, solver_value, step: float) -> float:
    if model_value is None and solver_value is None:
        return 0.0
    if model_value is None or solver_value is None:
        return np.inf
    return abs(model_value - solver_value) / step


def run(results: Path, config: Path, points: int, seed: int, step_c0r: float, c0r_max: float, preset: str,
        jobs: int, inside: bool = False) -> pd.DataFrame:
    scenes = validate_config(yaml.safe_load(config.read_text()), base_dir=ROOT)
    rows = []
    for scene in ("pressure", "rigidity"):
        classifiers = _classifiers(results / scene / "models", results / scene / "metrics")
        best_name, best, _ = classifiers[0]
        fixed = dict(scenes[scene].fixed)
        cases = draw_cases(scene, best, fixed, points, seed, inside)
        c0r_hi = min(c0r_max, best.training_ranges["curvature_group"][1])
        c0r = np.arange(0.0, c0r_hi + 0.5 * step_c0r, step_c0r)
        grids = [c0r / case["radius_nm"] for case in cases]
        with ProcessPoolExecutor(jobs) as pool:
            solved = list(pool.map(solve_case, [(c, g, preset) for c, g in zip(cases, grids)]))
        for case, grid, truth in zip(cases, grids, solved):
            frame = pd.DataFrame({k: np.full(len(grid), v) for k, v in case.items()
                                  if k in MembraneParams.__dataclass_fields__})
            frame["c0_per_nm"] = grid
            step = float(c0r[1] - c0r[0])
            for name, model, score in classifiers:
                check = scan.range_refusals(model.features, model.scaler.values(frame), model.training_ranges, {},
                                            name)
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", OutsideTrainingRange)
                    proba = outcome_probabilities(model, frame)
                onset = scan.classifier_onset(grid, proba).c0_per_nm
                gone = scan.no_shape_onset(grid, proba).c0_per_nm
                r = case["radius_nm"]
                as_c0r = (lambda v: None if v is None else v * r)
                rows.append({
                    **{k: case[k] for k in ("scene", "case", "radius_nm", "tension_pN_per_nm", "tension_group")},
                    "third_group": case[THIRD[scene][0]], "model": name, "best": name == best_name,
                    "refusals": len(check.refusals), "step_c0r": step,
                    "solver_onset_c0r": as_c0r(truth["onset"]), "model_onset_c0r": as_c0r(onset),
                    "onset_steps_off": _steps_off(as_c0r(onset), as_c0r(truth["onset"]), step),
                    "solver_no_shape_c0r": as_c0r(truth["no_shape"]), "model_no_shape_c0r": as_c0r(gone),
                    "no_shape_steps_off": _steps_off(as_c0r(gone), as_c0r(truth["no_shape"]), step),
                    "solver_seconds": truth["seconds"],
                })
    return pd.DataFrame(rows)


def _within_percent(rows: pd.DataFrame, fraction: float) -> np.ndarray:
    """Onsets within `fraction` of the solver's, or neither finding one."""
    solver, model = rows["solver_onset_c0r"].to_numpy(dtype=float), rows["model_onset_c0r"].to_numpy(dtype=float)
    with np.errstate(invalid="ignore"):
        return (np.abs(model - solver) <= fraction * solver) | (np.isnan(solver) & np.isnan(model))


def summary(table: pd.DataFrame) -> pd.DataFrame:
    out = []
    for (scene, model), rows in table.groupby(["scene", "model"], sort=False):
        out.append({"scene": scene, "model": model, "best": bool(rows["best"].iloc[0]), "cases": len(rows),
                    "refused": int((rows["refusals"] > 0).sum()),
                    "onset_within_1_step": float((rows["onset_steps_off"] <= 1.0).mean()),
                    "onset_median_steps_off": float(rows["onset_steps_off"].replace(np.inf, np.nan).median()),
                    "onset_within_3_percent": float(_within_percent(rows, 0.03).mean()),
                    "omega_found_by_one_only": int(np.isinf(rows["onset_steps_off"]).sum()),
                    "no_shape_within_1_step": float((rows["no_shape_steps_off"] <= 1.0).mean()),
                    "no_shape_within_3_steps": float((rows["no_shape_steps_off"] <= 3.0).mean())})
    return pd.DataFrame(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--results", type=Path, default=Path("results"))
    parser.add_argument("--points", type=int, default=24, help="cases per scene")
    parser.add_argument("--seed", type=int, default=38)
    parser.add_argument("--config", type=Path, default=ROOT / "config" / "config.yaml")
    parser.add_argument("--step-c0r", type=float, default=0.05, help="the c0 r grid's step")
    parser.add_argument("--c0r-max", type=float, default=24.0)
    parser.add_argument("--preset", default="balanced")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--inside", action="store_true", help="radii inside the box (25-500 nm), for comparison")
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    started = time.perf_counter()
    table = run(args.results, args.config, args.points, args.seed, args.step_c0r, args.c0r_max, args.preset, args.jobs,
                args.inside)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        table.to_csv(args.out, index=False)
    with pd.option_context("display.width", 200, "display.max_columns", 20):
        print(summary(table).to_string(index=False))
    best = table[table["best"]]
    print(f"best classifiers, both scenes: onset within one step in {(best['onset_steps_off'] <= 1).mean():.1%} "
          f"of {len(best)} cases; no open shape within one step in {(best['no_shape_steps_off'] <= 1).mean():.1%} "
          f"({time.perf_counter() - started:.0f} s)")


if __name__ == "__main__":
    main()
