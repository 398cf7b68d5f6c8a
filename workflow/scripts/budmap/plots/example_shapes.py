"""A hill and an omega bud from the dataset, drawn in nm with the neck marked (paper Fig. 1C)."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from budmap.plots.common import format_value, note


def pick_examples(dataset):
    """(hill row, omega row), either None when the dataset holds no such converged shape.

    The omega is a typical one that looks like one: among the converged omegas whose neck is
    clearly narrower than the bud (neck radius at most NECK_RATIO of the bud's widest radius
    above it), the one whose max tangent angle is the median (far from both 90 degrees and
    pinch-off); with none that clear, the omega with the narrowest neck for its bud. (An omega
    by the label alone, max |psi| just past 90 degrees, can be a flat mesa whose "neck" is wider
    than the patch.) The hill is the last hill before it in the same sweep, or else the converged
    hill nearest in c0; with no omega, the hill that bends most. Both from the primary rows (the
    shapes that label the grid points) where they hold one: the other traced branches include the
    unstable shapes between folds, such as a hill with a spike at its pole.
    """
    good = dataset[dataset["converged"].astype(bool)]
    if "primary" in good.columns:
        primary = good[good["primary"].astype(bool)]
        if primary["omega"].astype(bool).any() and (~primary["omega"].astype(bool)).any():
            good = primary
    is_omega = good["omega"].astype(bool)
    hills, omegas = good[~is_omega], good[is_omega]
    omegas = omegas[np.isfinite(omegas["neck_radius_nm"].to_numpy(dtype=float))]
    omega_row = None
    if not omegas.empty:
        ratio = np.array([neck_ratio(r, n) for r, n in zip(omegas["r_nm"], omegas["neck_radius_nm"])])
        clear = omegas[ratio <= NECK_RATIO]
        if clear.empty:
            omega_row = omegas.iloc[int(np.argmin(ratio))]
        else:
            psi = clear["max_psi_deg"].to_numpy(dtype=float)
            omega_row = clear.iloc[int(np.argmin(np.abs(psi - np.median(psi))))]
    if hills.empty:
        return None, omega_row
    if omega_row is None:
        return hills.loc[hills["max_psi_deg"].idxmax()], None
    before = hills[(hills["combo_id"] == omega_row["combo_id"]) & (hills["step"] < omega_row["step"])]
    if not before.empty:
        return before.sort_values("step").iloc[-1], omega_row
    return hills.iloc[int(np.argmin(np.abs(hills["c0_per_nm"].to_numpy() - omega_row["c0_per_nm"])))], omega_row


NECK_RATIO = 0.8
"""An omega 'looks like one' when its neck radius is at most this fraction of the bud's widest radius."""


def neck_ratio(r_nm, neck_radius_nm: float) -> float:
    """Neck radius over the bud's widest radius (the largest r between the pole and the neck)."""
    r = np.asarray(r_nm, dtype=float)
    i = neck_index(r, neck_radius_nm)
    widest = float(r[: i + 1].max())
    return float(neck_radius_nm) / widest if widest > 0 else np.inf


def neck_index(r_nm: np.ndarray, neck_radius_nm: float) -> int:
    """Profile point of the neck: nearest to the neck radius beyond the bud's widest point."""
    r = np.asarray(r_nm, dtype=float)
    falling = np.flatnonzero(np.diff(r) < 0)
    start = int(falling[0]) if falling.size else 0
    return start + int(np.argmin(np.abs(r[start:] - neck_radius_nm)))


def plot_example_shapes(dataset, scene_name: str, varied: list[str]):
    hill, omega = pick_examples(dataset)
    # stacked: whole membranes at true proportions are wide and low
    fig, axes = plt.subplots(2, 1, figsize=(10, 8.5), layout="constrained")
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
        if kind == "omega":
            i = neck_index(r, float(row["neck_radius_nm"]))
            ax.plot([-r[i], r[i]], [z[i], z[i]], color="k", lw=1.5, ls="--", marker="|", ms=12,
                    label=f"neck, radius {row['neck_radius_nm']:.1f} nm")
            w = int(np.argmax(r[: i + 1]))
            ax.plot([-r[w], r[w]], [z[w], z[w]], color="0.4", lw=1, ls=":",
                    label=f"bud's widest radius {r[w]:.1f} nm (neck / bud = {r[i] / r[w]:.2f})")
        # the whole membrane at true proportions
        pad = 0.05 * np.nanmax(r)
        ax.set_xlim(-np.nanmax(r) - pad, np.nanmax(r) + pad)
        ax.set_ylim(np.nanmin(z) - pad, np.nanmax(z) + pad)
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel(f"r (nm); microparticle radius {row['radius_nm']:.0f} nm: flat patch radius "
                      f"{2 * row['radius_nm']:.0f} nm, domain radius {6 * row['radius_nm']:.0f} nm")
        ax.set_ylabel("z (nm)")
        values = ", ".join(format_value(name, row[name]) for name in ["c0_per_nm", *varied])
        ax.set_title(f"{letter}) {kind}, max |ψ| = {row['max_psi_deg']:.0f}°\n{values}", fontsize=10)
        ax.legend(loc="best", fontsize=8)
    fig.suptitle(f"Example shapes from the solver, scene '{scene_name}': a hill and an omega bud")
    return fig
