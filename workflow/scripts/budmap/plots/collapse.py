"""The scale symmetry as a result: the solver's omega onset and end of the open shapes of every
combination, in the groups (budmap.groups) instead of the physical parameters. Combinations at
different radii with the same groups fall on the same points; what spread remains in c0 r at one
L is the scene's third group (the colour), not the radius."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from budmap import groups, scan
from budmap.config import Scene

PARAMETERS = ("tension_pN_per_nm", "radius_nm", "kappa_pN_nm", "pressure_pN_per_nm2", "rigidity_ratio",
              "gaussian_modulus_step")


def third_group(scene: Scene) -> tuple[str, str] | None:
    """(name, axis label) of the group besides L and c0 r that the scene varies, or None: the
    pressure as the Laplace bound's fraction P / 2L, the rigidity ratio, the Gaussian-modulus step."""
    if "pressure_pN_per_nm2" in scene.vary:
        return "laplace_fraction", r"$P/2L = p\,r/(2\lambda)$, pressure over the Laplace bound"
    if "rigidity_ratio" in scene.vary:
        return "rigidity_ratio", r"rigidity ratio $\delta$ (patch / membrane)"
    if "gaussian_modulus_step" in scene.vary:
        return "gaussian_modulus_step", r"Gaussian modulus step ($\kappa$)"
    return None


def _with_groups(table: pd.DataFrame, scene: Scene) -> pd.DataFrame:
    """Every physical parameter (the scene's fixed values where the table lacks one), and the
    groups L (tension_group) and P / 2L (laplace_fraction) of each row."""
    for p in PARAMETERS:
        if p not in table.columns:
            table[p] = float(scene.fixed.get(p, 0.0 if p != "rigidity_ratio" else 1.0))
    r = table["radius_nm"].to_numpy()
    table["tension_group"] = groups.tension_group(table["tension_pN_per_nm"], r, table["kappa_pN_nm"])
    table["laplace_fraction"] = groups.laplace_fraction(table["pressure_pN_per_nm2"], table["tension_pN_per_nm"], r)
    return table


def collapse_table(dataset: pd.DataFrame, scene: Scene) -> pd.DataFrame:
    """One row per combination: its groups (tension_group L, and the third group where the scene
    has one), and the solver's onset and first no-open-shape c0, times r (NaN where none)."""
    present = [p for p in PARAMETERS if p in dataset.columns]
    table = _with_groups(scan.solver_onsets(dataset, present), scene)
    r = table["radius_nm"].to_numpy()
    table["onset_c0r"] = groups.curvature_group(table["onset_per_nm"], r)
    table["no_shape_c0r"] = groups.curvature_group(table["no_shape_per_nm"], r)
    table["past_bound"] = groups.past_laplace_bound(
        table["pressure_pN_per_nm2"], table["tension_pN_per_nm"], r, table["kappa_pN_nm"], table["rigidity_ratio"],
        table["gaussian_modulus_step"])
    return table


def events_table(events: pd.DataFrame, scene: Scene) -> pd.DataFrame:
    """collapse_table's columns from located events (budmap.events.boundaries): onset_c0r and
    no_shape_c0r = the end of the open shapes (NaN where none, or where the end is censored at
    the range's top: the events' end_how "range")."""
    from budmap.events import boundaries

    table = _with_groups(boundaries(events), scene)
    table["onset_c0r"] = table["onset_c0_r"]
    table["no_shape_c0r"] = table["end_c0_r"].where(~table["end_how"].isin(["range", "no_equilibrium"]))
    table["past_bound"] = (table["end_how"] == "no_equilibrium").to_numpy()
    return table


SURFACE_LINES = 5
"""Fitted surfaces drawn at this many values of the third group: its 10th to 90th percentiles over
the points of the panel."""
SUPPORTED = 0.1
"""... where their stated (95%) uncertainty is within this fraction of their value: elsewhere no
event is near enough to hold them."""


