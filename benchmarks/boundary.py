"""The boundary models measured (budmap.boundary, docs/boundary.md): the model families side by
side, cross-validated by combination; the training time; and the onset and the end of the open
shapes that `budmap predict` serves at random points against the solver's.

    OMP_NUM_THREADS=1 PYTHONPATH=workflow/scripts python benchmarks/boundary.py cv --results results
    OMP_NUM_THREADS=1 PYTHONPATH=workflow/scripts python benchmarks/boundary.py timing --results results
    OMP_NUM_THREADS=1 PYTHONPATH=workflow/scripts python benchmarks/boundary.py points --results results \
        --points 100 --jobs 2 --out benchmarks/out/boundary_points.csv

cv: per scene, every family on results/{scene}/events.parquet, scored as the workflow scores it
(budmap.boundary_fit: 5-fold by combination, `served` = what predict answers): Gaussian-process
surfaces on c0 r over sqrt(1/2 + 4 L) or on log c0 r, one per kind (pieces) or one pooled, the
folds keeping the full fit's kernel or refitting it; and scipy's smoothing spline
(SmoothBivariateSpline, the scaled target, one per kind as the pieces) on the same folds.

timing: budmap.boundary_fit.fit_boundaries per scene with the config's settings, --repeats times
(wall seconds; the rule's own job time is in results/{scene}/benchmarks/train_boundary.tsv).

points: --points cases per scene, radius log-uniform over 15-1,500 nm, L log-uniform and the third
group (P / 2L or the rigidity ratio) uniform over the inner 90% of the ranges the boundary models
were fitted on (P / 2L: of the combinations with a shape), drawn again where no membrane has
them (budmap.params.PLAUSIBLE); seeded. Each case is swept by the
solver's traced branches (the workflow's preset, fates past the snap-through not resolved, as
`budmap predict --verify`) over c0 r from 0 to 1.5 x the boundary model's end (at most the
classifiers' trained c0 r), its onset and end located on them to 1e-4 in c0 r (budmap.events);
predict's onset is the boundary model's where metrics/boundary_vs_classifiers.json says it leads,
else the best classifier's (read as predict reads it, budmap.scan.refined_probabilities).
Within: |predict - solver| <= 1% of the solver's onset or the event's tolerance (2% for the
end), or neither finding one; the end is scored where the solver knows its fate (closed neck or
no equilibrium: an unresolved end, or one censored at the range's top, is left out and counted).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "workflow" / "scripts"))

from budmap.boundary import VALUED, load_boundaries, onset_scale  # noqa: E402
from budmap.boundary_fit import (  # noqa: E402
    FitSettings,
    boundary_table,
    error_stats,
    fit_boundaries,
    percent,
    rows_of,
)
from budmap.config import validate_config  # noqa: E402

SCENES = ("pressure", "rigidity")
FAMILIES = {
    "gp scaled, pieces": {},
    "gp scaled, pooled": {"pieces": False},
    "gp log, pieces": {"transform": "log"},
    "gp scaled, pieces, folds refit": {"refit_folds": True},
    "gp scaled, pieces, 2 restarts": {"restarts": 2},
}


def _scenes(config: Path):
    return validate_config(yaml.safe_load(config.read_text()), base_dir=ROOT)


def _settings(config: Path) -> FitSettings:
    cfg = yaml.safe_load(config.read_text())
    training = cfg.get("training", {})
    return FitSettings.from_config(training.get("boundary"), seed=training.get("seed", 23))


def spline_cv(events: pd.DataFrame, scene, settings: FitSettings) -> dict:
    """scipy's SmoothBivariateSpline (cubic, smoothing s = the number of events: each residual about
    its tolerance-free unit) on c0 r / sqrt(1/2 + 4 L) over (log10 L, third group), one per valued
    kind with min_events, on the same folds; scored on the surface (own kind)."""
    from scipy.interpolate import SmoothBivariateSpline
    from sklearn.model_selection import KFold

    from budmap.boundary import boundary_inputs

    inputs = boundary_inputs(list(scene.vary), scene.fixed)
    if len(inputs) != 2:
        return {}
    table = boundary_table(events, inputs, scene.fixed)
    out = {}
    for what in ("onset", "end"):
        rows = rows_of(table, what)
        rows = rows[rows["kind"].isin(VALUED[what])].reset_index(drop=True)
        x, y = rows[list(inputs)].to_numpy(), rows["c0_r"].to_numpy()
        scale = onset_scale(rows["tension_group"].to_numpy())
        pred = np.full(len(rows), np.nan)
        for train, test in KFold(settings.folds, shuffle=True, random_state=settings.seed).split(x):
            for kind in rows["kind"].unique():
                tr = train[rows["kind"].to_numpy()[train] == kind]
                te = test[rows["kind"].to_numpy()[test] == kind]
                if len(tr) < max(settings.min_events, 16) or not len(te):
                    continue
                t = y[tr] / scale[tr]
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    spline = SmoothBivariateSpline(x[tr, 0], x[tr, 1], t, s=len(tr) * np.var(t) * 1e-3)
                pred[te] = spline.ev(x[te, 0], x[te, 1]) * scale[te]
        out[what] = error_stats(percent(pred, y))
    return out


def _edge_table(settings: FitSettings) -> pd.DataFrame | None:
    """The patch edge's measured shifts the config names (training.boundary.edge_table), as the rule reads them."""
    return pd.read_csv(ROOT / settings.edge_table) if settings.edge_table else None


