"""A hill and an omega bud from the dataset, drawn in nm with the neck marked (paper Fig. 1C)."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from budmap.plots.common import format_value, note


def pick_examples(dataset):
    """(hill row, omega row), either None when the dataset holds no such converged shape.

    The omega is the first omega of the combination whose first omega has the median neck
    radius (typical, not extreme); the hill is the last hill before it in the same sweep, or
    else the converged hill nearest in c0.
    """
    good = dataset[dataset["converged"].astype(bool)]
    is_omega = good["omega"].astype(bool)
    hills = good[~is_omega]
    first = good[is_omega].sort_values(["combo_id", "step"]).groupby("combo_id", sort=False).head(1)
    first = first[np.isfinite(first["neck_radius_nm"].to_numpy(dtype=float))]
    if first.empty:
        omega_row = None
    else:
        order = np.argsort(first["neck_radius_nm"].to_numpy(), kind="stable")
        omega_row = first.iloc[order[len(order) // 2]]
    if hills.empty:
        return None, omega_row
    if omega_row is None:  # no omega: the hill that bends most
        return hills.loc[hills["max_psi_deg"].idxmax()], None
    before = hills[(hills["combo_id"] == omega_row["combo_id"]) & (hills["step"] < omega_row["step"])]
    if not before.empty:
        return before.sort_values("step").iloc[-1], omega_row
    return hills.iloc[int(np.argmin(np.abs(hills["c0_per_nm"].to_numpy() - omega_row["c0_per_nm"])))], omega_row


def neck_index(r_nm: np.ndarray, neck_radius_nm: float) -> int:
    """Profile point of the neck: nearest to the neck radius beyond the bud's widest point."""
    r = np.asarray(r_nm, dtype=float)
    falling = np.flatnonzero(np.diff(r) < 0)
    start = int(falling[0]) if falling.size else 0
    return start + int(np.argmin(np.abs(r[start:] - neck_radius_nm)))


def plot_example_shapes(dataset, scene_name: str, varied: list[str]):
    hill, omega = pick_examples(dataset)
    fig, axes = plt.subplots(1, 2, figsize=(12, 6), layout="constrained")
    panels = ((axes[0], hill, "hill", "tab:blue", "A"), (axes[1], omega, "omega", "tab:red", "B"))
    for ax, row, kind, colour, letter in panels:
        if row is None:
            note(ax, f"{letter}) the dataset holds no converged {kind}" + (" with a neck" if kind == "omega" else ""))
            continue
        r = np.asarray(row["r_nm"], dtype=float)
        z = np.asarray(row["z_nm"], dtype=float)
        # the shape is axisymmetric: draw both halves of the meridian
        ax.plot(r, z, color=colour, lw=2, label=f"{kind} profile (50 points)")
        ax.plot(-r, z, color=colour, lw=2, alpha=0.5)
        ax.axvspan(-row["radius_nm"], row["radius_nm"], color="0.9", zorder=0, label=f"patch radius {row['radius_nm']:.0f} nm")
        if kind == "omega":
            i = neck_index(r, float(row["neck_radius_nm"]))
            ax.plot([-r[i], r[i]], [z[i], z[i]], color="k", lw=1.5, ls="--", marker="|", ms=12,
                    label=f"neck, radius {row['neck_radius_nm']:.1f} nm")
        # true proportions, framed on the patch (the membrane goes on to 3 patch radii)
        half = min(np.nanmax(r), 1.5 * row["radius_nm"])
        window = np.abs(r) <= half
        pad = 0.1 * half
        ax.set_xlim(-half, half)
        ax.set_ylim(np.nanmin(z[window]) - pad, np.nanmax(z[window]) + pad)
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel("r (nm)")
        ax.set_ylabel("z (nm)")
        values = ", ".join(format_value(name, row[name]) for name in ["c0_per_nm", *varied])
        ax.set_title(f"{letter}) {kind}, max |ψ| = {row['max_psi_deg']:.0f}°\n{values}", fontsize=10)
        ax.legend(loc="best", fontsize=8)
    fig.suptitle(f"Example shapes from the solver, scene '{scene_name}': a hill and an omega bud")
    return fig
