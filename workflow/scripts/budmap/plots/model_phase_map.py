"""A classifier's phase map (paper Fig. 5-8, by outcome): the most probable outcome over c0 x
tension at three normalised radii, the confusion matrix over the outcomes and precision-recall
curves per outcome and for the paper's hill/omega problem."""

from __future__ import annotations

from typing import Mapping, Sequence

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.colors import to_rgba
from matplotlib.patches import Patch, Rectangle
from sklearn.metrics import ConfusionMatrixDisplay, PrecisionRecallDisplay

from budmap.config import Scene
from budmap.models.features import converged_rows, outcome_rows
from budmap.models.portable import outcome_probabilities
from budmap.outcomes import OUTCOMES
from budmap.plots.common import (
    axis_label,
    denormalise,
    held_point,
    held_text,
    note,
    value_range,
)
from budmap.plots.truth_slice import OUTCOME_COLOURS
from budmap.truth import omega_given_shape


def plane_frame(scene: Scene, radius_nm: float, held: Mapping[str, float] | None, points: int) -> pd.DataFrame:
    """A points x points grid over c0 x tension (scene ranges) at one radius, every other varied
    parameter at its value in `held` (budmap.plots.common.held_point).

    Carries every physical column (fixed ones from the scene) so any classifier finds its features.
    """
    c0 = np.linspace(*value_range(scene, "c0_per_nm"), points)
    tension = np.linspace(*value_range(scene, "tension_pN_per_nm"), points)
    tt, cc = np.meshgrid(tension, c0)  # rows: c0, columns: tension
    base = {**held_point(scene, held), "radius_nm": float(radius_nm)}
    frame = pd.DataFrame({name: np.full(tt.size, value) for name, value in base.items()})
    frame["tension_pN_per_nm"] = tt.ravel()
    frame["c0_per_nm"] = cc.ravel()
    return frame


def test_scores(classifier, dataset) -> tuple[np.ndarray, pd.DataFrame]:
    """(true outcome, predicted outcome probabilities) on the test split's labelled grid points
    (both empty when the split has none, as in the smoke run). A binary model's table is
    (hill, omega); the dataset's other outcomes are then outcomes it cannot name."""
    rows = outcome_rows(dataset, classifier.features) if "outcome" in dataset.columns else converged_rows(dataset, classifier.features)
    test = rows[rows["split"] == "test"]
    if test.empty:
        return np.zeros(0, dtype=object), pd.DataFrame()
    truth = test["outcome"] if "outcome" in test.columns else test["label"]
    return truth.to_numpy(dtype=object), outcome_probabilities(classifier, test)


