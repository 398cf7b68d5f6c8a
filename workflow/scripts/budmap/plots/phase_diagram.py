"""The phase diagram at any radius: c0 against tension at the radii the config names, from the
boundary models (budmap.boundary: the omega onset, the end of the open shapes and a window's close,
with their 95% intervals), every parameter besides tension and radius held, and the solver's
located events of the combinations nearest in the groups drawn at the same groups."""

from __future__ import annotations

from typing import Mapping, Sequence

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from budmap import groups
from budmap.config import Scene
from budmap.plots.common import axis_label, held_point, held_text, note

NEAR = 0.03
"""A combination is drawn on a panel when, at its own L, its other groups lie within this fraction
of their span over the combinations with a shape of the panel's (the groups besides L change along the tension axis where a
pressure is held: P / 2L = p r / (2 tension))."""


def diagram_lines(boundary, point: Mapping[str, float], radius_nm: float, points: int) -> dict:
    """Along the tensions whose groups the boundary models were fitted on, at `radius_nm` and the
    other parameters of `point`: {tension, values (the inputs), inside, and per boundary c0, low,
    high (1/nm; NaN where no value)}."""
    lo, hi = boundary.training_ranges["log10_tension_group"]
    kappa = float(point.get("kappa_pN_nm", 320.0))
    tension = 10.0 ** np.linspace(lo, hi, points) * kappa / radius_nm**2
    frame = pd.DataFrame({k: np.full(points, v, dtype=float) for k, v in point.items()})
    frame["radius_nm"], frame["tension_pN_per_nm"] = radius_nm, tension
    values = boundary.values(frame)
    inside = np.array([not boundary.outside(v[None, :]) for v in values])
    if {"pressure_pN_per_nm2", "tension_pN_per_nm"} <= set(frame.columns):
        inside &= ~groups.past_laplace_bound(frame["pressure_pN_per_nm2"], tension, radius_nm, kappa,
                                             frame.get("rigidity_ratio", 1.0), frame.get("gaussian_modulus_step", 0.0))
    out = {"tension": tension, "values": values, "inside": inside}
    for what, answers in boundary.answer(frame).items():
        c0 = np.array([np.nan if a.c0_per_nm is None else a.c0_per_nm for a in answers])
        u = np.array([0.0 if a.uncertainty_per_nm is None else a.uncertainty_per_nm for a in answers])
        c0[~inside] = np.nan
        out[what] = (c0, np.clip(c0 - u, 0.0, None), c0 + u)
    return out


def nearest_events(table: pd.DataFrame, boundary, path: np.ndarray) -> np.ndarray:
    """Rows of a boundaries table (budmap.events.boundaries, with the inputs as columns) at the
    panel's groups: L inside the path's span, and every other input within NEAR of its fitted
    range of the path's value at the row's own L (path: (n, d) inputs along the tension axis,
    log10 L first among them in increasing order)."""
    inputs = list(boundary.inputs)
    if len(path) == 0 or table.empty or "log10_tension_group" not in inputs:
        return np.zeros(len(table), dtype=bool)
    j = inputs.index("log10_tension_group")
    logL = table["log10_tension_group"].to_numpy(dtype=float)
    order = np.argsort(path[:, j])
    keep = (logL >= path[order[0], j]) & (logL <= path[order[-1], j])
    # the spans of the combinations with a shape (past the Laplace bound P / 2L reaches 14)
    shaped = table["end_how"].to_numpy() != "no_equilibrium" if "end_how" in table else np.ones(len(table), bool)
    for k, name in enumerate(inputs):
        if k == j:
            continue
        column = table[name].to_numpy(dtype=float)
        span = np.ptp(column[shaped]) if shaped.any() else np.ptp(column)
        expected = np.interp(logL, path[order, j], path[order, k])
        keep &= np.abs(column - expected) <= NEAR * max(span, 1e-12)
    return keep


