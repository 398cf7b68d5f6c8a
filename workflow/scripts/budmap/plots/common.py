"""What every figure shares: the Agg backend, axis labels with units, scene ranges, saving."""

from __future__ import annotations

from pathlib import Path
from typing import Mapping

import matplotlib

matplotlib.use("Agg")  # figures are files; no display on the workers

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from budmap.config import Scene, held_parameters  # noqa: E402

AXIS_LABELS = {
    "c0_per_nm": r"preferred curvature $c_0$ (1/nm)",
    "tension_pN_per_nm": r"tension $\lambda$ (pN/nm)",
    "radius_nm": r"microparticle radius $r$ (nm; flat patch radius $2r$, domain $6r$)",
    "pressure_pN_per_nm2": r"pressure $p$ (pN/nm$^2$)",
    "rigidity_ratio": r"rigidity ratio $\delta$ (patch / membrane)",
    "kappa_pN_nm": r"bending rigidity $\kappa$ (pN nm)",
    "edge_steepness": r"edge steepness $g$",
    "gaussian_modulus_step": r"Gaussian modulus step ($\kappa$)",
}

SHORT_LABELS = {
    "c0_per_nm": r"$c_0$ (1/nm)",
    "tension_pN_per_nm": r"$\lambda$ (pN/nm)",
    "radius_nm": r"$r$ (nm)",
    "pressure_pN_per_nm2": r"$p$ (pN/nm$^2$)",
    "rigidity_ratio": r"$\delta$",
    "gaussian_modulus_step": r"$\Delta\kappa_G$ ($\kappa$)",
}

def axis_label(name: str, short: bool = False) -> str:
    if short and name in SHORT_LABELS:
        return SHORT_LABELS[name]
    return AXIS_LABELS.get(name, name)


def held_point(scene: Scene, held: Mapping[str, float] | None) -> dict[str, float]:
    """The scene's fixed values plus each held parameter (held_parameters) at its value in `held`."""
    names, held = held_parameters(scene), dict(held or {})
    if sorted(held) != sorted(names):
        raise ValueError(f"scene '{scene.name}' holds {names}: a value for each is needed, got {held}")
    return scene_point(scene, **held)


def held_text(held: Mapping[str, float]) -> str:
    """'p = 0.00015 pN/nm², δ = 1' for titles ('' when nothing is held)."""
    return ", ".join(format_value(name, value) for name, value in held.items())


def value_range(scene: Scene, name: str) -> tuple[float, float]:
    """(min, max) of a varied parameter or of the c0 grid, from the scene config."""
    spec = scene.c0_per_nm if name == "c0_per_nm" else scene.vary.get(name)
    if spec is None:
        raise ValueError(f"{name} is not varied in scene '{scene.name}' (varied: {list(scene.vary)})")
    return spec.min, spec.max


def normalise(values, scene: Scene, name: str):
    """Map a parameter onto [0, 1] over its configured range (the paper's 'normalised radius')."""
    lo, hi = value_range(scene, name)
    span = hi - lo if hi > lo else 1.0
    return (np.asarray(values, dtype=float) - lo) / span


def denormalise(fraction: float, scene: Scene, name: str) -> float:
    if not 0.0 <= fraction <= 1.0:
        raise ValueError(f"normalised {name} must lie in [0, 1], got {fraction!r}")
    lo, hi = value_range(scene, name)
    return lo + fraction * (hi - lo)


def scene_point(scene: Scene, **values: float) -> dict[str, float]:
    """All physical inputs of one point: the scene's fixed values plus `values` (varied ones)."""
    return {**scene.fixed, **{name: float(v) for name, v in values.items()}}


UNITS = {
    "c0_per_nm": "1/nm",
    "tension_pN_per_nm": "pN/nm",
    "radius_nm": "nm",
    "pressure_pN_per_nm2": "pN/nm²",
    "gaussian_modulus_step": "κ",
}

SYMBOLS = {
    "c0_per_nm": "c0",
    "tension_pN_per_nm": "λ",
    "radius_nm": "r",
    "pressure_pN_per_nm2": "p",
    "rigidity_ratio": "δ",
    "gaussian_modulus_step": "Δκ_G",
}
"""Plain-text symbols for titles (any other parameter goes by its name)."""


def symbol(name: str) -> str:
    return SYMBOLS.get(name, name)


def format_value(name: str, value: float) -> str:
    return f"{symbol(name)} = {value:.3g} {UNITS.get(name, '')}".rstrip()


def read_table(path: str | Path, columns, what: str) -> pd.DataFrame:
    """A benchmark table a figure draws (CSV, or JSON records), checked for the columns it reads."""
    path = Path(path)
    table = pd.read_json(path) if path.suffix == ".json" else pd.read_csv(path)
    missing = [c for c in columns if c not in table.columns]
    if missing:
        raise ValueError(f"{what} {path} lacks column(s) {missing}; it has {list(table.columns)}")
    if table.empty:
        raise ValueError(f"{what} {path} has no rows")
    return table


def save(fig, png: str | Path, pdf: str | Path) -> None:
    """Write the figure as PNG (report, quick look) and PDF (print), then free it.

    The layout is computed once, for the PNG, and kept for the PDF (the positions are fractions
    of the figure, whatever the dpi): the six-panel maps save in about two thirds of the time."""
    for path in (png, pdf):
        Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=150, bbox_inches="tight")
    fig.set_layout_engine("none")
    fig.savefig(pdf, bbox_inches="tight")
    plt.close(fig)


def note(ax, text: str) -> None:
    """A panel that has nothing to draw says why (e.g. the smoke run's empty test split)."""
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, wrap=True)
    ax.set_xticks([])
    ax.set_yticks([])
