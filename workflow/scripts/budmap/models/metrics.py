"""Scores of the classifiers and the regressor, from scikit-learn's metrics only.

AUPRC is computed as the paper does, auc(recall, precision) on the precision-recall curve, with
average precision beside it. (The two differ: auc() interpolates linearly between curve points,
which flatters a constant scorer: the no-skill row scores (1 + prevalence) / 2 there, but
prevalence in average precision.)
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.spatial.distance import cdist
from sklearn.linear_model import LinearRegression
from sklearn.metrics import (
    accuracy_score,
    auc,
    average_precision_score,
    confusion_matrix,
    f1_score,
    mean_absolute_error,
    precision_recall_curve,
    precision_recall_fscore_support,
    roc_auc_score,
)
from sklearn.neighbors import NearestNeighbors

from budmap.models.features import N_PROFILE_POINTS

CLASSIFIER_KEYS = (
    "n",
    "positives",
    "negatives",
    "auprc",
    "average_precision",
    "roc_auc",
    "f1_at_0.5",
    "confusion_matrix_at_0.5",
)
REGRESSOR_KEYS = (
    "n",
    "mae_nm",
    "normalised_error",
    "normalised_error_median",
    "n_flat_excluded",
    "r2_mae_vs_distance",
    "r2_normalised_vs_distance",
)


def auprc(y_true: np.ndarray, score: np.ndarray) -> float:
    """The paper's AUPRC: trapezoidal area under the precision-recall curve."""
    precision, recall, _ = precision_recall_curve(y_true, score)
    return float(auc(recall, precision))


def classifier_metrics(y_true: np.ndarray, score: np.ndarray) -> dict:
    """Ranking metrics (null when the split holds one class only) and threshold-0.5 metrics."""
    y_true = np.asarray(y_true).astype(int)
    score = np.asarray(score, dtype=float)
    positives = int(y_true.sum())
    out: dict = {"n": int(len(y_true)), "positives": positives, "negatives": int(len(y_true) - positives)}
    both = 0 < positives < len(y_true)
    out["auprc"] = auprc(y_true, score) if both else None
    out["average_precision"] = float(average_precision_score(y_true, score)) if both else None
    out["roc_auc"] = float(roc_auc_score(y_true, score)) if both else None
    predicted = (score >= 0.5).astype(int)
    out["f1_at_0.5"] = float(f1_score(y_true, predicted, zero_division=0.0))
    # rows: true not-omega / omega; columns: predicted not-omega / omega
    out["confusion_matrix_at_0.5"] = confusion_matrix(y_true, predicted, labels=[0, 1]).tolist()
    return out


def normalised_errors(true: np.ndarray, pred: np.ndarray, flat_height_nm: float) -> np.ndarray:
    """The paper's normalised error per curve (section 2.5.1); NaN for flat true curves.

    Both curves are divided by the true curve's maximum r and maximum |z|; the error is the mean,
    over the predicted points, of the smallest Euclidean distance to a true point. A true curve
    whose maximum |z| is below flat_height_nm has no height to scale by and gets NaN.
    """
    n = N_PROFILE_POINTS
    errors = np.full(len(true), np.nan)
    for i, (t, p) in enumerate(zip(true, pred)):
        r_max, z_max = np.max(np.abs(t[:n])), np.max(np.abs(t[n:]))
        if z_max < flat_height_nm or r_max <= 0:
            continue
        t_pts = np.column_stack([t[:n] / r_max, t[n:] / z_max])
        p_pts = np.column_stack([p[:n] / r_max, p[n:] / z_max])
        errors[i] = cdist(p_pts, t_pts).min(axis=1).mean()  # scipy: no per-call input checks
    return errors


def nearest_train_distance(x_train_scaled: np.ndarray, x_scaled: np.ndarray) -> np.ndarray:
    """L1 distance in [0, 1]-scaled feature space to the nearest training point."""
    nn = NearestNeighbors(n_neighbors=1, metric="manhattan").fit(x_train_scaled)
    return nn.kneighbors(x_scaled)[0][:, 0]


def _r2(x: np.ndarray, y: np.ndarray) -> float | None:
    keep = np.isfinite(y)
    if keep.sum() < 3:
        return None
    fit = LinearRegression().fit(x[keep, None], y[keep])
    return float(fit.score(x[keep, None], y[keep]))


