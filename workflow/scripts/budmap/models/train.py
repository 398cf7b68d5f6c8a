"""One model trained end to end on a dataset: split, scale, fit, score, with reference rows.

The workflow scripts and benchmarks/training.py call these; they return the model (io.py
classes, ready to .save) and its metrics dictionary (written as results/{scene}/metrics/*.json).
"""

from __future__ import annotations

import json
import logging
import time
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pandas as pd
import torch
import xgboost
from sklearn.neighbors import KNeighborsClassifier, KNeighborsRegressor
from sklearn.utils.class_weight import compute_sample_weight

from budmap.groups import C0_FEATURES, GROUP_FEATURES
from budmap.models import metrics, nets
from budmap.models.features import (
    SPLITS,
    FeatureScaler,
    OutsideTrainingRange,
    TargetTransform,
    converged_rows,
    feature_inputs,
    laplace_rule,
    outcome_codes,
    outcome_rows,
    past_bound,
    profiles,
    with_rule,
)
from budmap.models.io import TorchClassifier, TorchRegressor, XGBoostClassifier
from budmap.models.xgb import check_xgb_settings, fit_xgb
from budmap.outcomes import PHYSICAL_OUTCOMES

log = logging.getLogger(__name__)


def preset_settings(training: Mapping, preset: str | None = None) -> dict:
    """The named (or configured) preset's settings: {xgb, nn_classifier, regressors}."""
    name = preset or training["preset"]
    if name not in training["presets"]:
        raise ValueError(f"training preset {name!r} not in {list(training['presets'])}")
    return dict(training["presets"][name]) | {"name": name}


def _split(rows: pd.DataFrame) -> dict[str, np.ndarray]:
    return {s: np.flatnonzero(rows["split"].to_numpy() == s) for s in SPLITS}


def _header(model: str, features: Sequence[str], training: Mapping, preset: Mapping, rows, idx, threads) -> dict:
    return {
        "model": model,
        "preset": preset["name"],
        "features": list(features),
        "seed": int(training["seed"]),
        "threads": int(threads),
        "rows": {s: int(len(i)) for s, i in idx.items()},
        "combinations": {s: int(rows["combo_id"].iloc[i].nunique()) for s, i in idx.items()},
        "versions": {"xgboost": xgboost.__version__, "torch": torch.__version__},
    }


