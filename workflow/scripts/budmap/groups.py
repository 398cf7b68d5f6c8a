"""The dimensionless groups the shapes depend on, defined once (units: budmap.params).

Measure lengths in the patch radius r and energies in the membrane's bending rigidity kappa
instead of R0 and kappa0 (budmap.params.Dimensionless): the shape equations (budmap.helfrich)
then hold the physical parameters only in these groups,

    curvature_group         c0 r                     preferred curvature x radius
    tension_group           L = tension r^2 / kappa  tension against bending at the patch's scale
    pressure_group          P = pressure r^3 / kappa
    rigidity_ratio          delta                    patch over membrane bending rigidity
    gaussian_modulus_step   in units of kappa already
    edge_group              R0^2 / (2 g r^2)         the tanh patch edge's width over r

and z / r, the tangent angle psi, the label and energy / kappa are functions of the groups
alone. Every group but the last is scale-free by construction. The edge's width is fixed in
area (edge_steepness g in units of 2 pi R0^2), so its width in length at the patch's rim
(radius 2 r when flat) is R0^2 / (2 g r): 0.4 nm at r = 25 nm, 0.02 nm at 500 nm, and the edge
group falls as 1 / r^2. It is the one term that breaks the symmetry: docs/groups.md measures how
little (benchmarks/collapse.py), which is why the models leave it out unless a scene varies
edge_steepness.

Two derived groups:

    laplace_fraction  P / (2 L) = pressure r / (2 tension): the pressure over the Laplace bound
                      (budmap.params.laplace_pressure_pN_per_nm2)
    log10_tension_group  log10 L: L spans four decades in the paper's box (0.006 to 117)
    curvature_bending_length  c0 l = c0 r / sqrt(L), l = sqrt(kappa / tension): the preferred
                      curvature in the length over which tension and bending balance

Functions take numbers or numpy arrays (or pandas Series) in physical units. The groups by name
(GROUP_FEATURES, C0_FEATURES, varied_groups, feature_values) are what the models learn on
(budmap.models.features) and the coordinates the boundary models answer in (budmap.boundary);
they live here, at the bottom of the house, so that budmap.scan reads them without importing models.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from budmap.params import KAPPA0_PN_NM, R0_NM

if TYPE_CHECKING:
    import pandas as pd


def curvature_group(c0_per_nm, radius_nm):
    """c0 r."""
    return np.multiply(c0_per_nm, radius_nm)


def tension_group(tension_pN_per_nm, radius_nm, kappa_pN_nm=KAPPA0_PN_NM):
    """L = tension r^2 / kappa."""
    return np.multiply(tension_pN_per_nm, np.square(radius_nm)) / kappa_pN_nm


def pressure_group(pressure_pN_per_nm2, radius_nm, kappa_pN_nm=KAPPA0_PN_NM):
    """P = pressure r^3 / kappa."""
    return np.multiply(pressure_pN_per_nm2, np.power(radius_nm, 3)) / kappa_pN_nm


def edge_group(edge_steepness, radius_nm):
    """The patch edge's width over r: R0^2 / (2 g r^2) (g = edge_steepness)."""
    return R0_NM**2 / (2.0 * np.multiply(edge_steepness, np.square(radius_nm)))


def edge_over_bending_length(edge_steepness, radius_nm, tension_pN_per_nm, kappa_pN_nm=KAPPA0_PN_NM):
    """The patch edge's width R0^2 / (2 g r) over the bending length sqrt(kappa / tension): the
    edge group times sqrt(L). What the patch edge moves the omega onset by, to first order (its
    onset in c0 r rises by about 0.7 times this: docs/boundary.md)."""
    return np.multiply(edge_group(edge_steepness, radius_nm), np.sqrt(tension_group(tension_pN_per_nm, radius_nm,
                                                                                       kappa_pN_nm)))