def run_cv(results: Path, config: Path) -> pd.DataFrame:
    scenes, base = _scenes(config), _settings(config)
    edge = _edge_table(base)
    rows = []
    for name in SCENES:
        events = pd.read_parquet(results / name / "events.parquet")
        scene = scenes[name]
        for family, change in FAMILIES.items():
            started = time.perf_counter()
            _, metrics, _, _ = fit_boundaries(events, list(scene.vary), scene.fixed, replace(base, **change), edge)
            seconds = time.perf_counter() - started
            for what, cv in metrics["boundaries"].items():
                rows.append({"scene": name, "family": family, "boundary": what, "seconds": seconds,
                             **{f"served_{k}": v for k, v in cv["served"].items()},
                             **{f"surface_{k}": v for k, v in cv["surface"].items()},
                             "kind_accuracy": cv["kind_accuracy"], "calibration": cv["calibration"]})
        started = time.perf_counter()
        for what, stats in spline_cv(events, scene, base).items():
            rows.append({"scene": name, "family": "spline scaled, pieces", "boundary": what,
                         "seconds": time.perf_counter() - started, **{f"surface_{k}": v for k, v in stats.items()}})
    return pd.DataFrame(rows)


def run_timing(results: Path, config: Path, repeats: int) -> pd.DataFrame:
    scenes, settings = _scenes(config), _settings(config)
    edge = _edge_table(settings)
    rows = []
    for name in SCENES:
        events = pd.read_parquet(results / name / "events.parquet")
        for i in range(repeats):
            started, cpu = time.perf_counter(), time.process_time()
            fit_boundaries(events, list(scenes[name].vary), scenes[name].fixed, settings, edge)
            rows.append({"scene": name, "repeat": i, "seconds": time.perf_counter() - started,
                         "cpu_seconds": time.process_time() - cpu})
    return pd.DataFrame(rows)


# --- random points against the solver ----------------------------------------------------------------

THIRD = {"pressure": "laplace_fraction", "rigidity": "rigidity_ratio"}


def draw_cases(name: str, scene, boundary, table: pd.DataFrame, n: int, seed: int) -> list[dict]:
    """Physical points with radius log-uniform over 15-1,500 nm and the groups inside the fitted
    ranges (their inner 90%; P / 2L over the combinations with a shape). A draw no membrane has
    (budmap.params.PLAUSIBLE: a tension above 10 pN/nm, at a small radius and a large L) is drawn
    again: predict refuses it, as it should."""
    from budmap.params import implausible

    rng = np.random.default_rng(seed)
    kappa = float(scene.fixed.get("kappa_pN_nm", 320.0))
    lo, hi = boundary.training_ranges["log10_tension_group"]
    third = THIRD[name]
    shaped = table[table["end_how"] != "no_equilibrium"]
    t_lo, t_hi = float(shaped[third].min()), float(shaped[third].max())
    cases, draws = [], 0
    while len(cases) < n:
        draws += 1
        if draws > 100 * n:
            raise SystemExit(f"{name}: {len(cases)} plausible points in {draws - 1} draws; the fitted ranges "
                             "hold almost no membrane between 15 and 1,500 nm")
        i = len(cases)
        radius = float(np.exp(rng.uniform(np.log(15.0), np.log(1500.0))))
        log_L = rng.uniform(lo + 0.05 * (hi - lo), hi - 0.05 * (hi - lo))
        value = rng.uniform(t_lo + 0.05 * (t_hi - t_lo), t_hi - 0.05 * (t_hi - t_lo))
        tension = 10.0**log_L * kappa / radius**2
        point = {**scene.fixed, "radius_nm": radius, "tension_pN_per_nm": tension}
        if third == "laplace_fraction":
            point["pressure_pN_per_nm2"] = value * 2.0 * tension / radius
        else:
            point[third] = value
        if any(implausible(k, v) for k, v in point.items()):
            continue
        cases.append({"scene": name, "case": i, "tension_group": 10.0**log_L, "third_group": value, **point})
    return cases


