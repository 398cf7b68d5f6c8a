"""The solver's own phase map (paper Fig. 3 and 4): c0 against tension, three radius panels, and
every grid point in the groups the shapes depend on."""

from __future__ import annotations

from typing import Sequence

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import Normalize

from budmap.config import Scene, held_parameters
from budmap.dataset import FOLD_SCHEMA, LABEL_POLICIES, above_snap_through, primary_mask
from budmap import groups
from budmap.params import KAPPA0_PN_NM, laplace_pressure_pN_per_nm2
from budmap.plots.common import axis_label, denormalise, normalise, symbol, value_range

FAILED_STYLE = dict(marker="s", s=6, facecolors="none", edgecolors="0.65", linewidths=0.4)
NO_EQUILIBRIUM_STYLE = dict(marker="s", s=6, facecolors="0.88", edgecolors="none")
PAST_SNAP_STYLE = dict(marker="s", s=6, facecolors="#f3d9c4", edgecolors="none")
DIFFERS_STYLE = dict(marker="o", s=30, facecolors="none", edgecolors="tab:red", linewidths=0.7)


def _split(frame, folds):
    """omega, hill, failed, the failed rows of combinations that have no shape at all and a
    pressure above the Laplace bound (budmap.params.laplace_pressure_pN_per_nm2): no equilibrium
    is expected there, which is an answer, not a solver failure; and the failed rows above their
    combination's snap-through (budmap.dataset.above_snap_through), where no traced branch goes."""
    converged = frame["converged"].astype(bool).to_numpy()
    omega = np.zeros(len(frame), dtype=bool)
    omega[converged] = frame["omega"].to_numpy()[converged].astype(bool)
    shapeless = ~frame.groupby("combo_id")["converged"].transform("any").astype(bool).to_numpy()
    above = frame["pressure_pN_per_nm2"].to_numpy() > laplace_pressure_pN_per_nm2(
        frame["tension_pN_per_nm"].to_numpy(), frame["radius_nm"].to_numpy())
    no_equilibrium = shapeless & above
    past_snap = above_snap_through(frame, folds)
    failed = ~converged & ~no_equilibrium & ~past_snap
    return converged & omega, converged & ~omega, failed, no_equilibrium, past_snap


