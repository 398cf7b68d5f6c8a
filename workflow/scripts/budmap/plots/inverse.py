"""`budmap infer`'s figure: the observed points over the best solver contour and the contours of the
consistent set (nm, equal aspect), and the set's pairwise scatter, zoomed to the set (the scene's
range edges dashed where they fall inside the view)."""

from __future__ import annotations

from itertools import combinations
from pathlib import Path

import numpy as np

from budmap.plots.common import axis_label, note, plt


def plot_fit(result, fit: dict, path: str | Path, truth: dict | None = None, title: str = "") -> None:
    search = result.search
    obs, names = search.obs, list(search.space.names)
    members = result.members
    best = search.best()
    pairs = list(combinations(range(len(names)), 2))
    ncol = 3
    nrow = int(np.ceil(len(pairs) / ncol))
    fig = plt.figure(figsize=(5.5 + 3.0 * ncol, max(4.5, 2.9 * nrow)), layout="constrained")
    grid = fig.add_gridspec(nrow, 1 + ncol, width_ratios=[1.9] + [1.0] * ncol)
    ax = fig.add_subplot(grid[:, 0])
    r_lim = obs.r_nm.max() * 1.15 + 5 * obs.sigma_nm
    for m in members:
        keep = m.r_nm <= r_lim
        ax.plot(m.r_nm[keep], m.z_nm[keep] + m.offset_nm, color="tab:blue", alpha=max(0.03, 1.0 / max(1, len(members)) ** 0.5),
                lw=2.5, solid_capstyle="round")
    if members:
        ax.plot([], [], color="tab:blue", alpha=0.5, lw=2.5, label=f"consistent set ({len(members)} solver shapes)")
    if best is not None:
        keep = best.r_nm <= r_lim
        verdict = "best" if members else "closest (not consistent)"
        ax.plot(best.r_nm[keep], best.z_nm[keep] + best.offset_nm, color="k", lw=1.0,
                label=f"{verdict}: {best.label}, branch {fit.get('branch')}, rms {best.rms_nm:.2f} nm")
    ax.plot(obs.r_nm, obs.z_nm, ".", color="tab:red", ms=3, label=f"observed ({obs.n} points, σ = {obs.sigma_nm:g} nm)")
    ax.set_aspect("equal")
    ax.set_xlabel("r (nm)")
    ax.set_ylabel("z (nm)")
    ax.legend(loc="upper right", fontsize=7)
    ax.set_title((title + "\n" if title else "") + (fit.get("message", "")[:90]), fontsize=8)
    vals = np.array([[m.params.as_dict()[n] for n in names] for m in members]) if members else np.zeros((0, len(names)))
    lo, hi = search.space.low, search.space.high
    for idx, (i, j) in enumerate(pairs):
        a = fig.add_subplot(grid[idx // ncol, 1 + idx % ncol])
        if not members:
            note(a, "no consistent set")
            continue
        colours = np.where([m.label == "omega" for m in members], "tab:orange", "tab:blue")
        a.scatter(vals[:, i], vals[:, j], s=6, c=colours, alpha=0.6, linewidths=0)
        b = best.params.as_dict()
        a.plot(b[names[i]], b[names[j]], "k+", ms=9, label="best")
        if truth is not None and names[i] in truth and names[j] in truth:
            a.plot(truth[names[i]], truth[names[j]], "x", color="tab:red", ms=9, mew=2, label="truth")
        # zoomed to the set (and the truth), padded; the scene's range edges drawn where they show
        for k, setter, line in ((i, a.set_xlim, a.axvline), (j, a.set_ylim, a.axhline)):
            shown = [vals[:, k].min(), vals[:, k].max(), b[names[k]]]
            if truth is not None and names[k] in truth:
                shown.append(truth[names[k]])
            left, right = min(shown), max(shown)
            pad = max(0.1 * (right - left), 0.01 * (hi[k] - lo[k]))
            setter(max(lo[k] - pad, left - pad), min(hi[k] + pad, right + pad))
            for edge in (lo[k], hi[k]):
                if left - pad <= edge <= right + pad:
                    line(edge, color="0.5", lw=0.8, ls="--")
        a.set_xlabel(axis_label(names[i], short=True), fontsize=8)
        a.set_ylabel(axis_label(names[j], short=True), fontsize=8)
        a.tick_params(labelsize=7)
        if idx == 0:
            a.legend(fontsize=7, title="blue hill, orange omega", title_fontsize=7)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=130)
    plt.close(fig)