def solve_case(args) -> dict:
    """The solver's located onset and end of the open shapes (c0 r, with their tolerances) on the
    combination's traced branches over c0 r 0 to c0r_top (budmap.folds.trace_branches: events to
    1e-4 in c0 r, whatever the grid), fates past the snap-through not resolved (as predict
    --verify); NaN where none; an end censored at the top (how "range") is NaN too."""
    case, c0r_top, preset = args
    from threadpoolctl import threadpool_limits

    from budmap.folds import trace_branches
    from budmap.params import MembraneParams

    r = case["radius_nm"]
    params = MembraneParams(**{k: v for k, v in case.items() if k in MembraneParams.__dataclass_fields__})
    out = {"onset": np.nan, "onset_step": np.nan, "onset_how": "none", "end": np.nan, "end_step": np.nan,
           "end_outcome": ""}
    started = time.perf_counter()
    with threadpool_limits(limits=1):
        traced = trace_branches(params, np.array([0.0, c0r_top / r]), preset, resolve=False)
    for event in traced.events:
        if event["kind"] == "onset":
            out["onset"], out["onset_step"], out["onset_how"] = event["c0_r"], event["tolerance_c0_r"], event["how"]
        elif event["kind"] == "end":
            out["end_outcome"] = event["how"]
            if event["how"] not in ("range", "unresolved"):  # censored, or a fate the solver does not know
                out["end"], out["end_step"] = event["c0_r"], event["tolerance_c0_r"]
    out["seconds"] = time.perf_counter() - started
    return out


def classifier_reading(results: Path, name: str, case: dict, c0r_top: float) -> dict:
    """The best classifier's onset and no-open-shape c0 r at the case, as predict reads them."""
    from budmap import scan
    from budmap.models.features import OutsideTrainingRange
    from budmap.models.portable import load_portable, outcome_probabilities
    from budmap.models.predict import CLASSIFIER_FILES

    models = [load_portable(results / name / "models" / f) for f in CLASSIFIER_FILES
              if (results / name / "models" / f).exists()]
    score = {m.name: scan.classifier_score(json.loads((results / name / "metrics" / f"{m.name}.json").read_text()))
             for m in models}
    best = max(models, key=lambda m: score[m.name])
    point = {k: v for k, v in case.items() if k not in ("scene", "case", "tension_group", "third_group")}

    def evaluate(c0):
        frame = pd.DataFrame({k: np.full(len(c0), v) for k, v in point.items()})
        frame["c0_per_nm"] = c0
        return outcome_probabilities(best, frame)

    r = case["radius_nm"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OutsideTrainingRange)
        c0, proba = scan.refined_probabilities(evaluate, scan.c0r_grid(r, c0r_top), r)
    onset, gone = scan.classifier_onset(c0, proba).c0_per_nm, scan.no_shape_onset(c0, proba).c0_per_nm
    return {"classifier": best.name, "classifier_onset": np.nan if onset is None else onset * r,
            "classifier_end": np.nan if gone is None else gone * r}


