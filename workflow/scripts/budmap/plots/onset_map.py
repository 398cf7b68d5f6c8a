"""Where does the bud start? The omega onset c0 (and where no open shape remains) over tension x
radius: from the boundary models' surfaces (budmap.boundary) with the solver's located events as
points where they are given, the best classifier's onset drawn beside them; else from the best
classifier, with the solver's grid onsets on the scene's combinations."""

from __future__ import annotations

import textwrap
from typing import Mapping

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.colors import TwoSlopeNorm

from budmap import scan
from budmap.config import Scene, held_parameters
from budmap.models.portable import outcome_probabilities
from budmap.plots.common import axis_label, held_point, held_text, note, value_range


def onset_grid(classifier, scene: Scene, held: Mapping[str, float] | None, points: int) -> dict:
    """The classifier's onsets on a points x points grid over tension x radius (scene ranges),
    every other varied parameter at its value in `held` (budmap.plots.common.held_point), each
    read along the scene's c0 grid (budmap.scan.crossings): {tension, radius, omega, no_shape
    (None for a binary classifier)}, arrays (radius, tension), NaN where none."""
    c0 = scene.c0_per_nm.grid()
    tension = np.linspace(*value_range(scene, "tension_pN_per_nm"), points)
    radius = np.linspace(*value_range(scene, "radius_nm"), points)
    rr, tt, cc = np.meshgrid(radius, tension, c0, indexing="ij")  # (radius, tension, c0)
    base = held_point(scene, held)
    frame = pd.DataFrame({name: np.full(rr.size, value) for name, value in base.items()})
    frame["radius_nm"], frame["tension_pN_per_nm"], frame["c0_per_nm"] = rr.ravel(), tt.ravel(), cc.ravel()
    proba = outcome_probabilities(classifier, frame)
    shape = (points * points, len(c0))
    omega = scan.crossings(c0, scan.omega_margin(proba).reshape(shape)).reshape(points, points)
    margin = scan.no_shape_margin(proba)
    gone = None if margin is None else scan.crossings(c0, margin.reshape(shape)).reshape(points, points)
    return {"tension": tension, "radius": radius, "omega": omega, "no_shape": gone}


def classifier_onsets_at(classifier, scene: Scene, combos: pd.DataFrame) -> np.ndarray:
    """The classifier's omega onset at each combination's own parameters (NaN where none)."""
    c0 = scene.c0_per_nm.grid()
    rows = combos.loc[combos.index.repeat(len(c0))].reset_index(drop=True)
    rows["c0_per_nm"] = np.tile(c0, len(combos))
    for name, value in scene.fixed.items():
        rows[name] = value
    margin = scan.omega_margin(outcome_probabilities(classifier, rows)).reshape(len(combos), len(c0))
    return scan.crossings(c0, margin)


def boundary_grid(boundary, scene: Scene, held: Mapping[str, float] | None, points: int) -> dict:
    """The boundary models' onset and end (c0 in 1/nm) on a points x points grid over tension x
    radius (scene ranges), every other varied parameter at `held`: {tension, radius, onset, end},
    arrays (radius, tension), NaN where a boundary has no value (no omega; past the range of the
    events' groups)."""
    tension = np.linspace(*value_range(scene, "tension_pN_per_nm"), points)
    radius = np.linspace(*value_range(scene, "radius_nm"), points)
    rr, tt = np.meshgrid(radius, tension, indexing="ij")
    base = held_point(scene, held)
    frame = pd.DataFrame({name: np.full(rr.size, value) for name, value in base.items()})
    frame["radius_nm"], frame["tension_pN_per_nm"] = rr.ravel(), tt.ravel()
    values = boundary.values(frame)
    inside = np.array([not boundary.outside(v[None, :]) for v in values])
    answers = boundary.answer(frame)
    out = {"tension": tension, "radius": radius}
    for what in ("onset", "end"):
        got = answers.get(what)
        c0 = np.full(rr.size, np.nan) if got is None else np.array(
            [np.nan if a.c0_per_nm is None else a.c0_per_nm for a in got])
        c0[~inside] = np.nan
        out[what] = c0.reshape(points, points)
    return out


def boundary_errors(boundary, table: pd.DataFrame, what: str) -> np.ndarray:
    """The boundary model's c0 minus each event's (1/nm), at the event's own parameters (NaN where
    the model has no value there)."""
    answers = boundary.answer(table).get(what)
    if answers is None:  # not modelled (too few events)
        return np.full(len(table), np.nan)
    model = np.array([np.nan if a.c0_per_nm is None else a.c0_per_nm for a in answers])
    return model - table[f"{what}_per_nm"].to_numpy(dtype=float)