def draw_surfaces(ax, boundary, what: str, third, at: np.ndarray, cmap, vmin: float, vmax: float) -> None:
    """The boundary model's c0 r against L at the third group's values `at` (coloured as the
    points), where the model has a value and the events hold it (SUPPORTED)."""
    if what not in boundary.models or "log10_tension_group" not in boundary.inputs:
        return
    lo, hi = boundary.training_ranges["log10_tension_group"]
    L = np.logspace(lo, hi, 120)
    values = [None] if third is None or not len(at) else at
    for v in values:
        row = np.zeros((len(L), len(boundary.inputs)))
        for j, name in enumerate(boundary.inputs):
            row[:, j] = np.log10(L) if name == "log10_tension_group" else (v if name == (third or [None])[0] else
                                                                           np.mean(boundary.training_ranges[name]))
        answers = boundary.models[what].answer(row, 1.0)
        # drawn where the events hold the surface: its 95% half-width within SUPPORTED of its value
        c0r = np.array([np.nan if a.c0_r is None or a.kind in ("at_start", "no_equilibrium")
                        or a.uncertainty_c0_r > SUPPORTED * a.c0_r else a.c0_r for a in answers])
        colour = "k" if v is None else cmap((v - vmin) / max(vmax - vmin, 1e-12))
        ax.plot(L, c0r, color=colour, lw=1.2, alpha=0.9)
    ax.plot([], [], color="0.3", lw=1.2, label=f"boundary model at r -> infinity, {len(values)} values of the third "
            "group" if third else "boundary model at r -> infinity")


def plot_collapse(dataset: pd.DataFrame, scene: Scene, scene_name: str, boundary=None,
                  events: pd.DataFrame | None = None):
    """A: the omega onset c0 r against L, one point per combination with an omega, coloured by the
    third group; B: the first c0 r without an open shape the same way, with the combinations past
    the Laplace bound (budmap.groups.past_laplace_bound: no shape at any c0) as crosses at 0. Marker size grows with the radius, so that points at two radii that
    coincide show the collapse. With events (budmap.events) the points are the located onsets and
    ends, and with boundary models their fitted surfaces are drawn as lines."""
    table = collapse_table(dataset, scene) if events is None else events_table(events, scene)
    third = third_group(scene)
    colour = table[third[0]].to_numpy() if third else np.zeros(len(table))
    c0r_max = float(scene.c0_per_nm.max * table["radius_nm"].max())
    r = table["radius_nm"].to_numpy()
    size = 8 + 40 * (r - r.min()) / max(np.ptp(r), 1e-12)
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8), sharex=True, layout="constrained")
    past = table["past_bound"].to_numpy(dtype=bool)
    # the colour scale spans the combinations below the bound: past it (P / 2L up to ~14 in the
    # paper's box) there is no shape to colour, and the scale would flatten the rest
    inside = colour[~past] if (~past).any() else colour
    vmin, vmax = (float(np.nanmin(inside)), float(np.nanmax(inside))) if len(inside) else (0.0, 1.0)
    sc = None
    for ax, column, title in ((axes[0], "onset_c0r", "A) where a neck first forms (the omega onset)"),
                              (axes[1], "no_shape_c0r", "B) where the open shapes end")):
        has = table[column].notna().to_numpy() & ~past
        if column == "no_shape_c0r" and past.any():
            ax.scatter(table.loc[past, "tension_group"], np.zeros(past.sum()), marker="x", s=16, c="tab:red",
                       linewidths=0.8, label=f"no equilibrium: past the Laplace bound ({past.sum()} combinations)")
        sc = ax.scatter(table.loc[has, "tension_group"], table.loc[has, column], c=colour[has], s=size[has],
                        cmap="viridis", vmin=vmin, vmax=vmax, edgecolors="k", linewidths=0.3)
        none = table[column].isna().to_numpy() & ~past
        if none.any():  # combinations without one on the grid: drawn at the top, open
            ax.scatter(table.loc[none, "tension_group"], np.full(none.sum(), c0r_max), marker="^", s=14,
                       facecolors="none", edgecolors="0.5", linewidths=0.6,
                       label=f"none up to the grid's last c0 ({none.sum()} combinations)")
        if boundary is not None:  # at the quantiles of the third group where the points are
            at = (np.quantile(colour[has], np.linspace(0.1, 0.9, SURFACE_LINES)) if third and has.any()
                  else np.array([]))
            draw_surfaces(ax, boundary, "onset" if column == "onset_c0r" else "end", third, at,
                          plt.get_cmap("viridis"), vmin, vmax)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="upper left", fontsize=8)
        ax.set_xscale("log")
        ax.set_xlabel(r"$L = \lambda r^2/\kappa$ (tension against bending at the patch's scale)")
        ax.set_ylabel(r"$c_0\, r$ (preferred curvature $c_0$ times patch radius $r$)")
        found = int(table[column].notna().sum())
        ax.set_title(f"{title}: {found} of {len(table)} combinations, scene {scene_name}", fontsize=10)
        ax.grid(alpha=0.3, which="both")
    if third and sc is not None:
        fig.colorbar(sc, ax=axes, label=third[1])
    fig.suptitle("The solver's answers against the two numbers the shapes depend on (tension, bending rigidity "
                 rf"$\kappa$ and radius through L; c0 through $c_0 r$): marker size grows with the radius "
                 f"({r.min():.0f} to {r.max():.0f} nm)", fontsize=10)
    return fig
