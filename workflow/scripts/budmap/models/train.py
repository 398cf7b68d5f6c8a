"""One model trained end to end on a dataset: split, scale, fit, score, with reference rows.

The workflow scripts and benchmarks/training.py call these; they return the model (io.py
classes, ready to .save) and its metrics dictionary (written as results/{scene}/metrics/*.json).
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pandas as pd
import torch
import xgboost
from sklearn.neighbors import KNeighborsClassifier, KNeighborsRegressor

from budmap.models import metrics, nets
from budmap.models.features import SPLITS, FeatureScaler, converged_rows, labels, profiles
from budmap.models.io import TorchClassifier, TorchRegressor, XGBoostClassifier
from budmap.models.xgb import check_xgb_settings, fit_xgb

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
    """Fit the xgb or nn_classifier of the preset on the train split; score validation and test."""
    if kind not in ("xgb", "nn_classifier"):
        raise ValueError(f"classifier kind must be xgb or nn_classifier, got {kind!r}")
    settings = preset_settings(training, preset)
    model_settings = dict(settings[kind])
    if kind == "nn_classifier":
        nets.check_settings(model_settings, kind)
    else:
        check_xgb_settings(model_settings)
    seed = int(training["seed"])
    rows = converged_rows(frame, features)
    idx = _split(rows)
    scaler = FeatureScaler.fit(rows.iloc[idx["train"]], features)
    x = scaler.transform(rows, warn=False)
    y = labels(rows)
    xt, yt, xv, yv = x[idx["train"]], y[idx["train"]], x[idx["validation"]], y[idx["validation"]]
    started = time.perf_counter()
    meta = {"preset": settings["name"], "settings": model_settings, "seed": seed}
    warnings_ = _class_warnings(yt, yv)
    if kind == "xgb":
        booster = fit_xgb(xt, yt, xv, yv, model_settings, seed, threads)
        best = getattr(booster, "best_iteration", None) if model_settings.get("early_stopping_rounds") else None
        fit_report = {"best_iteration": best, "threads": int(threads)}
        model = XGBoostClassifier("xgb", scaler, booster, meta | {"fit": fit_report})
    else:
        device = nets.pick_device(training.get("device", "auto"))
        torch.manual_seed(seed)
        net = nets.build_mlp(len(features), model_settings["layers"], 1, model_settings.get("activation", "relu"))
        xr, yr = nets.resample_minority(xt, yt, model_settings.get("resample_ratio"), seed)
        bce = torch.nn.BCEWithLogitsLoss()  # sigmoid + binary cross-entropy, fused for stability
        # Monitor validation AUPRC (the paper) or validation loss (monitor: loss; it does not
        # saturate at 1 on a small validation split, so it keeps ranking epochs); the loss where
        # AUPRC is undefined (one class); with no validation rows at all, the train loss.
        xm, ym = (xv, yv) if len(yv) else (xr, yr)
        xm_t = torch.as_tensor(xm, device=device)
        ym_t = torch.as_tensor(ym, dtype=torch.float32, device=device)
        use_auprc = len(np.unique(yv)) == 2 and model_settings.get("monitor", "auprc") == "auprc"

        def score(m: torch.nn.Module) -> float:
            logits = m(xm_t)[:, 0]
            if use_auprc:
                return metrics.auprc(ym, torch.sigmoid(logits).cpu().numpy())
            return float(bce(logits, ym_t))

        report = nets.fit(net, xr, yr, score, model_settings, seed, threads, device, bce, higher_is_better=use_auprc)
        monitor = "validation_auprc" if use_auprc else ("validation_bce" if len(yv) else "train_bce")
        if model_settings.get("monitor", "auprc") == "auprc" and not use_auprc:
            warnings_.append(f"early stopping monitored {monitor}: validation AUPRC is undefined here")
        fit_report = report.to_json() | {"monitor": monitor, "train_rows_after_resampling": int(len(yr))}
        model = TorchClassifier("nn_classifier", scaler, net, meta | {"fit": fit_report})
    seconds = time.perf_counter() - started
    model.meta["train_seconds"] = seconds
    out = _header(kind, features, training, settings, rows, idx, threads)
    out |= {"train_seconds": seconds, "fit": fit_report, "warnings": warnings_}
    for w in warnings_:
        log.warning(w)
    knn = KNeighborsClassifier(n_neighbors=min(int(training["knn_neighbors"]), len(yt))).fit(xt, yt)
    prevalence = float(yt.mean())
    for split in ("validation", "test"):
        xs, ys = x[idx[split]], y[idx[split]]
        out[split] = metrics.classifier_metrics(ys, model.predict_scaled(xs)) if len(ys) else None
    out["reference"] = {
        "no_skill": {s: _cls_or_none(y[idx[s]], np.full(len(idx[s]), prevalence)) for s in ("validation", "test")},
        f"knn_{int(training['knn_neighbors'])}": {
            s: _cls_or_none(y[idx[s]], _omega_proba(knn, x[idx[s]])) for s in ("validation", "test")
        },
    }
    out["no_skill_prevalence"] = prevalence
    return model, out


def _class_warnings(y_train: np.ndarray, y_val: np.ndarray) -> list[str]:
    """Why the scores of this run may mean little (tiny datasets such as the smoke run's)."""
    out = []
    if y_train.sum() == 0 or y_train.sum() == len(y_train):
        out.append(f"the train split holds one class only ({len(y_train)} rows): the classifier learns a constant")
    return out


def _omega_proba(knn: KNeighborsClassifier, x: np.ndarray) -> np.ndarray:
    if len(x) == 0:
        return np.zeros(0)
    if 1 not in knn.classes_:  # fitted on hills only
        return np.zeros(len(x))
    return knn.predict_proba(x)[:, list(knn.classes_).index(1)]


def _cls_or_none(y, score):
    return metrics.classifier_metrics(y, np.asarray(score)) if len(y) else None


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
    if target != "nm" and "radius_nm" not in features:
        raise ValueError(f"regressor target {target!r} scales by radius_nm, which is not a feature: {list(features)}")
    seed = int(training["seed"])
    flat = float(training["flat_height_nm"])
    rows = converged_rows(frame, features, need_profiles=True)
    idx = _split(rows)
    scaler = FeatureScaler.fit(rows.iloc[idx["train"]], features)
    x = scaler.transform(rows, warn=False)
    y = profiles(rows)
    radius = rows["radius_nm"].to_numpy(dtype=float)
    tr, va = idx["train"], idx["validation"]
    transform = nets.TargetTransform.fit(target, y[tr], radius[tr])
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
