"""Whole-run tiers: wall time against what their models answer, from benchmarks/tiers.py's table."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from budmap.plots.common import read_table

TIER_COLUMNS = ("tier", "scene", "wall_s", "agreement_physical", "agreement_band", "shape_error_nm",
                "onset_within_1_step")

PANELS = (
    ("agreement_physical", "truth-slice agreement,\nevery physical outcome", True),
    ("agreement_band", "truth-slice agreement,\nomega boundary band", True),
    ("shape_error_nm", "regressor shape error (nm)", False),
    ("onset_within_1_step", "onsets within one c0 step,\npaper's combinations", True),
)


def read_tiers(path: str | Path) -> pd.DataFrame:
    """The tier table, checked for the columns this figure reads."""
    return read_table(path, TIER_COLUMNS, "tier benchmark")


def plot_tiers(table: pd.DataFrame):
    """One panel per accuracy column against the tier's wall time, a line per scene; tiers named."""
    fig, axes = plt.subplots(1, len(PANELS), figsize=(16, 4.6), layout="constrained")
    markers = dict(zip(sorted(table["scene"].unique()), "os^Dv"))
    for ax, (column, label, fraction) in zip(axes, PANELS):
        for i, (scene, rows) in enumerate(table.sort_values("wall_s").groupby("scene", sort=True)):
            y = rows[column].to_numpy(dtype=float) * (100 if fraction else 1)
            ax.plot(rows["wall_s"], y, marker=markers[scene], label=scene)
            for x, value, tier in zip(rows["wall_s"], y, rows["tier"]):
                if i == 0 and np.isfinite(x) and np.isfinite(value):  # tiers named once, on the first scene's line
                    ax.annotate(tier, (x, value), xytext=(4, 4), textcoords="offset points", fontsize=8)
        ax.set_xlabel("wall time of the whole run (s)")
        ax.set_ylabel(label + (" (%)" if fraction else ""))
        ax.grid(True, alpha=0.3)
        ax.margins(0.15)
    axes[0].legend(title="scene", fontsize=8)
    jobs = ", ".join(f"-j{j}" for j in sorted(table["jobs"].unique())) if "jobs" in table.columns else ""
    fig.suptitle(f"Tiers: speed against accuracy, each run on a fresh clone ({jobs}), scored against the "
                 "reference run's solver truth (benchmarks/tiers.py)")
    return fig