def train_classifier(
    frame: pd.DataFrame, features: Sequence[str], kind: str, training: Mapping, threads: int, preset: str | None = None
) -> tuple[XGBoostClassifier | TorchClassifier, dict]:
    """Fit the xgb or nn_classifier of the preset on the train split's labelled grid points (every
    physical outcome, budmap.outcomes); score validation and test per class and, as the paper
    does, hill against omega.

    The classes are the physical outcomes the train split holds, in budmap.outcomes order. Each
    class is weighted by the inverse of its train share (the paper's omega re-weighting,
    generalised), so the rare outcomes count: sample weights for XGBoost, class weights in the
    torch cross-entropy (which replace the minority resampling).
    """
    if kind not in ("xgb", "nn_classifier"):
        raise ValueError(f"classifier kind must be xgb or nn_classifier, got {kind!r}")
    settings = preset_settings(training, preset)
    model_settings = dict(settings[kind])
    if kind == "nn_classifier":
        nets.check_settings(model_settings, kind)
    else:
        check_xgb_settings(model_settings)
    seed = int(training["seed"])
    rows = outcome_rows(frame, features)
    # no_equilibrium past the Laplace bound is decided by the rule (budmap.groups), never learnt:
    # the model trains on the other rows and is scored with the rule in front of it
    rule = laplace_rule(rows)
    fired = past_bound(rows, rule)
    contradicted = rows.loc[fired & (rows["outcome"] != "no_equilibrium").to_numpy()]
    learn = rows[~fired].reset_index(drop=True)
    idx = _split(learn)
    present = set(learn["outcome"].iloc[idx["train"]])
    classes = tuple(c for c in PHYSICAL_OUTCOMES if c in present)
    if len(classes) < 2:
        if not classes:
            raise ValueError("every grid point of the train split lies past the Laplace bound (pressure above 2 tension / "
                             "radius, budmap.groups.past_laplace_bound): nothing to classify; widen the tension or radius "
                             "range, or lower the pressure")
        raise ValueError(f"the train split holds one outcome only ({classes[0]!r}) below the Laplace bound: "
                         "nothing to classify")
    scaler = FeatureScaler.fit(learn.iloc[idx["train"]], features)
    x = scaler.transform(learn, warn=False)
    # validation/test rows of an outcome the train split lacks cannot be predicted: scored as missed
    y = outcome_codes(learn, classes)
    unseen = learn["outcome"].map({c: i for i, c in enumerate(classes)}).isna().to_numpy()
    warnings_ = _class_warnings(classes, learn, unseen)
    if len(contradicted):
        warnings_.append("the Laplace rule (budmap.groups.past_laplace_bound) says no_equilibrium on "
                         f"{len(contradicted)} grid point(s) of {contradicted['combo_id'].nunique()} combination(s) "
                         f"where the solver found {sorted(set(contradicted['outcome']))}: scored as the rule's errors")
    keep = {s: i[~unseen[i]] for s, i in idx.items()}
    xt, yt, xv, yv = x[keep["train"]], y[keep["train"]], x[keep["validation"]], y[keep["validation"]]
    weights = compute_sample_weight("balanced", yt)
    started = time.perf_counter()
    meta = {"preset": settings["name"], "settings": model_settings, "seed": seed, "classes": list(classes)}
    if rule is not None:
        meta["laplace_rule"] = rule
    if kind == "xgb":
        if model_settings.get("monotone_increasing_in_c0") and classes != ("hill", "omega"):
            warnings_.append("monotone_increasing_in_c0 not applied: the outcome is not monotone in c0 "
                             "(omega gives way to closed_neck as c0 grows)")
            model_settings = model_settings | {"monotone_increasing_in_c0": False}
        c0_columns = tuple(j for j, name in enumerate(features) if name in C0_FEATURES)
        booster = fit_xgb(xt, yt, xv, yv, model_settings, seed, threads, sample_weight=weights, c0_columns=c0_columns)
        best = getattr(booster, "best_iteration", None) if model_settings.get("early_stopping_rounds") else None
        fit_report = {"best_iteration": best, "threads": int(threads)}
        model = XGBoostClassifier("xgb", scaler, booster, meta | {"fit": fit_report})
    else:
        device = nets.pick_device(training.get("device", "auto"))
        torch.manual_seed(seed)
        net = nets.build_mlp(len(features), model_settings["layers"], len(classes), model_settings.get("activation", "relu"))
        class_weight = torch.as_tensor(
            len(yt) / (len(classes) * np.bincount(yt, minlength=len(classes))), dtype=torch.float32, device=device)
        loss = torch.nn.CrossEntropyLoss(weight=class_weight)  # softmax + cross-entropy, fused for stability
        # Monitor the validation macro AUPRC (one-vs-rest, the paper's AUPRC per class) or the
        # validation loss (monitor: loss); the loss where the validation split has one class or
        # none (then the train loss). monitor: none runs the whole schedule and keeps its last
        # epoch, recording the validation loss: a split of a few combinations can favour an
        # early, underfit epoch (docs/models.md).
        xm, ym = (xv, yv) if len(yv) else (xt, yt)
        xm_t = torch.as_tensor(xm, device=device)
        ym_t = torch.as_tensor(ym, dtype=torch.long, device=device)
        wanted = model_settings.get("monitor", "auprc")
        use_auprc = len(np.unique(yv)) >= 2 and wanted == "auprc"

        def score(m: torch.nn.Module) -> float:
            logits = m(xm_t)
            if use_auprc:
                proba = torch.softmax(logits, dim=1).cpu().numpy()
                return float(np.mean([metrics.auprc(ym == i, proba[:, i]) for i in np.unique(ym)]))
            return float(loss(logits, ym_t))

        report = nets.fit(net, xt, yt, score, model_settings, seed, threads, device, loss, higher_is_better=use_auprc,
                          select_best=wanted != "none")
        monitor = "validation_macro_auprc" if use_auprc else ("validation_cross_entropy" if len(yv) else "train_cross_entropy")
        if wanted == "none":
            monitor = f"none (last epoch kept; {monitor} recorded)"
        if wanted == "auprc" and not use_auprc:
            warnings_.append(f"early stopping monitored {monitor}: validation AUPRC is undefined here")
        if model_settings.get("resample_ratio") is not None:
            warnings_.append("resample_ratio not applied: class weights in the cross-entropy balance the outcomes")
        fit_report = report.to_json() | {"monitor": monitor}
        model = TorchClassifier("nn_classifier", scaler, net, meta | {"fit": fit_report})
    seconds = time.perf_counter() - started
    model.meta["train_seconds"] = seconds
    # scores over every labelled grid point, the rule's included, in the served classes
    served = model.classes
    all_idx = _split(rows)
    y_all = outcome_codes(rows, served)
    unseen_all = rows["outcome"].map({c: i for i, c in enumerate(served)}).isna().to_numpy()
    out = _header(kind, features, training, settings, rows, all_idx, threads)
    out |= {"classes": list(served), "learned_classes": list(classes), "train_seconds": seconds, "fit": fit_report,
            "warnings": warnings_}
    out["laplace_rule"] = None if rule is None else rule | {
        "grid_points": int(fired.sum()), "combinations": int(rows.loc[fired, "combo_id"].nunique()),
        "contradicted_grid_points": int(len(contradicted)),
        "no_equilibrium_left_to_the_model": int(((rows["outcome"] == "no_equilibrium").to_numpy() & ~fired).sum())}
    out["outcome_counts"] = {s: rows["outcome"].iloc[i].value_counts().to_dict() for s, i in all_idx.items()}
    for w in warnings_:
        log.warning(w)
    knn = KNeighborsClassifier(n_neighbors=min(int(training["knn_neighbors"]), len(yt))).fit(xt, yt)
    prior = np.bincount(yt, minlength=len(classes)) / len(yt)
    x_rows = np.zeros((len(rows), x.shape[1]), dtype=np.float32)
    x_rows[~fired] = x

    def served_proba(learned: np.ndarray, i: np.ndarray) -> np.ndarray:
        """Learned-class probabilities of rows i (every row; those past the bound ignored) with the rule."""
        return learned if rule is None else with_rule(learned[~fired[i]], fired[i], classes, served)

    for split in ("validation", "test"):
        i = all_idx[split]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", OutsideTrainingRange)
            proba = model.predict_outcome_proba(rows.iloc[i]) if len(i) else np.zeros((0, len(served)))
        out[split] = _scores(y_all, unseen_all, i, proba, served)
    out["reference"] = {
        "no_skill": {s: _scores(y_all, unseen_all, all_idx[s], served_proba(np.tile(prior, (len(all_idx[s]), 1)), all_idx[s]),
                                served) for s in ("validation", "test")},
        f"knn_{int(training['knn_neighbors'])}": {
            s: _scores(y_all, unseen_all, all_idx[s],
                       served_proba(_knn_proba(knn, x_rows[all_idx[s]], len(classes)), all_idx[s]), served)
            for s in ("validation", "test")
        },
    }
    out["no_skill_prior"] = dict(zip(classes, map(float, prior)))
    return model, out