def _tension_radius_axes(ax, grid: dict) -> None:
    """A tension x radius panel's labels and limits (the map's grid), and its legend if any."""
    ax.set_xlabel(axis_label("tension_pN_per_nm"))
    ax.set_ylabel(axis_label("radius_nm"))
    ax.set_xlim(grid["tension"][0], grid["tension"][-1])
    ax.set_ylim(grid["radius"][0], grid["radius"][-1])
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper right", fontsize=7, framealpha=0.85)


def plot_boundary_map(boundary, events: pd.DataFrame, classifier, scene: Scene, scene_name: str,
                      held: Mapping[str, float] | None, points: int = 40, why_none: str = ""):
    """A: the boundary models' omega onset c0 (filled contours; every parameter besides tension
    and radius at `held`), the best classifier's onset as contour lines beside it, and each
    combination's located onset as a point coloured by the surface's error at its own parameters.
    B: the end of the open shapes the same way. classifier None: no classifier lines (why_none says why)."""
    from budmap.events import boundaries

    held = dict(held or {})
    grid = boundary_grid(boundary, scene, held, points)
    classified = (onset_grid(classifier, scene, held, points) if classifier is not None
                  else {"omega": None, "no_shape": None})
    table = boundaries(events)
    for name, value in scene.fixed.items():
        if name not in table.columns:
            table[name] = value
    c_lo, c_hi = value_range(scene, "c0_per_nm")
    levels = np.linspace(c_lo, c_hi, 15)
    where = f" at {held_text(held)}" if held else ""
    fig, axes = plt.subplots(1, 2, figsize=(15, 6.5), layout="constrained")
    for ax, what, title, cmap, theirs in (
            (axes[0], "onset", "A) omega onset", "viridis", classified["omega"]),
            (axes[1], "end", "B) open shapes end (no open shape above)", "magma", classified["no_shape"])):
        surface = grid[what]
        if np.isfinite(surface).any():
            filled = ax.contourf(grid["tension"], grid["radius"], surface, levels=levels, cmap=cmap, extend="max")
            fig.colorbar(filled, ax=ax, location="right", label=r"filled contours: boundary model's $c_0$ (1/nm)")
        if np.isnan(surface).any():
            ax.contourf(grid["tension"], grid["radius"], np.isnan(surface).astype(float), levels=[0.5, 1.5],
                        colors="none", hatches=["xx"])
            ax.fill([], [], facecolor="none", hatch="xx", edgecolor="k",
                    label="no omega (boundary model), or groups outside the fitted ranges" if what == "onset"
                    else "groups outside the fitted ranges")
        if theirs is not None and np.isfinite(theirs).any():
            lines = ax.contour(classified["tension"], classified["radius"], theirs, levels=levels[1::2], colors="w",
                               linewidths=0.7, linestyles="--")
            ax.clabel(lines, fontsize=6, fmt="%.3g")
            ax.plot([], [], "w--", lw=0.7, label=f"{classifier.name}'s {what} (contour lines)")
        elif classifier is None and why_none:
            ax.plot([], [], " ", label=textwrap.fill(f"no classifier drawn: {why_none}", 60))
        has = table[f"{what}_per_nm"].notna().to_numpy() & (table[f"{what}_how"] != "range").to_numpy()
        has &= table[f"{what}_per_nm"].to_numpy(dtype=float) > 0
        if has.any():
            error = boundary_errors(boundary, table[has], what)
            found = np.isfinite(error)
            # the scale spans 95% of the errors (the colour bar's ends extend past it)
            bound = max(float(np.quantile(np.abs(error[found]), 0.95)) if found.any() else 1e-4, 1e-7)
            sc = ax.scatter(table.loc[has, "tension_pN_per_nm"][found], table.loc[has, "radius_nm"][found],
                            c=error[found], cmap="RdBu_r", norm=TwoSlopeNorm(0.0, -bound, bound), s=22, edgecolors="k",
                            linewidths=0.4, label=f"solver's located {what} ({found.sum()} combinations, at their own parameters)")
            fig.colorbar(sc, ax=ax, location="bottom", shrink=0.8, extend="both", format="%.1e",
                         label=r"points: boundary model - solver's event, $c_0$ (1/nm; red: model late)")
            within = np.abs(error[found]) <= 0.01 * table.loc[has, f"{what}_per_nm"].to_numpy()[found]
            ax.set_title(f"{title}{where}: {within.sum()} of {found.sum()} events within 1% of the surface", fontsize=10)
            if what in boundary.not_fitted:
                ax.text(0.5, 0.5, f"no boundary model of the {what}: {boundary.not_fitted[what]}", ha="center",
                        va="center", transform=ax.transAxes, fontsize=9, wrap=True)
        else:
            ax.set_title(f"{title}{where} (no located event)", fontsize=10)
        _tension_radius_axes(ax, grid)
    fig.suptitle(f"Where does the bud start? Scene '{scene_name}': the boundary models (surfaces in the groups "
                 "fitted on the solver's located events)" + (" and the best classifier" if classifier is not None else ""))
    return fig


