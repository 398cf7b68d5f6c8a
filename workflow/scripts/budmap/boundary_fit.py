"""Fitting a scene's boundary models (budmap.boundary) on its events, and their cross-validated
errors: the training side, which imports scikit-learn (budmap.boundary, which predict loads,
does not).

    models, metrics, held_out = fit_boundaries(events, scene.vary, scene.fixed, FitSettings())
    models.save("results/rigidity/models/boundary.meta.json", arrays)

The events are pivoted to one row per combination (budmap.events.boundaries). Per boundary:

- its rows: the combinations whose kind is known. The onset of a combination without an omega
  whose open shapes reach the range's top (end_how "range") or end unresolved is unknown (an
  omega may lie above): left out, and so is an end that is `range` (censored at the range's top)
  or `unresolved`; a window that has not closed where the range ends likewise;
- the kind model: multinomial logistic regression on every monomial of the standardised groups
  up to FitSettings.degree;
- the surfaces: a Gaussian process per valued kind with at least FitSettings.min_events events
  (pieces; a kind with fewer joins the largest piece) or one over every valued event (pooled),
  on the transform of c0 r, at r -> infinity (each event's patch-edge shift, EdgeShift, taken out); each event's own
  tolerance enters as its noise (a bracket of half-width t: variance t^2 / 3), with a fitted
  white noise on top;
- cross-validation by combination (KFold, FitSettings.folds, shuffled with the seed): every
  model refitted on the other folds (keeping the full fit's kernel hyperparameters unless
  FitSettings.refit_folds; benchmarks/boundary.py measures both), each held-out event predicted.
  `surface`: its own kind's surface against it; `served`: what predict would answer, the kind
  the kind model names (an event whose kind it misses counts as a miss); the calibration: the
  factor on the standard deviation that holds 95% of the surface errors, each over the surface's
  deviation and the held-out event's own tolerance together.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass

import numpy as np
import pandas as pd

from budmap.boundary import (
    AT_ZERO,
    BOUNDARIES,
    EDGE_COORDINATES,
    FORMAT_VERSION,
    KINDS,
    VALUED,
    BoundaryModel,
    BoundaryModels,
    EdgeShift,
    KindModel,
    Surface,
    _to_target,
    boundary_inputs,
    model_arrays,
    polynomial_exponents,
    polynomial_features,
    surfaces_meta,
)
from budmap.events import boundaries
from budmap.groups import feature_values, tension_group

HELD_COLUMNS = ["boundary", "combo_id", "kind", "c0_r", "tolerance_c0_r", "radius_nm", "edge_factor", "predicted_kind",
                "probability", "served_c0_r", "served_sd", "own_c0_r", "own_sd"]
"""The held-out table's columns (cross_validate; and the scene's inputs), written even where no
boundary has enough events to be fitted."""

COVERAGE = 0.95
"""The share of cross-validated errors the stated uncertainty holds."""


@dataclass(frozen=True)
class FitSettings:
    """How the boundary models are fitted (config training.boundary)."""

    folds: int = 5
    seed: int = 23
    transform: str = "scaled"  # budmap.boundary.TRANSFORMS; "scaled" needs L among the inputs
    kernel: str = "rbf"  # budmap.boundary.KERNELS
    pieces: bool = True  # one surface per valued kind (with min_events), else one for every valued kind
    min_events: int = 10  # fewer valued events: no model of that boundary; a kind with fewer: the pooled surface
    restarts: int = 0  # the kernel optimiser's random restarts in the full fit (each doubles its time)
    refit_folds: bool = False  # the folds refit the kernel too (from the full fit's); else they keep it (seconds)
    edge_table: str = "resources/edge_shift.csv"  # the patch edge's measured shifts (benchmarks/edge_shift.py); "" for none
    degree: int = 3  # the kind model's polynomials
    regularisation: float = 10.0  # the kind model's inverse L2 strength (scikit-learn's C)

    @classmethod
    def from_config(cls, section: Mapping | None, seed: int | None = None) -> "FitSettings":
        section = dict(section or {})
        unknown = sorted(set(section) - set(cls.__dataclass_fields__))
        if unknown:
            raise ValueError(f"training.boundary: unknown key(s) {unknown}")
        if seed is not None:
            section.setdefault("seed", seed)
        return cls(**section)


FOLD_MATCH_C0R = 1e-3
"""An end within this (or the fold's own tolerance) of an upper fold's c0 r lies at that fold."""


def end_kinds(events: pd.DataFrame) -> pd.Series:
    """Per combination whose open shapes end in a closed neck, where on its traced family the end
    lies: "at_fold" (the first upper fold, on branch 0: a snap-through), "at_later_fold" (an
    upper fold of a later branch reaches higher c0) or "neck_contact" (no fold there: the branch
    ends where its contour touches itself)."""
    out = {}
    for combo, rows in events.groupby("combo_id"):
        end = rows[(rows["kind"] == "end") & (rows["how"] == "closed_neck")]
        if end.empty:
            continue
        c0r = float(end["c0_r"].iloc[0])
        folds = rows[(rows["kind"] == "fold_upper")
                     & (np.abs(rows["c0_r"] - c0r) <= np.maximum(rows["tolerance_c0_r"], FOLD_MATCH_C0R))]
        out[combo] = "neck_contact" if folds.empty else ("at_fold" if int(folds["branch_id"].iloc[0]) == 0
                                                        else "at_later_fold")
    return pd.Series(out, name="end_kind", dtype=object)


def boundary_table(events: pd.DataFrame, inputs: Sequence[str], fixed: Mapping[str, float]) -> pd.DataFrame:
    """One row per combination (budmap.events.boundaries) with its input groups, L and where a
    closed neck's end lies (end_kinds)."""
    table = boundaries(events)
    table["end_kind"] = table["combo_id"].map(end_kinds(events)).fillna(table["end_how"])
    values = feature_values(table, inputs, fixed)
    for j, name in enumerate(inputs):
        table[name] = values[:, j]
    kappa = table["kappa_pN_nm"] if "kappa_pN_nm" in table else float(fixed.get("kappa_pN_nm", 320.0))
    table["tension_group"] = tension_group(table["tension_pN_per_nm"], table["radius_nm"], kappa)
    return table


def rows_of(table: pd.DataFrame, what: str) -> pd.DataFrame:
    """The combinations whose kind of `what` is known, with `kind`, `c0_r` (NaN where the kind has
    no value, 0 at c0 = 0) and `tolerance_c0_r`."""
    if what == "onset":
        unknown = (table["onset_how"] == "none") & table["end_how"].isin(["range", "unresolved", "none"])
        rows = table[~unknown & table["onset_how"].isin(KINDS["onset"])].copy()
        rows["kind"] = rows["onset_how"]
        rows["c0_r"], rows["tolerance_c0_r"] = rows["onset_c0_r"], rows["onset_tolerance_c0_r"]
    elif what == "end":
        rows = table[table["end_kind"].isin(KINDS["end"])].copy()
        rows["kind"] = rows["end_kind"]
        rows["c0_r"], rows["tolerance_c0_r"] = rows["end_c0_r"], rows["end_tolerance_c0_r"]
    elif what == "close":
        has_omega = table["onset_how"].isin(["smooth", "snap_through", "at_start"])
        closes = table["close_c0_r"].notna()
        known = closes | ~table["end_how"].isin(["range", "unresolved"])
        rows = table[has_omega & known].copy()
        rows["kind"] = np.where(closes[has_omega & known], "closes", "open")
        rows["c0_r"], rows["tolerance_c0_r"] = rows["close_c0_r"], rows["close_tolerance_c0_r"]
    else:
        raise ValueError(f"boundary must be one of {list(BOUNDARIES)}, got {what!r}")
    at_zero = rows["kind"].isin(AT_ZERO)
    rows.loc[at_zero, "c0_r"] = 0.0
    rows.loc[~rows["kind"].isin(VALUED[what]) & ~at_zero, "c0_r"] = np.nan
    rows["tolerance_c0_r"] = rows["tolerance_c0_r"].fillna(0.0)
    return rows.reset_index(drop=True)


EDGE_RADIUS_NM = 250.0
"""The edge table's reference radius (benchmarks/edge_shift.py): its slopes are relative to it."""


def fit_edge_shifts(edge_table: pd.DataFrame, settings: FitSettings) -> dict[str, EdgeShift]:
    """The patch edge's shift of the onset (and of the end where the table measures it, else the
    onset's is not assumed: none) from benchmarks/edge_shift.py's table (columns L, P/2L, delta,
    radius_nm, u, onset_slope, end_slope): a Gaussian process of the slope over
    EDGE_COORDINATES (budmap.boundary), each solved radius's slope against the reference's."""
    out = {}
    for what in ("onset", "end"):
        column = f"{what}_slope"
        if column not in edge_table:
            continue
        rows = edge_table[np.isfinite(edge_table[column].to_numpy(dtype=float))]
        if len(rows) < settings.min_events:
            continue
        x = np.column_stack([np.log10(rows["L"]), rows["P/2L"], rows["delta"], rows["u"]]).astype(float)
        slope = rows[column].to_numpy(dtype=float)
        surface, _ = _fit_gp(x, slope, np.zeros(len(rows)), np.ones(len(rows)), "identity", None, settings, None, None)
        out[what] = EdgeShift(surface)
    return out


def fit_kind_model(values: np.ndarray, kinds: Sequence[str], order: Sequence[str], settings: FitSettings) -> KindModel:
    """The kind model over the kinds present (in `order`)."""
    present = [k for k in order if k in set(kinds)]
    d = values.shape[1]
    mean, scale = values.mean(axis=0), values.std(axis=0)
    scale[scale < 1e-12] = 1.0
    exponents = polynomial_exponents(d, settings.degree)
    if len(present) == 1:
        return KindModel(tuple(present), mean, scale, exponents, np.zeros((1, len(exponents))), np.zeros(1))
    from sklearn.linear_model import LogisticRegression

    z = polynomial_features(values, mean, scale, exponents)
    fit = LogisticRegression(C=settings.regularisation, max_iter=5000).fit(z, np.asarray(kinds))
    classes = list(fit.classes_)
    if len(classes) == 2:  # one logit: the second class's; softmax of (0, w z + b) is its sigmoid
        coef = np.vstack([np.zeros(len(exponents)), fit.coef_[0]])
        intercept = np.array([0.0, fit.intercept_[0]])
    else:
        coef, intercept = fit.coef_, fit.intercept_
    index = [classes.index(k) for k in present]
    return KindModel(tuple(present), mean, scale, exponents, np.asarray(coef)[index], np.asarray(intercept)[index])


def fit_surface(values: np.ndarray, c0_r: np.ndarray, tolerance: np.ndarray, L: np.ndarray, transform: str,
                tension_index: int | None, settings: FitSettings, kernel=None, restarts: int | None = None):
    """A Gaussian-process surface on the events (values (n, d), c0 r, tolerances in c0 r: each
    event's own noise) and the fitted kernel (the start of the folds' fits)."""
    return _fit_gp(values, c0_r, tolerance, L, transform, tension_index, settings, kernel, restarts)


def _fit_gp(values, c0_r, tolerance, L, transform, tension_index, settings: FitSettings, kernel, restarts):
    """One Gaussian process on c0 r's transform; restarts -1: the kernel kept as given."""
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import RBF, Matern, WhiteKernel
    from sklearn.gaussian_process.kernels import ConstantKernel as C

    y = _to_target(c0_r, L, transform)
    dy = tolerance / c0_r if transform == "log" else np.abs(_to_target(c0_r + tolerance, L, transform) - y)
    std = float(np.std(y)) or 1.0
    noise = (dy**2 / 3.0) / std**2 + 1e-10  # a bracket's half-width t: uniform, variance t^2 / 3
    if kernel is None:
        span = np.ptp(values, axis=0)
        span[span <= 0] = 1.0
        bounds = (1e-3 * span.max(), 1e2 * span.max())
        shape = (RBF(span / 3.0, bounds) if settings.kernel == "rbf" else
                 Matern(span / 3.0, bounds, nu={"matern52": 2.5, "matern32": 1.5}[settings.kernel]))
        kernel = C(1.0, (1e-3, 1e3)) * shape + WhiteKernel(1e-4, (1e-10, 1.0))
    optimise = (restarts is None) or (restarts >= 0 and settings.refit_folds)
    gp = GaussianProcessRegressor(kernel, alpha=noise, normalize_y=True, random_state=settings.seed,
                                  optimizer="fmin_l_bfgs_b" if optimise else None,
                                  n_restarts_optimizer=settings.restarts if restarts is None else max(restarts, 0))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # bounds reached: the fit is still the measured one (the CV says)
        gp.fit(values, y)
    k = gp.kernel_
    scales = np.atleast_1d(np.asarray(k.k1.k2.length_scale, dtype=float))
    if scales.size == 1:
        scales = np.full(values.shape[1], scales[0])
    l_inv = np.linalg.inv(gp.L_)
    surface = Surface(transform, scales, float(k.k1.k1.constant_value), values / scales, np.asarray(gp.alpha_, float),
                      l_inv, float(np.ravel(gp._y_train_mean)[0]), float(np.ravel(gp._y_train_std)[0]), tension_index,
                      white=float(k.k2.noise_level), kernel=_kernel_name(k.k1.k2))
    return surface, k


def _kernel_name(shape) -> str:
    """budmap.boundary.KERNELS' name of a fitted scikit-learn RBF or Matern."""
    nu = getattr(shape, "nu", None)
    return "rbf" if nu is None else {2.5: "matern52", 1.5: "matern32"}[float(nu)]


def fit_one(rows: pd.DataFrame, what: str, inputs: Sequence[str], settings: FitSettings, kernels=None,
            restarts: int | None = None):
    """The kind model and the surfaces of one boundary on `rows` (rows_of), and the fitted kernels
    by surface key ({kind or 'pooled': kernel})."""
    values = rows[list(inputs)].to_numpy(dtype=float)
    kinds = fit_kind_model(values, rows["kind"].to_numpy(), KINDS[what], settings)
    transform = settings.transform if "log10_tension_group" in inputs else "log"
    t_index = list(inputs).index("log10_tension_group") if "log10_tension_group" in inputs else None
    valued = rows["kind"].isin(VALUED[what]).to_numpy()
    counts = rows.loc[valued, "kind"].value_counts()
    own = [k for k in VALUED[what] if settings.pieces and counts.get(k, 0) >= settings.min_events]
    rest = [k for k in VALUED[what] if k not in own and counts.get(k, 0) > 0]
    kind = rows["kind"].to_numpy()
    groups = {k: kind == k for k in own}
    answers = {k: [k] for k in own}
    if rest and own:  # kinds with too few events of their own join the largest piece
        largest = max(own, key=lambda k: counts[k])
        groups[largest] = groups[largest] | np.isin(kind, rest)
        answers[largest] += rest
    elif rest:  # no piece of its own: one surface over every valued event
        groups["pooled"], answers["pooled"] = valued, rest
    surfaces, fitted = {}, {}
    for key, mask in groups.items():
        # the events at r -> infinity: their own edge shift taken out (rows_of: factor)
        factor = rows["edge_factor"].to_numpy()[mask]
        surface, kernel = fit_surface(values[mask], rows["c0_r"].to_numpy()[mask] / factor,
                                      rows["tolerance_c0_r"].to_numpy()[mask] / factor,
                                      rows["tension_group"].to_numpy()[mask], transform, t_index, settings,
                                      None if kernels is None else kernels.get(key), restarts)
        fitted[key] = kernel
        for k in answers[key]:
            surfaces[k] = surface
    return kinds, surfaces, fitted


def cross_validate(rows: pd.DataFrame, what: str, inputs: Sequence[str], settings: FitSettings, kernels) -> pd.DataFrame:
    """Each combination's out-of-fold answer: predicted kind and probability, the served c0 r and
    its standard deviation (the predicted kind's), the own kind's c0 r and deviation."""
    from sklearn.model_selection import KFold

    values = rows[list(inputs)].to_numpy(dtype=float)
    out = rows[["combo_id", "kind", "c0_r", "tolerance_c0_r", "radius_nm", "edge_factor", *inputs]].copy()
    for column in ("predicted_kind",):
        out[column] = ""
    for column in ("probability", "served_c0_r", "served_sd", "own_c0_r", "own_sd"):
        out[column] = np.nan
    folds = min(settings.folds, len(rows))
    if folds < 2:
        return out
    for train, test in KFold(folds, shuffle=True, random_state=settings.seed).split(values):
        kinds, surfaces, _ = fit_one(rows.iloc[train], what, inputs, settings, kernels, restarts=0)
        proba = kinds.probabilities(values[test])
        best = np.asarray(kinds.kinds)[np.argmax(proba, axis=1)]
        out.iloc[test, out.columns.get_loc("predicted_kind")] = best
        out.iloc[test, out.columns.get_loc("probability")] = proba.max(axis=1)
        factor = rows["edge_factor"].to_numpy()[test]
        preds = {k: tuple(v * factor for v in s.predict(values[test])) for k, s in surfaces.items()}
        served, served_sd, own, own_sd = (np.full(len(test), np.nan) for _ in range(4))
        for i, (b, k) in enumerate(zip(best, rows["kind"].to_numpy()[test])):
            if b in AT_ZERO:
                served[i], served_sd[i] = 0.0, 0.0
            elif b in preds:
                served[i], served_sd[i] = preds[b][0][i], preds[b][1][i]
            if k in preds:
                own[i], own_sd[i] = preds[k][0][i], preds[k][1][i]
        for column, v in (("served_c0_r", served), ("served_sd", served_sd), ("own_c0_r", own), ("own_sd", own_sd)):
            out.iloc[test, out.columns.get_loc(column)] = v
    return out


def percent(pred, truth) -> np.ndarray:
    """|pred - truth| / truth in percent; inf where pred is missing."""
    pred, truth = np.asarray(pred, dtype=float), np.asarray(truth, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(np.isnan(pred), np.inf, 100.0 * np.abs(pred - truth) / truth)


def _number(x: float) -> float | None:
    """JSON's number: None for inf (a miss) or NaN."""
    return float(x) if np.isfinite(x) else None


def error_stats(e) -> dict:
    """Percent errors summarised: n, median, 90th percentile, largest (None where a miss, inf,
    reaches it), the share within 1% and 2%, and `missed` (no value where the event has one)."""
    e = np.asarray(e, dtype=float)
    if e.size == 0:
        return {"n": 0}
    return {"n": int(e.size), "median_percent": _number(np.median(e)), "p90_percent": _number(np.quantile(e, 0.9)),
            "max_percent": _number(np.max(e)), "within_1_percent": float(np.mean(e <= 1.0)),
            "within_2_percent": float(np.mean(e <= 2.0)), "missed": int(np.sum(np.isinf(e)))}


def summarise(held: pd.DataFrame, what: str) -> dict:
    """The cross-validated errors of one boundary (held: cross_validate's table)."""
    valued = held["kind"].isin(VALUED[what]).to_numpy()
    own = percent(held.loc[valued, "own_c0_r"], held.loc[valued, "c0_r"])
    served = percent(held.loc[valued, "served_c0_r"], held.loc[valued, "c0_r"])
    # the held-out event's own bracket (uniform, variance t^2 / 3) beside the surface's deviation
    spread = np.hypot(held.loc[valued, "own_sd"], held.loc[valued, "tolerance_c0_r"] / np.sqrt(3.0))
    z = np.abs(held.loc[valued, "own_c0_r"] - held.loc[valued, "c0_r"]) / spread
    z = z[np.isfinite(z)].to_numpy()
    calibration = float(np.quantile(z, COVERAGE)) if z.size else 1.96

    def stats(e):
        return error_stats(e)

    by_kind = {k: stats(own[held.loc[valued, "kind"].to_numpy() == k]) for k in VALUED[what]
               if (held.loc[valued, "kind"] == k).any()}
    return {
        "combinations": int(len(held)),
        "kinds": {str(k): int(v) for k, v in held["kind"].value_counts().items()},
        "kind_accuracy": float(np.mean(held["predicted_kind"] == held["kind"])) if len(held) else None,
        "surface": stats(own), "served": stats(served), "surface_by_kind": by_kind,
        "calibration": calibration,
        "coverage_at_1.96_sd": float(np.mean(z <= 1.96)) if z.size else None,
        "coverage_stated": float(np.mean(z <= calibration)) if z.size else None,
        "event_tolerance_median_percent": float(np.median(100 * held.loc[valued, "tolerance_c0_r"] /
                                                          held.loc[valued, "c0_r"])) if valued.any() else None,
    }


def censored_check(table: pd.DataFrame, model: BoundaryModel, inputs: Sequence[str]) -> dict | None:
    """Ends censored at the range's top (end_how range): the share the end model places at or
    above the top (c0 max x r) within its uncertainty."""
    rows = table[table["end_how"] == "range"]
    if rows.empty:
        return None
    answers = model.answer(rows[list(inputs)].to_numpy(dtype=float), rows["radius_nm"].to_numpy(),
                           (rows["end_factor"].to_numpy(), np.zeros(len(rows))))
    top = rows["end_c0_r"].to_numpy()
    ok = [a.c0_r is not None and a.c0_r + (a.uncertainty_c0_r or 0.0) >= t for a, t in zip(answers, top)]
    return {"censored": int(len(rows)), "consistent": float(np.mean(ok))}


def fit_boundaries(events: pd.DataFrame, vary: Sequence[str], fixed: Mapping[str, float],
                   settings: FitSettings = FitSettings(), edge_table: pd.DataFrame | None = None
                   ) -> tuple[BoundaryModels, dict, dict[str, np.ndarray], pd.DataFrame]:
    """Fit every boundary with enough events: (models, metrics, arrays to save, the held-out
    answers of every boundary, one row per combination and boundary). edge_table: the patch
    edge's measured shifts (benchmarks/edge_shift.py, resources/edge_shift.csv), or None for
    none (the surfaces then answer as if at r -> infinity at every radius)."""
    started = time.perf_counter()
    inputs = boundary_inputs(vary, fixed)
    if not inputs:
        raise ValueError("the scene varies no group besides c0: a boundary model would be one number per boundary")
    table = boundary_table(events, inputs, fixed)
    if table.empty:
        raise ValueError("no events to fit boundary models on")
    ranges = {name: (float(table[name].min()), float(table[name].max())) for name in inputs}
    models, not_fitted, cv, held_all, entries = {}, {}, {}, [], {}
    shifts = {} if edge_table is None else fit_edge_shifts(edge_table, settings)
    for what in BOUNDARIES:
        rows = rows_of(table, what)
        shift = shifts.get("end" if what == "end" else "onset")
        rows["edge_factor"] = 1.0 if shift is None else shift.factor(
            feature_values(rows, EDGE_COORDINATES, {"pressure_pN_per_nm2": 0.0, "rigidity_ratio": 1.0, **fixed}))[0]
        valued = int(rows["kind"].isin(VALUED[what]).sum())
        if valued < settings.min_events:
            not_fitted[what] = f"{valued} events with a value, at least {settings.min_events} needed"
            continue
        kinds, surfaces, kernels = fit_one(rows, what, inputs, settings)
        held = cross_validate(rows, what, inputs, settings, kernels)
        summary = summarise(held, what)
        calibration = summary["calibration"]
        surfaces = {k: Surface(**{**asdict_surface(s), "calibration": calibration}) for k, s in surfaces.items()}
        surfaces = _share(surfaces)
        models[what] = BoundaryModel(what, kinds, surfaces, summary)
        cv[what] = summary
        held_all.append(held.assign(boundary=what))
        entries[what] = {"kinds": list(kinds.kinds), "surfaces": surfaces_meta(what, surfaces), "cv": summary,
                         "kernels": {k: str(v) for k, v in kernels.items()}}
    shifts = {w: s for w, s in shifts.items() if w in models}
    if "end" in models:
        end_shift = shifts.get("end")
        table["end_factor"] = 1.0 if end_shift is None else end_shift.factor(
            feature_values(table, EDGE_COORDINATES, {"pressure_pN_per_nm2": 0.0, "rigidity_ratio": 1.0, **fixed}))[0]
        check = censored_check(table, models["end"], inputs)
        if check:
            cv["end"]["censored_at_range_top"] = check
    seconds = time.perf_counter() - started
    meta = {"format_version": FORMAT_VERSION, "kind": "boundary", "name": "boundary", "inputs": list(inputs),
            "training_ranges": {k: list(v) for k, v in ranges.items()},
            "fixed": {k: float(v) for k, v in fixed.items()}, "boundaries": entries, "not_fitted": not_fitted,
            "settings": asdict(settings), "events": int(len(events)), "combinations": int(len(table)),
            "edge_shifts": {w: s.slope.meta() for w, s in shifts.items()}}
    result = BoundaryModels(tuple(inputs), ranges, dict(meta["fixed"]), models, not_fitted, meta, shifts)
    metrics = {"model": "boundary", "inputs": list(inputs), "combinations": int(len(table)), "seconds": seconds,
               "settings": asdict(settings), "boundaries": cv, "not_fitted": not_fitted}
    held = pd.concat(held_all, ignore_index=True) if held_all else pd.DataFrame(columns=HELD_COLUMNS + list(inputs))
    metrics["edge_shifts"] = {w: s.slope.meta() | {"points": int(len(s.slope.x))} for w, s in shifts.items()}
    return result, metrics, model_arrays(models, shifts), held


def asdict_surface(s: Surface) -> dict:
    return {f: getattr(s, f) for f in Surface.__dataclass_fields__}


def _share(surfaces: Mapping[str, Surface]) -> dict[str, Surface]:
    """Rebuilt surfaces that were one (pooled) stay one object, so that they are stored once."""
    out, seen = {}, {}
    for kind, s in surfaces.items():
        key = (id(s.alpha), s.calibration)
        out[kind] = seen.setdefault(key, s)
    return out


def classifier_onsets(classifier, table: pd.DataFrame, c0_grid: np.ndarray, fixed: Mapping[str, float]) -> pd.DataFrame:
    """A classifier's omega onset and no-open-shape c0 at each combination's own parameters, read
    as predict reads them (budmap.scan.refined_probabilities on the scene's c0 grid), in c0 r
    (NaN where none)."""
    from budmap import scan
    from budmap.dataset import PHYSICAL_COLUMNS
    from budmap.models.portable import outcome_probabilities

    out = []
    for _, row in table.iterrows():
        point = {**fixed, **{c: float(row[c]) for c in PHYSICAL_COLUMNS if c in row}}

        def evaluate(c0, point=point):
            frame = pd.DataFrame({k: np.full(len(c0), v) for k, v in point.items()})
            frame["c0_per_nm"] = c0
            return outcome_probabilities(classifier, frame)

        c0, proba = scan.refined_probabilities(evaluate, c0_grid, point["radius_nm"])
        onset, gone = scan.classifier_onset(c0, proba).c0_per_nm, scan.no_shape_onset(c0, proba).c0_per_nm
        r = point["radius_nm"]
        out.append({"combo_id": row["combo_id"], "onset_c0_r": np.nan if onset is None else onset * r,
                    "end_c0_r": np.nan if gone is None else gone * r})
    return pd.DataFrame(out)


def compare_with_classifiers(events: pd.DataFrame, held: pd.DataFrame, splits: Mapping[int, str], classifiers,
                             c0_grid: np.ndarray, inputs: Sequence[str], fixed: Mapping[str, float],
                             split: str = "test") -> dict:
    """The boundary models against each classifier on the combinations of one split (the
    classifiers never saw them; the boundary models' answers there are their cross-validated,
    out-of-fold ones), per boundary with a value: median and 90th percentile of the error in
    percent of the event, the share within 1% and 2%, and `leads`: the boundary models are within
    1% at least as often as the best classifier, and their 90th percentile is no worse than any
    classifier's; out["leads"]: the onset's (what predict leads with)."""
    import warnings

    from budmap.models.features import OutsideTrainingRange

    table = boundary_table(events, inputs, fixed)
    ids = {c for c, s in splits.items() if s == split}
    table = table[table["combo_id"].isin(ids)].reset_index(drop=True)
    out = {"split": split, "combinations": int(len(table)), "boundaries": {}}
    valued = table[table["onset_how"].isin(VALUED["onset"]) | table["end_kind"].isin(VALUED["end"])]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OutsideTrainingRange)  # a classifier answers as predict would
        readings = {getattr(m, "name", str(i)): classifier_onsets(m, valued, c0_grid, fixed)
                    for i, m in enumerate(classifiers)}
    for what in ("onset", "end"):
        rows = rows_of(table, what)
        rows = rows[rows["kind"].isin(VALUED[what])]
        if rows.empty or held.empty or what not in set(held["boundary"]):
            continue
        mine = held[held["boundary"] == what].set_index("combo_id")
        entry = {"combinations": int(len(rows))}
        errors = {"boundary": percent(mine.loc[rows["combo_id"], "served_c0_r"].to_numpy(), rows["c0_r"].to_numpy())}
        for name, reading in readings.items():
            theirs = reading.set_index("combo_id").loc[rows["combo_id"], f"{what}_c0_r"].to_numpy()
            errors[name] = percent(theirs, rows["c0_r"].to_numpy())
        for name, e in errors.items():
            entry[name] = error_stats(e)
        others = [entry[n] for n in readings]
        mine_e = entry["boundary"]
        tail = [o["p90_percent"] for o in others if o["p90_percent"] is not None]
        entry["leads"] = bool(others) and mine_e["within_1_percent"] >= max(o["within_1_percent"] for o in others) and (
            mine_e["p90_percent"] is not None and (not tail or mine_e["p90_percent"] <= min(tail)))
        out["boundaries"][what] = entry
    out["leads"] = bool(out["boundaries"].get("onset", {}).get("leads", False))
    return out