def run_points(results: Path, config: Path, n: int, seed: int, preset: str, jobs: int) -> pd.DataFrame:
    scenes = _scenes(config)
    rows = []
    for name in SCENES:
        scene = scenes[name]
        boundary = load_boundaries(results / name / "models" / "boundary.meta.json")
        comparison = results / name / "metrics" / "boundary_vs_classifiers.json"
        leads = json.loads(comparison.read_text())["leads"] if comparison.exists() else True
        table = boundary_table(pd.read_parquet(results / name / "events.parquet"), boundary.inputs, scene.fixed)
        cases = draw_cases(name, scene, boundary, table, n, seed)
        c0r_max = 35.0
        tops, answers = [], []
        for case in cases:
            frame = pd.DataFrame([{k: v for k, v in case.items() if k not in ("scene", "case", "tension_group",
                                                                                 "third_group")}])
            got = {w: a[0] for w, a in boundary.answer(frame).items()}
            answers.append(got)
            end = got.get("end")
            top = c0r_max if end is None or end.c0_r is None or end.c0_r <= 0 else min(
                c0r_max, 1.5 * (end.c0_r + end.uncertainty_c0_r))
            tops.append(max(top, 1.0))
        with ProcessPoolExecutor(jobs) as pool:
            solved = list(pool.map(solve_case, [(c, t, preset) for c, t in zip(cases, tops)]))
        for case, got, truth, top in zip(cases, answers, solved, tops):
            reading = classifier_reading(results, name, case, c0r_max)
            onset, end = got.get("onset"), got.get("end")
            row = {**{k: case[k] for k in ("scene", "case", "radius_nm", "tension_pN_per_nm", "tension_group",
                                           "third_group")},
                   "c0r_top": top, "boundary_leads": leads,
                   "boundary_onset": np.nan if onset is None or onset.c0_r is None else onset.c0_r,
                   "boundary_onset_u": np.nan if onset is None or onset.uncertainty_c0_r is None else onset.uncertainty_c0_r,
                   "boundary_onset_kind": "" if onset is None else onset.kind,
                   "boundary_end": np.nan if end is None or end.c0_r is None else end.c0_r,
                   "boundary_end_u": np.nan if end is None or end.uncertainty_c0_r is None else end.uncertainty_c0_r,
                   "solver_onset": truth["onset"], "solver_onset_step": truth["onset_step"],
                   "solver_onset_how": truth["onset_how"],
                   "solver_end": truth["end"], "solver_end_step": truth["end_step"], "solver_end_outcome": truth["end_outcome"],
                   "solver_seconds": truth["seconds"], **reading}
            row["served_onset"] = row["boundary_onset"] if leads else row["classifier_onset"]
            rows.append(row)
    return pd.DataFrame(rows)


def within(pred, truth, step, fraction: float) -> np.ndarray:
    """|pred - truth| <= max(fraction x truth, step), or both missing."""
    pred, truth, step = (np.asarray(v, dtype=float) for v in (pred, truth, step))
    both_none = np.isnan(pred) & np.isnan(truth)
    with np.errstate(invalid="ignore"):
        ok = np.abs(pred - truth) <= np.maximum(fraction * np.abs(truth), np.nan_to_num(step))
    return both_none | ok


def summarise_points(table: pd.DataFrame) -> pd.DataFrame:
    out = []
    for name, rows in table.groupby("scene", sort=False):
        entry = {"scene": name, "cases": len(rows), "boundary_leads": bool(rows["boundary_leads"].iloc[0])}
        for who in ("served", "boundary", "classifier"):
            entry[f"{who}_onset_within_1pct"] = float(within(rows[f"{who}_onset"], rows["solver_onset"],
                                                              rows["solver_onset_step"], 0.01).mean())
        known = rows["solver_end_outcome"].isin(["closed_neck", "no_equilibrium"]).to_numpy()
        entry["end_cases"] = int(known.sum())  # an unresolved or censored end is no truth to score against
        for who in ("boundary", "classifier"):
            entry[f"{who}_end_within_2pct"] = float(within(rows[f"{who}_end"], rows["solver_end"], rows["solver_end_step"],
                                                            0.02)[known].mean())
        e = percent(rows["boundary_onset"], rows["solver_onset"])
        entry["boundary_onset_median_pct"] = float(np.nanmedian(np.where(np.isinf(e), np.nan, e)))
        entry["solver_seconds"] = float(rows["solver_seconds"].sum())
        out.append(entry)
    return pd.DataFrame(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("what", choices=["cv", "timing", "points"])
    parser.add_argument("--results", type=Path, default=Path("results"))
    parser.add_argument("--config", type=Path, default=ROOT / "config" / "config.yaml")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--points", type=int, default=12, help="random points per scene")
    parser.add_argument("--seed", type=int, default=47)
    parser.add_argument("--preset", default="balanced")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    started = time.perf_counter()
    if args.what == "cv":
        table = run_cv(args.results, args.config)
        shown = table[["scene", "family", "boundary", "seconds", "served_median_percent", "served_p90_percent",
                       "surface_median_percent", "surface_p90_percent", "kind_accuracy", "calibration"]]
    elif args.what == "timing":
        table = run_timing(args.results, args.config, args.repeats)
        shown = table.groupby("scene")[["seconds", "cpu_seconds"]].describe().T
    else:
        table = run_points(args.results, args.config, args.points, args.seed, args.preset, args.jobs)
        shown = summarise_points(table)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        table.to_csv(args.out, index=False)
    with pd.option_context("display.width", 220, "display.max_columns", 30, "display.max_rows", 200):
        print(shown.round(3).to_string())
    print(f"({time.perf_counter() - started:.0f} s)")


if __name__ == "__main__":
    main()
