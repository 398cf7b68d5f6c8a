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

Functions take numbers or numpy arrays (or pandas Series) in physical units.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from budmap.params import KAPPA0_PN_NM, R0_NM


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