def plot_onset_map(classifier, dataset: pd.DataFrame, scene: Scene, scene_name: str,
                   held: Mapping[str, float] | None, points: int = 40, boundary=None, events: pd.DataFrame | None = None,
                   why_none: str = ""):
    """A: the omega onset c0 (filled contours; every parameter besides tension and radius at its
    value in `held`, named in the title) with the solver's onset on each combination as a point
    coloured by the classifier's error there (at the combination's own parameters). B: the c0
    past which no open shape remains, from the classifier where it knows the outcomes without a
    shape, with the solver's own (the first grid point without a shape) as points. With boundary
    models and their events: plot_boundary_map.

    classifier None (budmap.scan.best_classifier named none: no classifier passes its test
    metrics, as on a scene whose test split holds one combination): no classifier map is drawn,
    the panels say why (`why_none`), and the solver's own onsets and ends are drawn as points
    (beside the boundary models' surfaces where there are any)."""
    if boundary is not None and events is not None:
        return plot_boundary_map(boundary, events, classifier, scene, scene_name, held, points, why_none)
    if classifier is None:
        return _solver_only(dataset, scene, scene_name, why_none)
    held = dict(held or {})
    grid = onset_grid(classifier, scene, held, points)
    c_lo, c_hi = value_range(scene, "c0_per_nm")
    levels = np.linspace(c_lo, c_hi, 15)
    params = ["tension_pN_per_nm", "radius_nm", *held_parameters(scene)]
    solver = scan.solver_onsets(dataset, params)
    fig, axes = plt.subplots(1, 2, figsize=(15, 6.5), layout="constrained")
    where = f" at {held_text(held)}" if held else ""

    ax = axes[0]
    filled = ax.contourf(grid["tension"], grid["radius"], grid["omega"], levels=levels, cmap="viridis", extend="neither")
    if np.isnan(grid["omega"]).any():
        ax.contourf(grid["tension"], grid["radius"], np.isnan(grid["omega"]).astype(float), levels=[0.5, 1.5],
                    colors="none", hatches=["xx"])
        ax.fill([], [], facecolor="none", hatch="xx", edgecolor="k", label=f"no neck up to c0 = {c_hi:g} 1/nm")
    # two scales in one panel, kept apart: the contours' on the right, the points' below
    fig.colorbar(filled, ax=ax, location="right",
                 label=r"filled: the preferred curvature $c_0$ (1/nm) where a neck first forms, " + classifier.name)
    has = solver["onset_per_nm"].notna().to_numpy()
    if has.any():
        predicted = classifier_onsets_at(classifier, scene, solver.loc[has, params])
        error = predicted - solver.loc[has, "onset_per_nm"].to_numpy()
        found = np.isfinite(error)
        step = (c_hi - c_lo) / max(scene.c0_per_nm.steps - 1, 1)
        bound = max(float(np.nanmax(np.abs(error))) if found.any() else step, step)
        sc = ax.scatter(solver.loc[has, "tension_pN_per_nm"][found], solver.loc[has, "radius_nm"][found], c=error[found],
                        cmap="RdBu_r", norm=TwoSlopeNorm(0.0, -bound, bound), s=22, edgecolors="k", linewidths=0.4,
                        label=f"the solver's own ({found.sum()} parameter sets), colour: {classifier.name} minus solver")
        if (~found).any():
            ax.scatter(solver.loc[has, "tension_pN_per_nm"][~found], solver.loc[has, "radius_nm"][~found], marker="x",
                       color="m", s=22, label=f"the solver finds a neck, {classifier.name} none ({(~found).sum()})")
        fig.colorbar(sc, ax=ax, location="bottom", shrink=0.8,
                     label=r"points: where the classifier puts the neck's start minus where the solver does "
                     f"(1/nm, red: the classifier late); one c0 step = {step:.2g}")
        inside = np.abs(error[found]) <= step
        ax.set_title(f"A) where a neck first forms (the omega onset){where}; the solver's at each parameter set's "
                     f"own values:\n{inside.sum()} of {found.sum()} within one c0 step ({step:.3g} 1/nm)", fontsize=10)
    else:
        ax.set_title(f"A) where a neck first forms{where} (the solver found no neck on any parameter set)", fontsize=10)
    none = ~has
    if none.any():
        ax.scatter(solver.loc[none, "tension_pN_per_nm"], solver.loc[none, "radius_nm"], marker="o", facecolors="none",
                   edgecolors="0.4", s=18, label=f"solver: no neck on the grid ({none.sum()})")

    ax = axes[1]
    if grid["no_shape"] is not None:
        filled = ax.contourf(grid["tension"], grid["radius"], grid["no_shape"], levels=levels, cmap="magma")
        fig.colorbar(filled, ax=ax, label=r"no open shape from this $c_0$ (1/nm), " + classifier.name)
        ax.set_title(f"B) the c0 past which no open shape remains (the bud snaps closed, or the pressure exceeds "
                     f"2 x tension / radius), {classifier.name}", fontsize=10)
    else:
        ax.set_title(f"B) where the solver's shapes end (first c0 without one); {classifier.name} knows only hill "
                     "and omega and cannot say", fontsize=10)
    ends = solver["no_shape_per_nm"].notna().to_numpy()
    if ends.any():
        sc = ax.scatter(solver.loc[ends, "tension_pN_per_nm"], solver.loc[ends, "radius_nm"], c=solver.loc[ends, "no_shape_per_nm"],
                        cmap="magma", vmin=c_lo, vmax=c_hi, s=22, edgecolors="k", linewidths=0.4,
                        label=f"solver: no shape from this c0 ({ends.sum()} parameter sets)")
        if grid["no_shape"] is None:
            fig.colorbar(sc, ax=ax, label=r"solver: first $c_0$ without a shape (1/nm)")
    if (~ends).any():
        ax.scatter(solver.loc[~ends, "tension_pN_per_nm"], solver.loc[~ends, "radius_nm"], marker="o", facecolors="none",
                   edgecolors="0.4", s=18, label=f"solver: a shape at every c0 ({(~ends).sum()})")
    if grid["no_shape"] is None and not ends.any():
        note(ax, "B) the classifier is binary and the solver found a shape everywhere")
    for ax in axes:
        _tension_radius_axes(ax, grid)
    fig.suptitle(f"Where does the bud start? Scene '{scene_name}', the best classifier '{classifier.name}' (it passes "
                 f"its test scores, and ranks necks best), preferred curvature c0 {c_lo:g}..{c_hi:g} 1/nm in "
                 f"{scene.c0_per_nm.steps} steps")
    return fig