def curvature_bending_length(c0_per_nm, tension_pN_per_nm, kappa_pN_nm=KAPPA0_PN_NM):
    """c0 sqrt(kappa / tension) = c0 r / sqrt(L): infinite for a tensionless membrane."""
    with np.errstate(divide="ignore"):
        return np.multiply(c0_per_nm, np.sqrt(np.divide(kappa_pN_nm, tension_pN_per_nm)))


def laplace_fraction(pressure_pN_per_nm2, tension_pN_per_nm, radius_nm):
    """P / (2 L) = pressure r / (2 tension): 1 at the Laplace bound."""
    return np.multiply(pressure_pN_per_nm2, radius_nm) / (2.0 * np.asarray(tension_pN_per_nm, dtype=float))


BOUND_FIT = (0.2502, 0.3478, 0.3522)
"""(a, b, c) of the measured bound P_max = 2 L + a - b L^c: the most pressure, as P, at which the
solver finds a shape at c0 = 0 (pressure ramped up from zero), for a patch as rigid as the
membrane and no Gaussian-modulus step. benchmarks/laplace_bound.py bisects it at L from 0.006 to
100 and r = 25, 100 and 400 nm; this fit of the largest P_max over the radii is within 0.015 of
every point (docs/groups.md). Bending holds slack patches past the Laplace bound (a = 0.25 as L
goes to 0), and under tension the branch from the flat membrane ends before it (P_max / 2 L =
0.95 at L = 1, 0.99 at L = 100)."""

BOUND_MARGIN = 0.03
"""How far past the measured bound, in P, the no-equilibrium rule starts: twice the fit's error."""


ONSET_LAW = (0.1246, 0.0654)
"""(a, b) of the onset law c0 r = 2 sqrt(L) - a - b / sqrt(L): the omega onset at rigidity ratio 1
and no pressure, where it is smooth (L from 1 to 2,000; below L = 1 the branch from the flat
membrane snaps through before any omega, or buds near c0 r = 0.7 under little tension). Its
large-L limit is c0 -> 2 sqrt(tension / kappa), where the patch's preferred curvature's own
tension (kappa c0^2 / 4) meets the membrane's; a and b are the finite patch's corrections.
benchmarks/onset_law.py fits them on the default run's located events: within a median 0.01% and
at most 0.08% of its 14 smooth onsets at rigidity ratio 1 and no pressure (L 2.8 to 109), within
0.12% of the solver's from L = 1.2 to 2,000 (docs/boundary.md)."""

ONSET_LAW_RIGIDITY = 1.45
"""q of the law's extension in the rigidity ratio delta: c0 r = law(L / delta^q) (a softer patch
buds as if the tension were higher): a median 0.48%, at most 12%, of the rigidity scene's smooth
onsets with L / delta^q >= 1 (benchmarks/onset_law.py, docs/boundary.md)."""


def onset_law_c0r(tension_group, rigidity_ratio=1.0, law=ONSET_LAW, rigidity=ONSET_LAW_RIGIDITY):
    """The onset law: c0 r = 2 sqrt(L') - a - b / sqrt(L'), L' = L / delta^q (ONSET_LAW,
    ONSET_LAW_RIGIDITY); at rigidity ratio 1 (and no pressure) L' = L. For smooth onsets, L' from
    about 1 up (docs/boundary.md); no one-parameter extension in P / 2L holds (benchmarks/onset_law.py)."""
    a, b = law
    L = np.asarray(tension_group, dtype=float) / np.power(np.asarray(rigidity_ratio, dtype=float), rigidity)
    root = np.sqrt(L)
    return 2.0 * root - a - b / root


def pressure_group_max(tension_group, bound_fit=BOUND_FIT):
    """P_max(L) = 2 L + a - b L^c (BOUND_FIT): the largest P with a shape at c0 = 0."""
    a, b, c = bound_fit
    L = np.asarray(tension_group, dtype=float)
    return 2.0 * L + a - b * np.power(L, c)


