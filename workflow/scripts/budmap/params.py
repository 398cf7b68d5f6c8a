"""Physical parameters of one membrane problem, and their dimensionless form.

Units change here and nowhere else: everything outside the solver speaks nm, pN/nm,
pN/nm^2 and pN nm; the solver speaks R0 = 20 nm and kappa0 = 320 pN nm.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace

R0_NM = 20.0
"""Length scale of the dimensionless problem (nm)."""

KAPPA0_PN_NM = 320.0
"""Bending rigidity of the bare membrane used as the rigidity scale (pN nm)."""

PHYSICAL_PARAMETERS = (
    "c0_per_nm",
    "tension_pN_per_nm",
    "radius_nm",
    "pressure_pN_per_nm2",
    "rigidity_ratio",
    "kappa_pN_nm",
    "edge_steepness",
    "gaussian_modulus_step",
)
"""Every physical input, by its unit-bearing name (config keys, columns, CLI flags)."""


def laplace_pressure_pN_per_nm2(tension_pN_per_nm, radius_nm):
    """2 tension / radius: the most pressure the patch can hold on tension alone (Laplace: its
    area 4 pi r^2 closes at best into a sphere of radius r, and a cap of larger radius R holds
    only 2 tension / R). Bending adds about kappa / r^3, which matters only on small, slack
    patches; above this bound a patch has no equilibrium at c0 = 0 unless bending holds it.
    Takes numbers or arrays."""
    return 2.0 * tension_pN_per_nm / radius_nm


@dataclass(frozen=True)
class MembraneParams:
    """One membrane problem in physical units.

    radius_nm: microparticle (patch) radius r; patch area 4 pi r^2, domain 4 pi (3 r)^2.
    tension_pN_per_nm: tension imposed at the clamped outer edge.
    pressure_pN_per_nm2: outward normal pressure on the patch.
    rigidity_ratio: bending rigidity of the patch over that of the membrane (delta).
    c0_per_nm: preferred (spontaneous) curvature of the patch.
    kappa_pN_nm: bending rigidity of the bare membrane.
    edge_steepness: g, the steepness of the tanh patch edge in area units.
    gaussian_modulus_step: jump of the Gaussian modulus on the patch, in units of kappa_pN_nm.
    """

    radius_nm: float
    tension_pN_per_nm: float
    pressure_pN_per_nm2: float = 0.0
    rigidity_ratio: float = 1.0
    c0_per_nm: float = 0.0
    kappa_pN_nm: float = KAPPA0_PN_NM
    edge_steepness: float = 20.0
    gaussian_modulus_step: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"{f.name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"{f.name} must be finite, got {value!r}")
            object.__setattr__(self, f.name, float(value))
        positive = ("radius_nm", "rigidity_ratio", "kappa_pN_nm", "edge_steepness")
        for name in positive:
            if getattr(self, name) <= 0.0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("tension_pN_per_nm", "pressure_pN_per_nm2", "c0_per_nm"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")

    @property
    def laplace_pressure_pN_per_nm2(self) -> float:
        return laplace_pressure_pN_per_nm2(self.tension_pN_per_nm, self.radius_nm)

    def with_c0(self, c0_per_nm: float) -> "MembraneParams":
        return replace(self, c0_per_nm=c0_per_nm)

    def as_dict(self) -> dict[str, float]:
        return asdict(self)

    def dimensionless(self) -> "Dimensionless":
        return Dimensionless.from_physical(self)


@dataclass(frozen=True)
class Dimensionless:
    """The problem as the solver sees it (lengths in R0, rigidities in kappa)."""

    a0: float  # patch area / (2 pi R0^2)
    a_max: float  # domain area / (2 pi R0^2)
    lam: float  # edge tension * R0^2 / kappa
    p: float  # pressure * R0^3 / kappa
    C0: float  # -R0 c0: the sign makes the bud point up (+z)
    delta: float  # rigidity ratio
    g: float  # edge steepness
    dkg: float  # Gaussian-modulus step / kappa

    @classmethod
    def from_physical(cls, m: MembraneParams) -> "Dimensionless":
        r = m.radius_nm / R0_NM
        return cls(
            a0=2.0 * r * r,
            a_max=18.0 * r * r,
            lam=m.tension_pN_per_nm * R0_NM**2 / m.kappa_pN_nm,
            p=m.pressure_pN_per_nm2 * R0_NM**3 / m.kappa_pN_nm,
            C0=-R0_NM * m.c0_per_nm,
            delta=m.rigidity_ratio,
            g=m.edge_steepness,
            dkg=m.gaussian_modulus_step,
        )
