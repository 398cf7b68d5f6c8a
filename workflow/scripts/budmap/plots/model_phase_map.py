"""A classifier's phase map (paper Fig. 5-8): predicted omega region over c0 x tension at three
normalised radii, the confusion matrix at the threshold and the precision-recall curve."""

from __future__ import annotations

from typing import Sequence

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.patches import Rectangle
from sklearn.metrics import ConfusionMatrixDisplay, PrecisionRecallDisplay

from budmap.config import Scene
from budmap.models.features import converged_rows, labels
from budmap.plots.common import (
    axis_label,
    denormalise,
    format_value,
    fourth_parameter,
    note,
    scene_point,
    value_range,
)


def plane_frame(scene: Scene, radius_nm: float, fourth_value: float | None, points: int) -> pd.DataFrame:
    """A points x points grid over c0 x tension (scene ranges) at one radius and fourth value.

    Carries every physical column (fixed ones from the scene) so any classifier finds its features.
    """
    fourth = fourth_parameter(scene)
    c0 = np.linspace(*value_range(scene, "c0_per_nm"), points)
    tension = np.linspace(*value_range(scene, "tension_pN_per_nm"), points)
    tt, cc = np.meshgrid(tension, c0)  # rows: c0, columns: tension
    base = scene_point(scene, radius_nm=radius_nm)
    if fourth is not None:
        if fourth_value is None:
            raise ValueError(f"scene varies {fourth}: a value for it is needed")
        base[fourth] = float(fourth_value)
    frame = pd.DataFrame({name: np.full(tt.size, value) for name, value in base.items()})
    frame["tension_pN_per_nm"] = tt.ravel()
    frame["c0_per_nm"] = cc.ravel()
    return frame


def test_scores(classifier, dataset) -> tuple[np.ndarray, np.ndarray]:
    """(true omega, predicted omega probability) on the converged rows of the test split
    (both empty when the split has none, as in the smoke run)."""
    rows = converged_rows(dataset, classifier.features)
    test = rows[rows["split"] == "test"]
    if test.empty:
        return np.zeros(0, dtype=bool), np.zeros(0)
    return labels(test).astype(bool), np.asarray(classifier.predict_proba(test), dtype=float)