def past_laplace_bound(pressure_pN_per_nm2, tension_pN_per_nm, radius_nm, kappa_pN_nm=KAPPA0_PN_NM,
                       rigidity_ratio=1.0, gaussian_modulus_step=0.0, bound_fit=BOUND_FIT,
                       margin: float = BOUND_MARGIN):
    """True where no equilibrium exists, by the bound alone: P > P_max(L) + margin. P_max is the
    Laplace bound 2 L (2 tension / r: what a patch closing into a sphere of radius r holds on
    tension) corrected for bending, as measured (pressure_group_max). Measured for a patch as
    rigid as the membrane without a Gaussian-modulus step only: elsewhere (a softer patch holds
    more, a Gaussian-modulus step far more: docs/groups.md) it never fires. Decided before any
    model: the classifiers never learn it (budmap.models.portable), and a sweep with no shape at
    c0 = 0 past it ends at the bound (budmap.steps.no_start_end)."""
    P = pressure_group(pressure_pN_per_nm2, radius_nm, kappa_pN_nm)
    L = tension_group(tension_pN_per_nm, radius_nm, kappa_pN_nm)
    measured = (np.asarray(rigidity_ratio) == 1.0) & (np.asarray(gaussian_modulus_step) == 0.0)
    with np.errstate(invalid="ignore"):
        return np.asarray(measured & (P > pressure_group_max(L, bound_fit) + margin))


def physical_from_groups(groups: Mapping[str, float], radius_nm: float,
                         kappa_pN_nm: float = KAPPA0_PN_NM) -> dict[str, float]:
    """The physical parameters at radius r whose groups are `groups` (curvature_group,
    tension_group, pressure_group; rigidity_ratio and gaussian_modulus_step pass through):
    the inverse of the functions above at a chosen radius, for solving one group point at
    several radii."""
    out = {"radius_nm": float(radius_nm), "kappa_pN_nm": float(kappa_pN_nm)}
    if "curvature_group" in groups:
        out["c0_per_nm"] = float(groups["curvature_group"]) / radius_nm
    if "tension_group" in groups:
        out["tension_pN_per_nm"] = float(groups["tension_group"]) * kappa_pN_nm / radius_nm**2
    if "pressure_group" in groups:
        out["pressure_pN_per_nm2"] = float(groups["pressure_group"]) * kappa_pN_nm / radius_nm**3
    for name in ("rigidity_ratio", "gaussian_modulus_step"):
        if name in groups:
            out[name] = float(groups[name])
    return out


# --- the groups by name: what models and boundary models read (budmap.models.features, budmap.boundary)

@dataclass(frozen=True)
class Feature:
    """A model feature computed from physical columns (`inputs`), with its name for people."""

    inputs: tuple[str, ...]
    compute: object  # (frame-like of the inputs) -> array
    text: str

    def __call__(self, columns: Mapping[str, np.ndarray]) -> np.ndarray:
        return np.asarray(self.compute(*(columns[name] for name in self.inputs)), dtype=float)


GROUP_FEATURES = {
    "curvature_group": Feature(("c0_per_nm", "radius_nm"), curvature_group, "c0 r"),
    "curvature_bending_length": Feature(
        ("c0_per_nm", "tension_pN_per_nm", "kappa_pN_nm"), curvature_bending_length,
        "c0 l, l = sqrt(kappa / tension) the bending length"),
    "log10_tension_group": Feature(
        ("tension_pN_per_nm", "radius_nm", "kappa_pN_nm"),
        lambda t, r, k: np.log10(tension_group(t, r, k)), "log10 L, L = tension r^2 / kappa"),
    "pressure_group": Feature(("pressure_pN_per_nm2", "radius_nm", "kappa_pN_nm"), pressure_group,
                              "P = pressure r^3 / kappa"),
    "laplace_fraction": Feature(("pressure_pN_per_nm2", "tension_pN_per_nm", "radius_nm"), laplace_fraction,
                                "P / 2L = pressure r / (2 tension), the Laplace bound's fraction"),
    "edge_group": Feature(("edge_steepness", "radius_nm"), edge_group, "edge width / r = R0^2 / (2 g r^2)"),
    "edge_over_bending_length": Feature(
        ("edge_steepness", "radius_nm", "tension_pN_per_nm", "kappa_pN_nm"), edge_over_bending_length,
        "edge width / bending length = R0^2 / (2 g r) / sqrt(kappa / tension)"),
}
"""The groups a model may learn on (budmap.groups); every other feature name is a physical column."""

