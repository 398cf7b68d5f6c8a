"""Solver presets: seconds per c0 step against profile error, from the solver benchmark table."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from budmap.plots.common import read_table

BENCHMARK_COLUMNS = ("preset", "seconds_per_step", "max_error_nm", "median_error_nm", "label_agreement", "fraction_converged")


def read_benchmark(path: str | Path) -> pd.DataFrame:
    """The benchmark table (CSV or JSON records), checked for the columns this figure reads."""
    return read_table(path, BENCHMARK_COLUMNS, "solver benchmark")


def plot_speed_accuracy(table: pd.DataFrame, default_preset: str):
    """Log-log: median (filled) and max (hollow) profile error per preset against seconds per step.

    Presets with zero error (the reference the others are measured against) cannot sit on a log
    axis; they are listed in the legend instead of drawn.
    """
    if default_preset not in set(table["preset"]):
        raise ValueError(f"default preset {default_preset!r} not in the benchmark presets {list(table['preset'])}")
    fig, ax = plt.subplots(figsize=(8.5, 6.5), layout="constrained")
    colours = plt.get_cmap("tab10")
    off_axis = []
    for i, row in enumerate(table.itertuples(index=False)):
        colour = colours(i % 10)
        # NaN compares False: a preset with nothing to compare is listed, not drawn
        drawable = row.seconds_per_step > 0 and row.median_error_nm > 0
        # grid points without a shape are mostly past a snap-through, where none exists: not failures
        label = (f"{row.preset}: labels agree {_percent(row.label_agreement, 1)}, "
                 f"{_percent(row.fraction_converged, 0)} of grid points with a shape")
        if not drawable:
            off_axis.append(f"{row.preset} ({row.seconds_per_step:.3g} s/step, error {row.median_error_nm:g} nm)")
            continue
        ax.scatter(row.seconds_per_step, row.median_error_nm, color=colour, s=60, zorder=3, label=label)
        if row.max_error_nm > 0:
            ax.scatter(row.seconds_per_step, row.max_error_nm, facecolors="none", edgecolors=colour, s=60, zorder=3)
            ax.plot([row.seconds_per_step] * 2, [row.median_error_nm, row.max_error_nm], color=colour, lw=1)
        ax.annotate(row.preset, (row.seconds_per_step, row.median_error_nm), xytext=(6, -12), textcoords="offset points")
        if row.preset == default_preset:
            ax.scatter(row.seconds_per_step, row.median_error_nm, marker="*", s=400, facecolors="none",
                       edgecolors="k", linewidths=1.5, zorder=4, label=f"default preset ({default_preset})")
    ax.scatter([], [], color="0.3", label="median profile error")
    ax.scatter([], [], facecolors="none", edgecolors="0.3", label="max profile error")
    if off_axis:
        ax.plot([], [], " ", label="not on log axes: " + "; ".join(off_axis))
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.margins(0.15)  # room for the preset names at the extremes
    ax.set_xlabel("wall time per c0 step (s)")
    ax.set_ylabel("profile error against the reference (nm)")
    ax.set_title("Solver presets: speed against accuracy (benchmarks/solver.py)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    return fig


def _percent(fraction: float, digits: int) -> str:
    return "n/a" if not np.isfinite(fraction) else f"{100 * fraction:.{digits}f}%"