def plot_model_phase_map(
    classifier,
    dataset,
    scene: Scene,
    scene_name: str,
    normalised_radii: Sequence[float] = (0.15, 0.4, 0.7),
    fourth_value: float | None = None,
    threshold: float = 0.5,
    points: int = 80,
):
    """Top row: omega probability (colour) and predicted omega region (p >= threshold, hatched with
    its boundary) at each normalised radius. Bottom row: test-split confusion matrix, PR curve."""
    if not 0.0 < threshold < 1.0:
        raise ValueError(f"threshold must lie in (0, 1), got {threshold!r}")
    fourth = fourth_parameter(scene)
    fig, axes = plt.subplots(2, 3, figsize=(15, 9.5), layout="constrained")
    cmap = plt.get_cmap("RdYlBu_r")
    mesh = None
    for ax, fraction, letter in zip(axes[0], normalised_radii, "ABC"):
        radius = denormalise(fraction, scene, "radius_nm")
        frame = plane_frame(scene, radius, fourth_value, points)
        proba = np.asarray(classifier.predict_proba(frame), dtype=float).reshape(points, points)
        tension = frame["tension_pN_per_nm"].to_numpy().reshape(points, points)
        c0 = frame["c0_per_nm"].to_numpy().reshape(points, points)
        mesh = ax.pcolormesh(tension, c0, proba, cmap=cmap, vmin=0.0, vmax=1.0, shading="auto", rasterized=True)
        if proba.min() < threshold <= proba.max():
            ax.contourf(tension, c0, proba, levels=[threshold, 1.0], colors="none", hatches=["//"])
            ax.contour(tension, c0, proba, levels=[threshold], colors="k", linewidths=1.5)
        _training_box(ax, classifier, radius, fourth, fourth_value)
        ax.plot([], [], color="k", label=f"boundary p = {threshold:g}")
        ax.fill([], [], facecolor="none", hatch="//", edgecolor="k", label="predicted omega")
        ax.legend(loc="upper left", fontsize=8)
        ax.set_xlabel(axis_label("tension_pN_per_nm"))
        ax.set_ylabel(axis_label("c0_per_nm"))
        fixed = f", {format_value(fourth, fourth_value)}" if fourth else ""
        ax.set_title(f"{letter}) normalised radius {fraction:g}: r = {radius:.0f} nm{fixed}", fontsize=9)
    bar = fig.colorbar(mesh, ax=axes[0].tolist(), shrink=0.9)
    bar.set_label("predicted omega probability")

    y_true, y_score = test_scores(classifier, dataset)
    if len(y_true) == 0:
        for ax, letter in zip(axes[1], "DEF"):
            note(ax, f"{letter}) no converged rows in the test split")
        fig.suptitle(f"Classifier '{classifier.name}', scene '{scene_name}': predicted omega region (no test rows)")
        return fig
    ConfusionMatrixDisplay.from_predictions(
        y_true, y_score >= threshold, labels=[False, True], display_labels=["hill", "omega"],
        ax=axes[1, 0], colorbar=True, cmap="Blues",
    )
    axes[1, 0].set_title(f"D) confusion matrix, test split, threshold {threshold:g} (n = {len(y_true)})", fontsize=10)
    ax = axes[1, 1]
    if y_true.any():
        display = PrecisionRecallDisplay.from_predictions(
            y_true, y_score, ax=ax, name=classifier.name, plot_chance_level=True
        )
        ax.set_title(f"E) precision-recall, test split: area (AP) = {display.average_precision:.3f}", fontsize=10)
        ax.set_xlabel("recall (omega)")
        ax.set_ylabel("precision (omega)")
    else:
        note(ax, "no omega in the test split:\nprecision-recall undefined")
        ax.set_title("E) precision-recall, test split", fontsize=10)
    ax.set_xlim(0, 1.02)
    ax.set_ylim(0, 1.02)
    _score_histogram(axes[1, 2], y_true, y_score, threshold)
    fig.suptitle(f"Classifier '{classifier.name}', scene '{scene_name}': predicted omega region and test performance")
    return fig


def _score_histogram(ax, y_true, y_score, threshold):
    # how separated the classes are: the threshold's neighbourhood is where D changes
    bins = np.linspace(0, 1, 26)
    ax.hist(y_score[~y_true], bins=bins, alpha=0.6, label=f"hill (n = {(~y_true).sum()})", color="tab:blue")
    ax.hist(y_score[y_true], bins=bins, alpha=0.6, label=f"omega (n = {y_true.sum()})", color="tab:red")
    ax.axvline(threshold, color="k", linestyle="--", label=f"threshold {threshold:g}")
    ax.set_yscale("log")
    ax.set_xlabel("predicted omega probability")
    ax.set_ylabel("test rows")
    ax.set_title("F) predicted probability by true class, test split", fontsize=10)
    ax.legend(fontsize=8)


def _training_box(ax, classifier, radius_nm, fourth, fourth_value):
    """Outline the classifier's training ranges in c0 x tension; outside it the map extrapolates.
    The outline is dotted when this panel's radius or fourth value lies outside them as well."""
    ranges = getattr(classifier, "training_ranges", None)
    if not ranges or "c0_per_nm" not in ranges or "tension_pN_per_nm" not in ranges:
        return
    (c_lo, c_hi), (t_lo, t_hi) = ranges["c0_per_nm"], ranges["tension_pN_per_nm"]
    inside = all(
        lo <= value <= hi
        for name, value in (("radius_nm", radius_nm), (fourth, fourth_value))
        if name in ranges and value is not None
        for lo, hi in [ranges[name]]
    )
    ax.add_patch(
        Rectangle((t_lo, c_lo), t_hi - t_lo, c_hi - c_lo, fill=False, edgecolor="0.2", lw=1.2,
                  ls="--" if inside else ":", label="training range" + ("" if inside else " (radius/4th outside)"))
    )