def plot_model_phase_map(
    classifier,
    dataset,
    scene: Scene,
    scene_name: str,
    normalised_radii: Sequence[float] = (0.15, 0.4, 0.7),
    held: Mapping[str, float] | None = None,
    threshold: float = 0.5,
    points: int = 80,
):
    """Top row: the most probable outcome (colour, shaded by its probability) at each normalised
    radius, every other varied parameter at its value in `held` (named in the titles), the omega
    boundary P(omega) = threshold outlined. Bottom row, test split: the confusion matrix over the
    outcomes, one-vs-rest precision-recall per outcome, and the paper's hill/omega
    precision-recall (P(omega) given an open shape)."""
    if not 0.0 < threshold < 1.0:
        raise ValueError(f"threshold must lie in (0, 1), got {threshold!r}")
    held = dict(held or {})
    # one held value fits the panel title's line; several get a line of their own
    fixed = ((", " if len(held) < 2 else "\n") + held_text(held)) if held else ""
    fig, axes = plt.subplots(2, 3, figsize=(15, 9.5), layout="constrained")
    seen: set[str] = set()
    for ax, fraction, letter in zip(axes[0], normalised_radii, "ABC"):
        radius = denormalise(fraction, scene, "radius_nm")
        frame = plane_frame(scene, radius, held, points)
        table = outcome_probabilities(classifier, frame)
        names = np.asarray(table.columns, dtype=object)
        top = table.to_numpy(dtype=float)
        best = top.argmax(axis=1)
        seen |= set(names[best])
        rgba = np.array([to_rgba(OUTCOME_COLOURS[names[b]]) for b in best])
        # paler where the model is less sure: alpha from the winning probability (1/k .. 1)
        k = len(names)
        rgba[:, 3] = 0.25 + 0.75 * (top.max(axis=1) - 1.0 / k) / (1.0 - 1.0 / k)
        tension = frame["tension_pN_per_nm"].to_numpy().reshape(points, points)
        c0 = frame["c0_per_nm"].to_numpy().reshape(points, points)
        ax.imshow(rgba.reshape(points, points, 4), origin="lower", aspect="auto", interpolation="nearest",
                  extent=(tension.min(), tension.max(), c0.min(), c0.max()))
        p_omega = table["omega"].to_numpy(dtype=float).reshape(points, points) if "omega" in table else None
        if p_omega is not None and p_omega.min() < threshold <= p_omega.max():
            ax.contour(tension, c0, p_omega, levels=[threshold], colors="k", linewidths=1.5)
        _training_box(ax, classifier, {"radius_nm": radius, **held})
        ax.plot([], [], color="k", label=f"probability of a neck (omega) = {threshold:g}")
        ax.legend(loc="upper left", fontsize=8)
        ax.set_xlabel(axis_label("tension_pN_per_nm"))
        ax.set_ylabel(axis_label("c0_per_nm"))
        ax.set_title(f"{letter}) radius r = {radius:.0f} nm{fixed}", fontsize=9)
    fig.legend(handles=[Patch(facecolor=OUTCOME_COLOURS[o], label=o.replace("_", " ")) for o in OUTCOMES if o in seen],
               loc="outside upper right", fontsize=8,
               title="most probable outcome\n(paler: less sure)\nomega: a bud with a neck\nhill: no neck\n"
                     "closed neck: the bud pinched off\nno equilibrium: pressure\nover 2 x tension / radius")

    truth, table = test_scores(classifier, dataset)
    if len(truth) == 0:
        for ax, letter in zip(axes[1], "DEF"):
            note(ax, f"{letter}) no labelled rows in the test split")
        fig.suptitle(f"Classifier '{classifier.name}', scene '{scene_name}': predicted outcomes (no test rows)")
        return fig
    classes = list(table.columns)
    predicted = np.asarray(classes, dtype=object)[table.to_numpy(dtype=float).argmax(axis=1)]
    labels = classes + sorted(set(truth) - set(classes))  # outcomes the model cannot name: rows only
    ConfusionMatrixDisplay.from_predictions(
        truth, predicted, labels=labels, display_labels=[lab.replace("_", "\n") for lab in labels],
        ax=axes[1, 0], colorbar=True, cmap="Blues",
    )
    axes[1, 0].set_title(f"D) its most probable outcome against the solver's, on the {len(truth)} held-out test points",
                         fontsize=10)
    ax = axes[1, 1]
    drawn = 0
    for name in classes:
        positive = truth == name
        if 0 < positive.sum() < len(truth):
            PrecisionRecallDisplay.from_predictions(
                positive, table[name].to_numpy(), ax=ax, name=f"{name} (n = {positive.sum()})",
                color=OUTCOME_COLOURS[name] if name != "hill" else "tab:blue",
            )
            drawn += 1
    ax.set_title("E) per outcome: how many it finds (recall) against how many it finds right (precision),\n"
                 "held-out test points; AP (average precision) in the legend", fontsize=10)
    if drawn:
        ax.legend(fontsize=7, loc="lower left")
    else:
        note(ax, "the test split holds one outcome only:\nprecision-recall undefined")
    ax.set_xlim(0, 1.02)
    ax.set_ylim(0, 1.02)
    ax = axes[1, 2]
    shape = np.isin(truth, ("hill", "omega"))
    if "hill" in classes and "omega" in classes and 0 < (truth[shape] == "omega").sum() < shape.sum():
        display = PrecisionRecallDisplay.from_predictions(
            truth[shape] == "omega", omega_given_shape(table[shape]), ax=ax, name=classifier.name, plot_chance_level=True
        )
        ax.set_title(f"F) neck or not (the paper's score), test points with a shape: average precision "
                     f"{display.average_precision:.3f}", fontsize=10)
        ax.set_xlabel("recall (omega)")
        ax.set_ylabel("precision (omega)")
    else:
        note(ax, "hill/omega precision-recall undefined:\nthe test split or the model lacks one of them")
        ax.set_title("F) neck or not (the paper's score), test points with a shape", fontsize=10)
    ax.set_xlim(0, 1.02)
    ax.set_ylim(0, 1.02)
    fig.suptitle(f"What the classifier '{classifier.name}' predicts ({scene_name}) over tension and preferred curvature "
                 "c0, and how it scores on held-out test points")
    return fig


def _training_box(ax, classifier, point):
    """Outline the classifier's training ranges in c0 x tension; outside it the map extrapolates.
    The outline is dotted when one of this panel's other values (`point`: radius and the held
    parameters) lies outside them as well."""
    ranges = getattr(classifier, "training_ranges", None)
    if not ranges or "c0_per_nm" not in ranges or "tension_pN_per_nm" not in ranges:
        return
    (c_lo, c_hi), (t_lo, t_hi) = ranges["c0_per_nm"], ranges["tension_pN_per_nm"]
    outside = [name for name, value in point.items()
               if name in ranges and not ranges[name][0] <= value <= ranges[name][1]]
    ax.add_patch(
        Rectangle((t_lo, c_lo), t_hi - t_lo, c_hi - c_lo, fill=False, edgecolor="0.2", lw=1.2,
                  ls=":" if outside else "--", label="training range" + (f" ({', '.join(outside)} outside)" if outside else ""))
    )

