"""Each classifier's predicted outcome regions over the solver's own outcomes on the dense slice."""

from __future__ import annotations

from typing import Mapping

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.colors import ListedColormap
from matplotlib.patches import Patch

from budmap.outcomes import OUTCOMES
from budmap.plots.common import axis_label, format_value
from budmap.truth import boundary_band, label_grid, to_grid

OUTCOME_COLOURS = {
    "hill": "#9ecae1",
    "omega": "#de2d26",
    "closed_neck": "#756bb1",
    "no_equilibrium": "#fdae6b",
    "unresolved": "0.85",
}
"""One colour per outcome (budmap.outcomes), shared by the model phase maps."""
LABEL_COLOURS = (OUTCOME_COLOURS["unresolved"], OUTCOME_COLOURS["hill"], OUTCOME_COLOURS["omega"])  # failed, hill, omega
LINE_STYLES = ("-", "--", "-.", ":")
LINE_COLOURS = ("k", "tab:purple", "tab:green", "tab:orange")


def outcome_table(proba) -> pd.DataFrame:
    """A classifier's slice prediction as an outcome table: as given (a DataFrame, one column per
    outcome), or a binary model's P(omega) array read as (hill, omega) = (1 - p, p)."""
    if isinstance(proba, pd.DataFrame):
        return proba
    p = np.asarray(proba, dtype=float)
    return pd.DataFrame({"hill": 1.0 - p, "omega": p})


def solver_outcomes(slice_frame) -> np.ndarray:
    """The solver's outcome of each slice row (old slices without the column: hill, omega or unresolved)."""
    if "outcome" in slice_frame.columns:
        return slice_frame["outcome"].to_numpy(dtype=object)
    converged = slice_frame["converged"].to_numpy(dtype=bool)
    label = slice_frame["label"].fillna("unresolved").to_numpy(dtype=object)
    return np.where(converged, label, "unresolved")


def plot_truth_slice(
    slice_frame,
    probabilities: Mapping[str, object],
    agreements: Mapping[str, Mapping],
    fixed: Mapping[str, float],
    scene_name: str,
    threshold: float,
    band_steps: int,
    preset: str,
):
    """Solver outcomes as coloured cells, the hill/omega boundary band dotted, each classifier's
    predicted outcome regions outlined on top (the most probable outcome; a binary model's at
    p = threshold); agreement over the physical outcomes and on hill/omega points in the legend."""
    tensions, c0, converged, omega = label_grid(slice_frame)
    truth = solver_outcomes(slice_frame)
    codes = to_grid(slice_frame, np.array([OUTCOMES.index(o) for o in truth]))
    fig, ax = plt.subplots(figsize=(10, 7.5), layout="constrained")
    cmap = ListedColormap([OUTCOME_COLOURS[o] for o in OUTCOMES])
    # cells: x = tension, y = c0 (grids are (tension, c0), so transpose)
    ax.pcolormesh(tensions, c0, codes.T, cmap=cmap, vmin=-0.5, vmax=len(OUTCOMES) - 0.5, shading="nearest")
    band = boundary_band(converged, omega, band_steps)
    ti, ci = np.nonzero(band)
    ax.scatter(tensions[ti], c0[ci], marker=".", s=8, color="0.25", zorder=2)
    handles = [Patch(facecolor=OUTCOME_COLOURS[o], label=f"solver: {o.replace('_', ' ')} ({int((truth == o).sum())})")
               for o in OUTCOMES if (truth == o).any()]
    handles.append(plt.Line2D([], [], color="0.25", marker=".", ls="none",
                              label=f"dots: within {band_steps} c0 step(s) of where hill turns to omega ({band.sum()} points)"))
    for k, (name, proba) in enumerate(probabilities.items()):
        table = outcome_table(proba)
        style = dict(colors=LINE_COLOURS[k % 4], linestyles=LINE_STYLES[k % 4], linewidths=2)
        if list(table.columns) == ["hill", "omega"]:
            predicted = to_grid(slice_frame, table["omega"].to_numpy() >= threshold)
        else:
            names = np.asarray(table.columns, dtype=object)[table.to_numpy(dtype=float).argmax(axis=1)]
            predicted = to_grid(slice_frame, np.array([OUTCOMES.index(o) for o in names]))
        # the boundary of every predicted region: where the predicted outcome changes
        for value in np.unique(predicted)[1:]:
            region = (predicted >= value).astype(float)
            ax.contour(tensions, c0, region.T, levels=[0.5], **style)
        a = agreements[name]
        parts = []
        if a.get("overall_outcome") is not None:
            parts.append(f"{100 * a['overall_outcome']:.1f}% of {a['n_physical']} points where the solver found an outcome")
        if a.get("overall") is not None:
            parts.append(f"{100 * a['overall']:.1f}% of its hills and omegas")
        parts.append("no points near the hill/omega edge" if a.get("band") is None
                     else f"{100 * a['band']:.1f}% of the dotted ones")
        handles.append(plt.Line2D([], [], color=LINE_COLOURS[k % 4], ls=LINE_STYLES[k % 4], lw=2,
                                  label=f"{name}: predicted regions; agrees " + ", ".join(parts)))
    ax.legend(handles=handles, loc="upper left", fontsize=8, framealpha=0.9)
    ax.set_xlabel(axis_label("tension_pN_per_nm"))
    ax.set_ylabel(axis_label("c0_per_nm"))
    where = ", ".join(format_value(name, value) for name, value in fixed.items())
    ax.set_title(
        f"Where each classifier puts the outcomes, against the solver's own ({scene_name}), at {where}\n"
        f"{len(tensions)} tensions x {len(c0)} preferred curvatures c0, each solved directly (preset '{preset}')",
        fontsize=10,
    )
    return fig