def plot_data_phase_map(
    dataset,
    scene: Scene,
    scene_name: str,
    radius_bins: Sequence[float] = (0.0, 0.3, 0.5, 1.0),
    policy: str = "first",
    folds=None,
):
    """Four panels: omega 'x' / hill dots coloured by radius, per normalised-radius bin, and every
    grid point in the groups (c0 r against L, budmap.groups). Every row is drawn: the panels
    project over the parameters they have no axis for (D names them).

    One point per grid point: the solution `policy` picks (budmap.dataset.primary_mask) where the
    trace found several. Red rings mark grid points whose label the other policy would change.
    Failed grid points (no converged shape) get their own hollow grey square, so the reader sees
    where the solver found nothing; a combination with no shape at all and a pressure above
    2 tension / radius gets filled light-grey squares instead (no equilibrium expected), and a grid
    point without a shape above its combination's snap-through fold (`folds`: the scene's fold table,
    FOLD_SCHEMA) a filled light-orange one. `radius_bins` are edges in normalised radius (scene range).
    """
    if len(radius_bins) != 4 or list(radius_bins) != sorted(radius_bins):
        raise ValueError(f"radius_bins must be 4 increasing edges (three panels), got {radius_bins!r}")
    others = held_parameters(scene)  # besides tension and radius; this map holds none of them
    everything = dataset.reset_index(drop=True)
    dataset = everything[primary_mask(everything, policy)].reset_index(drop=True)
    other = everything[primary_mask(everything, next(p for p in LABEL_POLICIES if p != policy))]
    other_label = other.set_index(["combo_id", "step"])["label"]
    differs = (dataset.set_index(["combo_id", "step"])["label"] != other_label.reindex(
        dataset.set_index(["combo_id", "step"]).index)).to_numpy() & dataset["converged"].to_numpy(bool)
    folds = FOLD_SCHEMA.empty_table().to_pandas() if folds is None else folds
    omega, hill, failed, no_equilibrium, past_snap = _split(dataset, folds)
    tension = dataset["tension_pN_per_nm"].to_numpy()
    c0 = dataset["c0_per_nm"].to_numpy()
    radius = dataset["radius_nm"].to_numpy()
    r_norm = normalise(radius, scene, "radius_nm")
    cnorm = Normalize(*value_range(scene, "radius_nm"))
    cmap = plt.get_cmap("viridis")

    fig = plt.figure(figsize=(13, 10.5), layout="constrained")
    axes = [fig.add_subplot(2, 2, i + 1) for i in range(3)]
    axes_d = fig.add_subplot(2, 2, 4)
    for i, ax in enumerate(axes):
        lo, hi = radius_bins[i], radius_bins[i + 1]
        # the last bin is closed so the largest radius is drawn
        inside = (r_norm >= lo) & ((r_norm <= hi) if i == 2 else (r_norm < hi))
        for mask, marker, label, size in (
            (hill & inside, ".", "hill", 10),
            (omega & inside, "x", "omega", 22),
        ):
            ax.scatter(
                tension[mask], c0[mask], c=radius[mask], cmap=cmap, norm=cnorm,
                marker=marker, s=size, linewidths=0.8, label=f"{label} ({mask.sum()})", rasterized=True,
            )
        mask = failed & inside
        ax.scatter(tension[mask], c0[mask], label=f"failed ({mask.sum()})", rasterized=True, **FAILED_STYLE)
        mask = no_equilibrium & inside
        if mask.any():
            ax.scatter(tension[mask], c0[mask], label=f"no equilibrium: pressure > 2 tension / radius ({mask.sum()})",
                       rasterized=True, **NO_EQUILIBRIUM_STYLE)
        mask = past_snap & inside
        if mask.any():
            ax.scatter(tension[mask], c0[mask], label=f"no shape: the bud has snapped shut ({mask.sum()})",
                       rasterized=True, **PAST_SNAP_STYLE)
        mask = differs & inside
        if mask.any():
            ax.scatter(tension[mask], c0[mask], label=f"two shapes coexist, the other one labels it otherwise ({mask.sum()})",
                       rasterized=True, **DIFFERS_STYLE)
        ax.set_xlabel(axis_label("tension_pN_per_nm"))
        ax.set_ylabel(axis_label("c0_per_nm"))
        ax.set_xlim(*_padded(value_range(scene, "tension_pN_per_nm")))
        ax.set_ylim(*_padded(value_range(scene, "c0_per_nm")))
        closing = "]" if i == 2 else ")"
        r_lo, r_hi = (denormalise(x, scene, "radius_nm") for x in (lo, hi))
        ax.set_title(f"{'ABC'[i]}) radius r in [{r_lo:.0f}, {r_hi:.0f} nm{closing}")
        ax.legend(loc="upper left", fontsize=8, markerscale=1.5)

    # D: every grid point in the groups the shapes depend on (budmap.groups): the radius panels
    # collapse onto one, and what still spreads at one L is the other parameters' doing
    ax_g = axes_d
    kappa = dataset["kappa_pN_nm"].to_numpy() if "kappa_pN_nm" in dataset else np.full(len(dataset), KAPPA0_PN_NM)
    L = groups.tension_group(tension, radius, kappa)
    c0r = groups.curvature_group(c0, radius)
    # coloured by label, not radius: radii that share their groups share their labels
    for mask, marker, label, size, colour in ((hill, ".", "hill", 5, "tab:blue"), (omega, "x", "omega", 14, "tab:red")):
        ax_g.scatter(L[mask], c0r[mask], color=colour, marker=marker, s=size, linewidths=0.6,
                     label=f"{label} ({mask.sum()})", rasterized=True, alpha=0.6)
    ax_g.set_xscale("log")
    ax_g.set_xlabel(r"$L = \lambda r^2/\kappa$")
    ax_g.set_ylabel(r"$c_0\, r$")
    projected = ", ".join(symbol(name) for name in others)
    ax_g.set_title("D) every radius in the groups: c0 r against L" + (f"; projected over {projected}" if projected else "")
                   + "\n(hill blue, omega red, whatever the radius)")
    ax_g.legend(loc="upper left", fontsize=8, markerscale=1.5)

    bar = fig.colorbar(plt.cm.ScalarMappable(norm=cnorm, cmap=cmap), ax=axes, shrink=0.6)
    bar.set_label(axis_label("radius_nm"))
    n_combos = dataset["combo_id"].nunique() if "combo_id" in dataset else "?"
    several = int((everything.groupby(["combo_id", "step"])["converged"].sum() > 1).sum())
    fig.suptitle(
        f"What the solver found ({scene_name}, where two shapes coexist: the '{policy}' one): buds with a neck "
        f"(omega, x) and without (hill, dots), {n_combos} parameter sets x preferred curvatures c0;\n"
        f"of {len(dataset)} points, {failed.sum()} unsolved, {no_equilibrium.sum()} with no equilibrium (pressure "
        f"over 2 x tension / radius), {past_snap.sum()} where the bud has snapped shut, {several} with two or more "
        "shapes at once"
    )
    return fig


def _padded(bounds, fraction=0.03):
    lo, hi = bounds
    pad = (hi - lo) * fraction or abs(lo) * fraction or 1.0
    return lo - pad, hi + pad
