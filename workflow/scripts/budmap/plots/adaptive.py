"""Where an adaptive scene's rounds went, and which parameters drive the boundary (Sobol' indices)."""

from __future__ import annotations

from itertools import combinations

import numpy as np
import pandas as pd

from budmap.config import Scene
from budmap.plots.common import axis_label, plt


def lines_with_boundary(dataset: pd.DataFrame) -> pd.Series:
    """Per combo_id: does its primary converged c0 line hold both labels (a boundary crossed)?"""
    rows = dataset[dataset["primary"].astype(bool) & dataset["converged"].astype(bool)]
    both = rows.groupby("combo_id")["label"].nunique() >= 2
    return both.reindex(dataset["combo_id"].unique(), fill_value=False)


def plot_rounds(scene: Scene, samples: pd.DataFrame, dataset: pd.DataFrame):
    """One panel per pair of varied parameters, the combinations coloured by round (filled:
    their solved line crosses the omega boundary); a last panel, per round, the share of its
    new lines that cross it."""
    names = list(scene.vary)
    pairs = list(combinations(names, 2)) or [(names[0], names[0])]
    crossing = lines_with_boundary(dataset)
    rounds = sorted(samples["round"].unique())
    colours = plt.get_cmap("viridis")(np.linspace(0, 1, max(len(rounds), 2)))
    n = len(pairs) + 1
    cols = min(n, 3)
    fig, axes = plt.subplots(-(-n // cols), cols, figsize=(4.2 * cols, 3.8 * -(-n // cols)), squeeze=False)
    flat = axes.ravel()
    for ax, (x, y) in zip(flat, pairs):
        for k, colour in zip(rounds, colours):
            part = samples[samples["round"] == k]
            hit = part["combo_id"].map(crossing).fillna(False).to_numpy(dtype=bool)
            label = "initial design" if k == 0 else f"round {k}"
            ax.scatter(part.loc[hit, x], part.loc[hit, y], s=22, color=colour, label=f"{label} ({len(part)})")
            ax.scatter(part.loc[~hit, x], part.loc[~hit, y], s=22, facecolors="none", edgecolors=colour)
        ax.set_xlabel(axis_label(x))
        ax.set_ylabel(axis_label(y))
    flat[0].legend(fontsize=7, loc="best", title="filled: line crosses the boundary", title_fontsize=7)
    ax = flat[len(pairs)]
    share = [float(samples.loc[samples["round"] == k, "combo_id"].map(crossing).fillna(False).mean()) for k in rounds]
    ax.bar([str(k) for k in rounds], share, color=colours[: len(rounds)])
    ax.set_xlabel("round (0 = initial design)")
    ax.set_ylabel("share of its lines with hill and omega")
    ax.set_ylim(0, 1)
    for extra in flat[n:]:
        extra.set_visible(False)
    fig.suptitle(f"{scene.name}: where each round's combinations went")
    fig.tight_layout()
    return fig


def plot_sensitivity(table: pd.DataFrame, scene_name: str):
    """Per quantity, first-order and total Sobol' index of each parameter, per classifier, with
    95% bootstrap intervals."""
    quantities = list(dict.fromkeys(table["quantity"]))
    titles = {"omega_probability": "omega probability", "onset_c0_per_nm": "onset c0 (lowest c0 with omega)"}
    fig, axes = plt.subplots(1, len(quantities), figsize=(5.5 * len(quantities), 3.8), squeeze=False)
    for ax, q in zip(axes[0], quantities):
        part = table[table["quantity"] == q]
        params = list(dict.fromkeys(part["parameter"]))
        models = list(dict.fromkeys(part["model"]))
        width = 0.8 / (2 * len(models))
        x = np.arange(len(params))
        for m_i, model in enumerate(models):
            rows = part[part["model"] == model].set_index("parameter").loc[params]
            for j, (index, hatch) in enumerate((("first_order", None), ("total", "//"))):
                offset = (2 * m_i + j - len(models) + 0.5) * width
                err = np.vstack([rows[index] - rows[f"{index}_low"], rows[f"{index}_high"] - rows[index]]).clip(0)
                ax.bar(x + offset, rows[index], width, yerr=err, capsize=2, color=f"C{m_i}", hatch=hatch,
                       alpha=0.9 if j == 0 else 0.5, label=f"{model} {'first order' if j == 0 else 'total'}")
        ax.set_xticks(x, [axis_label(p, short=True) for p in params], fontsize=8)
        ax.set_ylabel("Sobol' index")
        ax.set_ylim(min(0.0, float(part["first_order_low"].min())), 1.05)
        ax.axhline(0, color="k", lw=0.5)
        title = titles.get(q, q)
        censored = part["censored_fraction"].dropna()
        if len(censored):
            title += f"\n(lines without omega, counted at the top c0: {censored.max():.0%})"
        ax.set_title(title, fontsize=9)
        ax.legend(fontsize=7)
    fig.suptitle(f"{scene_name}: which parameters drive the omega boundary (on the classifiers)")
    fig.tight_layout()
    return fig
