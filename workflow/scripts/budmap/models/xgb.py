"""The XGBoost omega classifier (the paper's Table 1 as the `paper` preset)."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import xgboost as xgb

XGB_KEYS = (
    "objective",
    "learning_rate",
    "max_depth",
    "min_child_weight",
    "gamma",
    "subsample",
    "colsample_bytree",
    "n_estimators",
    "tree_method",
    "max_bin",
    "early_stopping_rounds",
    "monotone_increasing_in_c0",
)


def scale_pos_weight(y_train: np.ndarray) -> float:
    """Negatives over positives in the train split (the paper's re-weighting of the minority).

    1 when the train split has no omega rows (a tiny smoke dataset): the model then learns a
    constant, which train.py flags in the metrics.
    """
    positives = int(np.sum(y_train == 1))
    return float(np.sum(y_train == 0)) / positives if positives else 1.0


def check_xgb_settings(settings: Mapping) -> None:
    unknown = sorted(set(settings) - set(XGB_KEYS))
    if unknown:
        raise ValueError(f"unknown xgb setting(s) {unknown}; known: {list(XGB_KEYS)}")


def fit_xgb(
    x_train: np.ndarray,
    y_train: np.ndarray,
    x_val: np.ndarray,
    y_val: np.ndarray,
    settings: Mapping,
    seed: int,
    threads: int,
    sample_weight: np.ndarray | None = None,
    c0_columns: tuple[int, ...] = (0,),
) -> xgb.XGBClassifier:
    """Fit on the scaled train split; validation AUPRC (two classes) or log loss (more) drives early
    stopping when it is configured. y: class indices 0..k-1. sample_weight (multi-class) replaces
    the binary scale_pos_weight. c0_columns: the features that grow with c0 (C0_FEATURES)."""
    check_xgb_settings(settings)
    params = dict(settings)
    early = params.pop("early_stopping_rounds", None)
    if params.pop("monotone_increasing_in_c0", False):
        # omega never turns back into a hill as c0 grows along a combination's sweep, so the model
        # may not either: increasing in every feature that grows with c0 makes it so.
        params["monotone_constraints"] = tuple(int(j in c0_columns) for j in range(x_train.shape[1]))
    multiclass = len(np.unique(y_train)) > 2
    if early is not None and len(np.unique(y_val)) < 2 and not multiclass:
        # AUPRC is undefined on a one-class validation split: train the full n_estimators instead.
        early = None
    if sample_weight is None:  # (with class weights given, it would count the minority twice)
        params["scale_pos_weight"] = scale_pos_weight(y_train)
    model = xgb.XGBClassifier(
        **params,
        random_state=seed,
        n_jobs=threads,
        eval_metric="mlogloss" if multiclass else "aucpr",
        early_stopping_rounds=early if len(y_val) else None,
    )
    model.fit(x_train, y_train, sample_weight=sample_weight, eval_set=[(x_val, y_val)] if len(y_val) else None,
              verbose=False)
    return model
