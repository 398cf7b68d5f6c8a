"""`budmap infer`'s figure: the observed points (with their noise) over the best solver contour and
every shape of the consistent set, each point's distance to the best shape in noise units below it
(so that a miss shows as a miss), and the set's pairwise scatter, zoomed to the set (the scene's
range edges dashed where they fall inside the view). Reads budmap.inverse_report's plain records."""

from __future__ import annotations

import textwrap
from itertools import combinations
from pathlib import Path

import numpy as np

from budmap.plots.common import axis_label, note, plt

MISS_SIGMAS = 2.0
"""Points further than this many sigma from the best shape are drawn as misses."""


def plot_fit(result, fit: dict, path: str | Path, truth: dict | None = None, title: str = "") -> None:
    obs, names = result.observed, list(result.scene.names)
    sigma = fit["sigma_nm"]
    members = result.members
    best = result.reported.best
    pairs = list(combinations(range(len(names)), 2))
    ncol = 3
    nrow = max(2, int(np.ceil(len(pairs) / ncol)))
    fig = plt.figure(figsize=(5.5 + 3.0 * ncol, max(5.5, 2.9 * nrow)), layout="constrained")
    grid = fig.add_gridspec(nrow, 1 + ncol, width_ratios=[1.9] + [1.0] * ncol)
    left = grid[:, 0].subgridspec(2, 1, height_ratios=[3.0, 1.0])
    ax = fig.add_subplot(left[0])
    r_lim = obs.r_nm.max() * 1.15 + 5 * sigma
    alpha = float(np.clip(3.0 / max(1, len(members)) ** 0.5, 0.05, 0.6))
    for m in members:
        keep = m.r_nm <= r_lim
        ax.plot(m.r_nm[keep], m.z_nm[keep] + m.offset_nm, color="tab:blue", alpha=alpha, lw=0.6)
    if members:
        ax.plot([], [], color="tab:blue", lw=0.8, label=f"every shape that fits ({len(members)} solver shapes)")
    if best is not None:
        keep = best.r_nm <= r_lim
        verdict = "best fit" if members else "closest shape (does not fit)"
        ax.plot(best.r_nm[keep], best.z_nm[keep] + best.offset_nm, color="k", lw=1.0,
                label=f"{verdict}: {best.label}, rms distance {best.rms_nm:.2f} nm")
    miss = np.zeros(obs.n, bool) if best is None else np.abs(best.distance_sigma) > MISS_SIGMAS
    ax.errorbar(obs.r_nm[~miss], obs.z_nm[~miss], xerr=sigma, yerr=sigma, fmt=".", color="tab:red", ms=3, lw=0.5,
                label=f"traced points ({obs.n}; bars: the noise, ±{sigma:.3g} nm)")
    if miss.any():
        ax.errorbar(obs.r_nm[miss], obs.z_nm[miss], xerr=sigma, yerr=sigma, fmt="o", mfc="none", color="darkred",
                    ms=5, lw=0.5, label=f"points over {MISS_SIGMAS:g}× the noise from the best fit ({int(miss.sum())})")
    ax.set_aspect("equal")
    ax.set_xlabel("distance from the axis r (nm)")
    ax.set_ylabel("height z (nm)")
    handles, labels = ax.get_legend_handles_labels()  # drawn below the distances: over the profile it hid points
    ax.set_title((title + "\n" if title else "") + textwrap.fill(headline(fit), 70), fontsize=8)
    res = fig.add_subplot(left[1])
    if best is not None:
        along = _arc_position(best, obs)
        res.axhspan(-MISS_SIGMAS, MISS_SIGMAS, color="0.9", lw=0)
        res.axhline(0.0, color="k", lw=0.6)
        res.plot(along, best.distance_sigma, ".", color="tab:red", ms=4)
        res.plot(along[miss], best.distance_sigma[miss], "o", mfc="none", color="darkred", ms=6)
        res.set_ylabel("distance to best fit\n(in noise units, σ)", fontsize=7)
        res.set_xlabel("position along the best fit, from its top (nm)", fontsize=7)
        res.tick_params(labelsize=7)
    else:
        note(res, "no shape solved")
    res.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, -0.45), fontsize=7)
    vals = np.array([[m.values[n] for n in names] for m in members]) if members else np.zeros((0, len(names)))
    lo, hi = result.scene.low, result.scene.high
    for idx, (i, j) in enumerate(pairs):
        a = fig.add_subplot(grid[idx // ncol, 1 + idx % ncol])
        if not members:
            note(a, "no parameter set fits")
            continue
        colours = np.where([m.label == "omega" for m in members], "tab:orange", "tab:blue")
        a.scatter(vals[:, i], vals[:, j], s=6, c=colours, alpha=0.6, linewidths=0)
        b = best.values
        a.plot(b[names[i]], b[names[j]], "k+", ms=9, label="best fit")
        if truth is not None and names[i] in truth and names[j] in truth:
            a.plot(truth[names[i]], truth[names[j]], "x", color="tab:red", ms=9, mew=2, label="truth")
        # zoomed to the set (and the truth), padded; the scene's range edges drawn where they show
        for k, setter, line in ((i, a.set_xlim, a.axvline), (j, a.set_ylim, a.axhline)):
            shown = [vals[:, k].min(), vals[:, k].max(), b[names[k]]]
            if truth is not None and names[k] in truth:
                shown.append(truth[names[k]])
            lo_k, hi_k = min(shown), max(shown)
            pad = max(0.1 * (hi_k - lo_k), 0.01 * (hi[k] - lo[k]))
            setter(max(lo[k] - pad, lo_k - pad), min(hi[k] + pad, hi_k + pad))
            for edge in (lo[k], hi[k]):
                if lo_k - pad <= edge <= hi_k + pad:
                    line(edge, color="0.5", lw=0.8, ls="--")
        a.set_xlabel(axis_label(names[i], short=True), fontsize=8)
        a.set_ylabel(axis_label(names[j], short=True), fontsize=8)
        a.tick_params(labelsize=7)
        if idx == 0:
            a.legend(fontsize=7, title="blue: hill (no neck)\norange: omega (a neck)\ndashed: the scene's range",
                     title_fontsize=7)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=130)
    plt.close(fig)


def headline(fit: dict) -> str:
    """The figure's title: how many parameter sets fit, at which noise, and whether that is the
    noise given."""
    sigma = fit["sigma_nm"]
    given = fit.get("sigma_given_nm")
    at = f"σ = {sigma:.3g} nm"
    if given is not None and abs(given - sigma) > 1e-12 * sigma:
        at += f" (the noise these points need; σ = {given:.3g} nm was given and nothing fits there)"
    elif given is None:
        at += " (estimated from the points)"
    if fit["consistent"]:
        return f"{fit['n_consistent']} parameter sets fit the points within the noise, {at}"
    if fit.get("flat_profile"):
        return "the profile is too flat to tell any parameter: nothing is claimed"
    return f"no parameter set of the scene fits the points within the noise, {at}"


def _arc_position(best, obs) -> np.ndarray:
    """Each observed point's nearest point on the best contour, as arc length from its top (nm)."""
    r, z = best.r_nm, best.z_nm + best.offset_nm
    s = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(r), np.diff(z)))])
    d2 = (obs.r_nm[:, None] - r[None, :]) ** 2 + (obs.z_nm[:, None] - z[None, :]) ** 2
    return s[np.argmin(d2, axis=1)]