def _scores(y: np.ndarray, unseen: np.ndarray, i: np.ndarray, proba: np.ndarray, classes) -> dict | None:
    """Outcome metrics of one split (rows of an outcome the model does not know are left out
    and counted: no class of the model can be right there)."""
    if not len(i):
        return None
    known = ~unseen[i]
    return metrics.outcome_metrics(y[i][known], proba[known], classes) | {"n_unknown_outcome": int((~known).sum())}


def _class_warnings(classes: Sequence[str], rows: pd.DataFrame, unseen: np.ndarray) -> list[str]:
    """Why the scores of this run may mean little (tiny datasets such as the smoke run's)."""
    out = []
    missing = [c for c in PHYSICAL_OUTCOMES if c not in classes]
    if "omega" in missing or "hill" in missing:
        out.append(f"the train split holds no {' or '.join(c for c in ('hill', 'omega') if c in missing)} rows "
                   f"(one class of the paper's hill/omega problem only): classes {list(classes)}")
    if unseen.any():
        out.append(f"{int(unseen.sum())} validation/test rows have an outcome the train split lacks "
                   f"({sorted(set(rows['outcome'][unseen]))}): scored as unknown")
    return out


def _knn_proba(knn: KNeighborsClassifier, x: np.ndarray, k: int) -> np.ndarray:
    out = np.zeros((len(x), k))
    if len(x):
        out[:, knn.classes_] = knn.predict_proba(x)
    return out