C0_FEATURES = ("c0_per_nm", "curvature_group", "curvature_bending_length")
"""Features that grow with c0 at fixed other parameters, and move along a c0 grid: XGBoost's
monotone constraint holds on each of them (budmap.models.xgb), and predict leaves a grid point
whose value lies outside its trained range unanswered instead of refusing the whole point."""

PRESSURE_FEATURE = "laplace_fraction"
"""How a scene that varies the pressure (or the radius or tension with a pressure) gives it to
group models: as the Laplace bound's fraction P / 2L (docs/groups.md compares it with P)."""


def feature_inputs(features: Sequence[str]) -> tuple[str, ...]:
    """The physical columns that features are computed from, in first-use order."""
    out: list[str] = []
    for name in features:
        for column in GROUP_FEATURES[name].inputs if name in GROUP_FEATURES else (name,):
            if column not in out:
                out.append(column)
    return tuple(out)


def feature_values(frame: pd.DataFrame, features: Sequence[str], fixed: Mapping[str, float] | None = None) -> np.ndarray:
    """(n, len(features)) float matrix of the features of each row of a physical-unit frame; an
    input column the frame lacks takes its value in `fixed` (the scene's fixed parameters)."""
    fixed = dict(fixed or {})
    missing = [c for c in feature_inputs(features) if c not in frame.columns and c not in fixed]
    if missing:
        raise ValueError(f"frame lacks the column(s) {missing} the features {list(features)} are computed from")
    columns = {c: (frame[c].to_numpy(dtype=float) if c in frame.columns else np.full(len(frame), float(fixed[c])))
               for c in feature_inputs(features)}
    out = np.empty((len(frame), len(features)))
    with np.errstate(divide="ignore", invalid="ignore"):
        for j, name in enumerate(features):
            out[:, j] = GROUP_FEATURES[name](columns) if name in GROUP_FEATURES else columns[name]
    return out


def varied_groups(vary: Sequence[str], fixed: Mapping[str, float]) -> tuple[str, ...]:
    """The groups a scene's varied parameters move, and only those (a scene models only what it
    varies): curvature_group always; curvature_bending_length and log10_tension_group where it
    varies tension, radius or kappa (c0 in the bending length sqrt(kappa / tension) as well as in
    r: where the omega onset lies in c0 r depends on L, and trees split on one feature at a time:
    docs/groups.md); the pressure (PRESSURE_FEATURE) where it varies the pressure, or the radius,
    tension or kappa with a nonzero fixed pressure; rigidity_ratio and gaussian_modulus_step where
    varied; edge_group only where it varies edge_steepness (the radius moves it too, but the
    shapes barely feel it: docs/groups.md). The models' `groups` features
    (budmap.models.features.scene_features); without the C0_FEATURES, the coordinates of the
    boundary models (budmap.boundary)."""
    moved = set(vary)
    out = ["curvature_group"]
    if moved & {"tension_pN_per_nm", "radius_nm", "kappa_pN_nm"}:
        out += ["curvature_bending_length", "log10_tension_group"]
    has_pressure = "pressure_pN_per_nm2" in moved or float(fixed.get("pressure_pN_per_nm2", 0.0)) != 0.0
    if has_pressure and moved & {"pressure_pN_per_nm2", "radius_nm", "tension_pN_per_nm", "kappa_pN_nm"}:
        out.append(PRESSURE_FEATURE)
    out += [name for name in ("rigidity_ratio", "gaussian_modulus_step") if name in moved]
    if "edge_steepness" in moved:
        out.append("edge_group")
    return tuple(out)
