"""A shape regressor's errors on the test split (paper Fig. 9).

Errors are the models' own (budmap.models.metrics): MAE over the 100 coordinates (nm) and the
paper's normalised error; distance is L1 in the regressor's [0, 1]-scaled feature space to the
nearest training row. R^2 values come from metrics.regressor_metrics, so they match the JSON.
"""

from __future__ import annotations

from dataclasses import dataclass

import matplotlib.pyplot as plt
import numpy as np
from sklearn.metrics import mean_absolute_error

from budmap.models import metrics
from budmap.models.features import N_PROFILE_POINTS, converged_rows, profiles
from budmap.plots.common import note

METRICS = (("mae", "MAE (nm)", "tab:green"), ("normalised", "normalised error", "tab:blue"))


@dataclass
class TestErrors:
    """Per test curve: true and predicted (n, 100) profiles, class, both errors, distance."""

    true: np.ndarray
    pred: np.ndarray
    label: np.ndarray
    mae: np.ndarray
    normalised: np.ndarray
    distance: np.ndarray
    summary: dict


def test_errors(regressor, dataset, flat_height_nm: float) -> TestErrors | None:
    """None when the test split has no converged row (the smoke run)."""
    rows = converged_rows(dataset, regressor.features, need_profiles=True)
    train = rows["split"].to_numpy() == "train"
    test = rows["split"].to_numpy() == "test"
    if not test.any():
        return None
    x = regressor.scaler.transform(rows, warn=False)
    true = profiles(rows)[test]
    r_pred, z_pred = regressor.predict_profiles(rows[test])
    pred = np.hstack([r_pred, z_pred])
    distance = metrics.nearest_train_distance(x[train], x[test])
    label = rows["label"].to_numpy()[test].astype(str)
    # per curve: columns of the transposed arrays are curves
    mae = mean_absolute_error(true.T, pred.T, multioutput="raw_values")
    normalised = metrics.normalised_errors(true, pred, flat_height_nm)
    summary = metrics.regressor_metrics_by_class(true, pred, distance, label, flat_height_nm)
    return TestErrors(true, pred, label, mae, normalised, distance, summary)


def plot_regression_errors(regressor, dataset, scene_name: str, flat_height_nm: float):
    e = test_errors(regressor, dataset, flat_height_nm)
    if e is None:
        fig, ax = plt.subplots(figsize=(8, 4), layout="constrained")
        note(ax, f"regressor '{regressor.name}', scene '{scene_name}':\nno converged rows in the test split, no errors to show")
        return fig
    fig, axes = plt.subplots(3, 4, figsize=(17, 12.5), layout="constrained")
    r2_keys = {"mae": "r2_mae_vs_distance", "normalised": "r2_normalised_vs_distance"}
    for j, (key, title, colour) in enumerate(METRICS):
        err = getattr(e, key)
        ax = axes[0, j]
        for cls, marker in (("hill", "."), ("omega", "x")):
            keep = (e.label == cls) & np.isfinite(err)
            ax.scatter(e.distance[keep], err[keep], marker=marker, s=12, alpha=0.6, label=f"{cls} (n = {keep.sum()})")
        finite = np.isfinite(err)
        r2 = e.summary["all"][r2_keys[key]]
        if r2 is not None:
            slope, intercept = np.polyfit(e.distance[finite], err[finite], 1)
            xs = np.linspace(e.distance.min(), e.distance.max(), 2)
            ax.plot(xs, slope * xs + intercept, color=colour, lw=2, label=f"linear fit, R² = {r2:.3f}")
        ax.set_xlabel("L1 distance to nearest training point (scaled features)")
        ax.set_ylabel(title)
        ax.set_title(f"A) {title} against distance", fontsize=10)
        ax.legend(fontsize=8)

        ax = axes[0, 2 + j]
        finite_err = err[np.isfinite(err)]
        bins = np.linspace(finite_err.min(), finite_err.max(), 31) if finite_err.size else 10
        for cls in ("hill", "omega"):
            values = err[(e.label == cls) & np.isfinite(err)]
            if values.size:
                ax.hist(values, bins=bins, alpha=0.6, density=True, label=f"{cls}: mean {values.mean():.3g} (n = {values.size})")
        ax.set_yscale("log")  # the tails (the worst curves) are the point of this panel
        ax.set_xlabel(title)
        ax.set_ylabel("density")
        ax.set_title(f"A) distribution of {title} by class", fontsize=10)
        ax.legend(fontsize=8)

    for row, which in ((1, "worst"), (2, "mean")):
        col = 0
        for key, title, colour in METRICS:
            err = getattr(e, key)
            for cls in ("omega", "hill"):
                ax = axes[row, col]
                col += 1
                pick = _pick(err, e.label == cls, which)
                panel = "B" if which == "worst" else "C"
                if pick is None:
                    note(ax, f"no {cls} curve with a {title} in the test split")
                    continue
                n = N_PROFILE_POINTS
                ax.plot(e.true[pick, :n], e.true[pick, n:], color="k", lw=2, label="solver (true)")
                ax.plot(e.pred[pick, :n], e.pred[pick, n:], color=colour, ls="--", marker=".", ms=4, label="regressor")
                ax.set_xlabel("r (nm)")
                ax.set_ylabel("z (nm)")
                what = "largest" if which == "worst" else "closest to mean"
                ax.set_title(f"{panel}) {cls}, {what} {title}: {err[pick]:.3g}", fontsize=9)
                ax.legend(fontsize=7)
    fig.suptitle(
        f"Shape regressor '{regressor.name}', scene '{scene_name}': test-split errors "
        f"(MAE {e.summary['all']['mae_nm']:.3g} nm over {len(e.mae)} curves)"
    )
    return fig


def _pick(err: np.ndarray, keep: np.ndarray, which: str) -> int | None:
    """Index of the worst curve, or of the curve whose error lies closest to the class mean."""
    keep = keep & np.isfinite(err)
    if not keep.any():
        return None
    idx = np.flatnonzero(keep)
    if which == "worst":
        return int(idx[np.argmax(err[idx])])
    return int(idx[np.argmin(np.abs(err[idx] - err[idx].mean()))])