def train_regressor(
    frame: pd.DataFrame, features: Sequence[str], variant: str, training: Mapping, threads: int, preset: str | None = None
) -> tuple[TorchRegressor, dict]:
    """Fit the preset's regressor `variant` (e.g. paper) on the train split; score validation and test."""
    settings = preset_settings(training, preset)
    if variant not in settings["regressors"]:
        raise ValueError(f"regressor {variant!r} not in preset {settings['name']!r}: {list(settings['regressors'])}")
    model_settings = dict(settings["regressors"][variant])
    nets.check_settings(model_settings, f"regressor {variant}")
    target = model_settings.get("target", "nm")
    if target != "nm" and "radius_nm" not in feature_inputs(features):
        raise ValueError(f"regressor target {target!r} scales by radius_nm, which no feature reads: {list(features)}")
    if target == "nm" and "radius_nm" not in features and any(f in GROUP_FEATURES for f in features):
        raise ValueError(f"regressor target 'nm' (coordinates in nm) cannot be learned from the groups {list(features)}: "
                         "they hold no length; give it the physical parameters (training.features: raw) or "
                         "target radius_standardised")
    seed = int(training["seed"])
    flat = float(training["flat_height_nm"])
    rows = converged_rows(frame, features, need_profiles=True)
    idx = _split(rows)
    scaler = FeatureScaler.fit(rows.iloc[idx["train"]], features)
    x = scaler.transform(rows, warn=False)
    y = profiles(rows)
    radius = rows["radius_nm"].to_numpy(dtype=float)
    tr, va = idx["train"], idx["validation"]
    transform = TargetTransform.fit(target, y[tr], radius[tr])
    y_net = transform.forward(y, radius)
    device = nets.pick_device(training.get("device", "auto"))
    torch.manual_seed(seed)
    net = nets.build_mlp(len(features), model_settings["layers"], y.shape[1], model_settings.get("activation", "relu"))
    loss_fn = nets.LOSSES[model_settings.get("loss", "mae")]()
    # Monitor the loss on the validation split (the paper: lowest validation MAE); the train
    # split's when there is no validation split (a tiny smoke dataset).
    monitored = va if len(va) else tr
    xv_t = torch.as_tensor(x[monitored], device=device)
    yv_t = torch.as_tensor(y_net[monitored], device=device)

    def score(m: torch.nn.Module) -> float:
        return float(loss_fn(m(xv_t), yv_t))

    started = time.perf_counter()
    report = nets.fit(net, x[tr], y_net[tr], score, model_settings, seed, threads, device, loss_fn, higher_is_better=False)
    seconds = time.perf_counter() - started
    fit_report = report.to_json() | {"monitor": "validation_loss" if len(va) else "train_loss"}
    meta = {"preset": settings["name"], "settings": model_settings, "seed": seed, "fit": fit_report, "train_seconds": seconds}
    model = TorchRegressor(f"regressor_{variant}", scaler, net, transform, meta)
    out = _header(f"regressor_{variant}", features, training, settings, rows, idx, threads)
    out |= {"train_seconds": seconds, "fit": fit_report, "flat_height_nm": flat}
    k = int(training["knn_neighbors"])
    knn = KNeighborsRegressor(n_neighbors=min(k, len(tr))).fit(x[tr], y[tr])
    label = rows["label"].to_numpy()
    out["reference"] = {f"knn_{k}": {}}
    for split in ("validation", "test"):
        i = idx[split]
        dist = metrics.nearest_train_distance(x[tr], x[i]) if len(i) else np.zeros(0)
        pred = model.predict_flat(x[i], radius[i]) if len(i) else np.zeros((0, y.shape[1]))
        out[split] = metrics.regressor_metrics_by_class(y[i], pred, dist, label[i], flat)
        knn_pred = knn.predict(x[i]) if len(i) else np.zeros((0, y.shape[1]))
        out["reference"][f"knn_{k}"][split] = metrics.regressor_metrics_by_class(y[i], knn_pred, dist, label[i], flat)
    return model, out


def write_metrics(scores: Mapping, path, scene: str) -> None:
    """results/{scene}/metrics/{model}.json: plain JSON, keys in a stable order."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"scene": scene, **scores}, indent=2, allow_nan=False) + "\n")