def _solver_only(dataset: pd.DataFrame, scene: Scene, scene_name: str, why: str):
    """The onset map where no classifier passes its test metrics: the solver's onsets (A) and ends
    of the open shapes (B) as points, and no map; each panel says why."""
    c_lo, c_hi = value_range(scene, "c0_per_nm")
    solver = scan.solver_onsets(dataset, ["tension_pN_per_nm", "radius_nm", *held_parameters(scene)])
    fig, axes = plt.subplots(1, 2, figsize=(15, 6.5), layout="constrained")
    for ax, column, title in ((axes[0], "onset_per_nm", "A) where a neck first forms, the solver's own"),
                              (axes[1], "no_shape_per_nm", "B) where the open shapes end, the solver's own")):
        has = solver[column].notna().to_numpy()
        if has.any():
            sc = ax.scatter(solver.loc[has, "tension_pN_per_nm"], solver.loc[has, "radius_nm"], c=solver.loc[has, column],
                            cmap="viridis", vmin=c_lo, vmax=c_hi, s=30, edgecolors="k", linewidths=0.4)
            fig.colorbar(sc, ax=ax, label=r"$c_0$ (1/nm)")
        if (~has).any():
            ax.scatter(solver.loc[~has, "tension_pN_per_nm"], solver.loc[~has, "radius_nm"], marker="o",
                       facecolors="none", edgecolors="0.4", s=22, label=f"none on the grid ({(~has).sum()})")
            ax.legend(loc="upper right", fontsize=8)
        ax.text(0.5, 0.5, "no map: no classifier could be trusted here\n" + textwrap.fill(why, 70),
                ha="center", va="center", transform=ax.transAxes, fontsize=9,
                bbox=dict(facecolor="white", alpha=0.85, edgecolor="0.5"))
        ax.set_title(title, fontsize=10)
        ax.set_xlabel(axis_label("tension_pN_per_nm"))
        ax.set_ylabel(axis_label("radius_nm"))
        ax.set_xlim(*value_range(scene, "tension_pN_per_nm"))
        ax.set_ylim(*value_range(scene, "radius_nm"))
    fig.suptitle(f"Where does the bud start? Scene '{scene_name}': the solver's own answers only (no classifier "
                 "passes its test scores, so none is drawn)")
    return fig