def plot_phase_diagram(boundary, events: pd.DataFrame, scene: Scene, scene_name: str,
                       held: Mapping[str, float] | None, radii_nm: Sequence[float], points: int = 200):
    """One panel per radius: hill below the onset, omega between the onset and the end of the open
    shapes (or the window's close), no open shape above the end, each line with its 95% band;
    the solver's located onsets and ends of the combinations nearest in the groups, at their own
    L (tension L kappa / r^2 at the panel's radius) and c0 r (c0 r / r)."""
    from budmap.events import boundaries

    held = dict(held or {})
    base = {k: v for k, v in held_point(scene, held).items() if k != "radius_nm"}
    table = boundaries(events)
    for name, value in scene.fixed.items():
        if name not in table.columns:
            table[name] = value
    if len(table):
        values = boundary.values(table)
        for j, name in enumerate(boundary.inputs):
            table[name] = values[:, j]
    fig, axes = plt.subplots(1, len(radii_nm), figsize=(5.2 * len(radii_nm), 4.8), layout="constrained", squeeze=False)
    for ax, radius in zip(axes[0], radii_nm):
        lines = diagram_lines(boundary, base, float(radius), points)
        t = lines["tension"]
        onset = lines.get("onset")
        end = lines.get("end")
        close = lines.get("close")
        top = np.nanmax([np.nanmax(v[2]) if v is not None and np.isfinite(v[2]).any() else np.nan
                         for v in (onset, end)] + [0.0]) * 1.15 or 1.0
        if end is not None:
            ax.fill_between(t, end[0], top, where=np.isfinite(end[0]), color="0.85", label="no open shape")
        if onset is not None:
            ceiling = end[0] if end is not None else np.full_like(t, top)
            if close is not None:
                ceiling = np.where(np.isfinite(close[0]), close[0], ceiling)
            ax.fill_between(t, onset[0], ceiling, where=np.isfinite(onset[0]) & np.isfinite(ceiling),
                            color="tab:orange", alpha=0.25, label="omega")
        for what, colour, words in (("onset", "tab:blue", "omega onset"), ("end", "k", "open shapes end"),
                                    ("close", "tab:green", "window closes")):
            line = lines.get(what)
            if line is None or not np.isfinite(line[0]).any():
                continue
            ax.plot(t, line[0], color=colour, lw=1.4, label=f"{words} (boundary model)")
            ax.fill_between(t, line[1], line[2], color=colour, alpha=0.25, lw=0)
        near = nearest_events(table, boundary, lines["values"][lines["inside"]]) if len(table) else np.zeros(0, bool)
        kappa = float(base.get("kappa_pN_nm", 320.0))
        for what, marker, colour in (("onset", "o", "tab:blue"), ("end", "s", "k")):
            if not len(table):
                break
            rows = table[near & table[f"{what}_c0_r"].notna().to_numpy() & ~table[f"{what}_how"].isin(["range"]).to_numpy()]
            if rows.empty:
                continue
            L = groups.tension_group(rows["tension_pN_per_nm"], rows["radius_nm"], rows["kappa_pN_nm"])
            ax.scatter(L * kappa / radius**2, rows[f"{what}_c0_r"] / radius, marker=marker, s=18, facecolors="none",
                       edgecolors=colour, linewidths=0.8, label=f"solver's {what}, {len(rows)} nearest combinations")
        if not lines["inside"].any():
            ax.set_xlim(t[0], t[-1])
            note(ax, f"r = {radius:g} nm: no tension here has its groups inside the fitted ranges"
                 + (f" at {held_text(held)}" if held else ""))
            continue
        ax.set_xscale("log")
        ax.set_xlim(t[lines["inside"]][0], t[lines["inside"]][-1])
        ax.set_ylim(0, top)
        ax.set_xlabel(axis_label("tension_pN_per_nm"))
        ax.set_ylabel(axis_label("c0_per_nm"))
        ax.set_title(f"r = {radius:g} nm", fontsize=10)
        ax.legend(loc="upper left", fontsize=7, framealpha=0.85)
    where = f", {held_text(held)}" if held else ""
    fig.suptitle(f"Phase diagram at any radius, scene '{scene_name}'{where}: the boundary models (bands: 95%) "
                 "and the solver's events at the same groups", fontsize=10)
    return fig
