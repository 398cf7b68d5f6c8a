"""Each classifier's predicted boundary over the solver's own labels on the dense slice."""

from __future__ import annotations

from typing import Mapping

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.patches import Patch

from budmap.plots.common import axis_label, format_value
from budmap.truth import boundary_band, label_grid, to_grid

LABEL_COLOURS = ("0.85", "#9ecae1", "#de2d26")  # failed, hill, omega
LINE_STYLES = ("-", "--", "-.", ":")
LINE_COLOURS = ("k", "tab:purple", "tab:green", "tab:orange")


def plot_truth_slice(
    slice_frame,
    probabilities: Mapping[str, np.ndarray],
    agreements: Mapping[str, Mapping],
    fixed: Mapping[str, float],
    scene_name: str,
    threshold: float,
    band_steps: int,
    preset: str,
):
    """Solver labels as coloured cells (failed grey), the boundary band outlined, each
    classifier's p = threshold contour on top; agreement (overall / band) in the legend."""
    tensions, c0, converged, omega = label_grid(slice_frame)
    codes = np.where(converged, np.where(omega, 2, 1), 0)
    fig, ax = plt.subplots(figsize=(10, 7.5), layout="constrained")
    # cells: x = tension, y = c0 (grids are (tension, c0), so transpose)
    ax.pcolormesh(tensions, c0, codes.T, cmap=ListedColormap(LABEL_COLOURS), vmin=-0.5, vmax=2.5, shading="nearest")
    band = boundary_band(converged, omega, band_steps)
    ti, ci = np.nonzero(band)
    ax.scatter(tensions[ti], c0[ci], marker=".", s=8, color="0.25", zorder=2)
    handles = [
        Patch(facecolor=LABEL_COLOURS[2], label=f"solver: omega ({omega.sum()})"),
        Patch(facecolor=LABEL_COLOURS[1], label=f"solver: hill ({(converged & ~omega).sum()})"),
        Patch(facecolor=LABEL_COLOURS[0], label=f"solver: failed ({(~converged).sum()})"),
        plt.Line2D([], [], color="0.25", marker=".", ls="none", label=f"band: within {band_steps} c0 step(s) of the boundary ({band.sum()} points)"),
    ]
    for k, (name, proba) in enumerate(probabilities.items()):
        grid = to_grid(slice_frame, np.asarray(proba, dtype=float))
        style = dict(colors=LINE_COLOURS[k % 4], linestyles=LINE_STYLES[k % 4], linewidths=2)
        if grid.min() < threshold <= grid.max():
            ax.contour(tensions, c0, grid.T, levels=[threshold], **style)
        a = agreements[name]
        band_text = "n/a" if a["band"] is None else f"{100 * a['band']:.1f}%"
        handles.append(
            plt.Line2D([], [], color=LINE_COLOURS[k % 4], ls=LINE_STYLES[k % 4], lw=2,
                       label=f"{name}: p = {threshold:g}; agrees {100 * a['overall']:.1f}% overall, {band_text} in band")
        )
    ax.legend(handles=handles, loc="upper left", fontsize=8, framealpha=0.9)
    ax.set_xlabel(axis_label("tension_pN_per_nm"))
    ax.set_ylabel(axis_label("c0_per_nm"))
    where = ", ".join(format_value(name, value) for name, value in fixed.items())
    ax.set_title(
        f"Classifiers against the solver, scene '{scene_name}': dense slice at {where}\n"
        f"{len(tensions)} tensions x {len(c0)} c0 steps, solved directly with preset '{preset}'",
        fontsize=10,
    )
    return fig