def per_curve_errors(true: np.ndarray, pred: np.ndarray, flat_height_nm: float) -> tuple[np.ndarray, np.ndarray]:
    """(MAE over each curve's 100 coordinates in nm, normalised error of each curve)."""
    if len(true) == 0:
        return np.zeros(0), np.zeros(0)
    mae = mean_absolute_error(true.T, pred.T, multioutput="raw_values")  # one value per curve
    return mae, normalised_errors(true, pred, flat_height_nm)


def regressor_metrics(
    true: np.ndarray, pred: np.ndarray, distance: np.ndarray, flat_height_nm: float, _errors=None
) -> dict:
    """MAE (nm, over the 100 coordinates), the normalised error, and R^2 of each against distance."""
    if len(true) == 0:
        return {key: None for key in REGRESSOR_KEYS} | {"n": 0}
    per_curve_mae, norm = _errors if _errors is not None else per_curve_errors(true, pred, flat_height_nm)
    finite = np.isfinite(norm)
    return {
        "n": int(len(true)),
        "mae_nm": float(mean_absolute_error(true, pred)),
        "normalised_error": float(norm[finite].mean()) if finite.any() else None,
        # the mean is dominated by the lowest hills (a 1 nm miss on a 0.1 nm hill scores 10)
        "normalised_error_median": float(np.median(norm[finite])) if finite.any() else None,
        "n_flat_excluded": int((~finite).sum()),
        "r2_mae_vs_distance": _r2(distance, per_curve_mae),
        "r2_normalised_vs_distance": _r2(distance, norm),
    }


def regressor_metrics_by_class(
    true: np.ndarray, pred: np.ndarray, distance: np.ndarray, label: np.ndarray, flat_height_nm: float
) -> dict:
    """All rows, then omega rows and hill rows alone."""
    label = np.asarray(label).astype(str)
    mae, norm = per_curve_errors(true, pred, flat_height_nm)
    out = {"all": regressor_metrics(true, pred, distance, flat_height_nm, (mae, norm))}
    for cls in ("omega", "hill"):
        keep = label == cls
        out[cls] = regressor_metrics(true[keep], pred[keep], distance[keep], flat_height_nm, (mae[keep], norm[keep]))
    return out


OUTCOME_KEYS = ("n", "classes", "accuracy", "per_class", "confusion_matrix", "binary_hill_omega")


def outcome_metrics(y_true: np.ndarray, proba: np.ndarray, classes: Sequence[str]) -> dict:
    """Multi-class scores of outcome probabilities (n, len(classes)); y_true: class indices.

    Per class: precision and recall of the most probable class, one-vs-rest AUPRC (the paper's
    trapezoid) and average precision (null where the split lacks the class or has only it); the
    confusion matrix (rows true, columns predicted, in `classes` order). binary_hill_omega: the
    paper's binary scores on the rows whose truth is hill or omega, scored by
    P(omega) / (P(hill) + P(omega)), the omega probability given an open shape.
    """
    y_true = np.asarray(y_true, dtype=int)
    proba = np.asarray(proba, dtype=float)
    k = len(classes)
    predicted = proba.argmax(axis=1) if len(proba) else np.zeros(0, dtype=int)
    precision, recall, _, support = precision_recall_fscore_support(
        y_true, predicted, labels=list(range(k)), zero_division=0.0
    )
    per_class = {}
    for i, name in enumerate(classes):
        positive = y_true == i
        both = 0 < positive.sum() < len(y_true)
        per_class[name] = {
            "n": int(support[i]),
            "precision": float(precision[i]),
            "recall": float(recall[i]) if support[i] else None,
            "auprc": auprc(positive, proba[:, i]) if both else None,
            "average_precision": float(average_precision_score(positive, proba[:, i])) if both else None,
        }
    out = {
        "n": int(len(y_true)),
        "classes": list(classes),
        "accuracy": float(accuracy_score(y_true, predicted)) if len(y_true) else None,
        "per_class": per_class,
        "confusion_matrix": confusion_matrix(y_true, predicted, labels=list(range(k))).tolist(),
    }
    if "hill" in classes and "omega" in classes:
        h, o = list(classes).index("hill"), list(classes).index("omega")
        shape = (y_true == h) | (y_true == o)
        p_shape = proba[shape, h] + proba[shape, o]
        p_omega = np.divide(proba[shape, o], p_shape, out=np.full(int(shape.sum()), 0.5), where=p_shape > 0)
        out["binary_hill_omega"] = classifier_metrics(y_true[shape] == o, p_omega) if shape.any() else None
    else:
        out["binary_hill_omega"] = None
    return out
