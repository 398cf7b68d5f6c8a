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


PLAUSIBLE = {
    "radius_nm": (1.0, 1e5, "nm", "patch radius", "1 nm to 100 µm"),
    "tension_pN_per_nm": (0.0, 10.0, "pN/nm", "tension", "bilayers rupture near 10 pN/nm = 10 mN/m"),
    "pressure_pN_per_nm2": (0.0, 0.1, "pN/nm²", "pressure", "0.1 pN/nm² = 100 kPa, an atmosphere"),
    "kappa_pN_nm": (1.0, 1e4, "pN nm", "bending rigidity", "bilayers: 40-400 pN nm, 10-100 kBT"),
    "c0_per_nm": (0.0, 1.0, "1/nm", "preferred curvature", "1/nm: a radius of curvature of a lipid's size"),
}
"""The values a membrane can have, per physical parameter: (lowest, highest, unit, what, why).
Every command, the config's validation and budmap infer's profile check refuse a value outside
before any work (implausible); so does MembraneParams. Wider than any study, narrow enough to
catch a unit slip: a radius of 0.06 'nm' (0.06 µm meant) once ended in an IndexError in the mesh."""

_UNIT_SLIPS = {
    # parameter: (the value too small (-1) or too large (+1), factor to this parameter's unit, the unit it was in)
    "radius_nm": ((-1, 1e3, "µm"), (+1, 0.1, "Å")),
    "tension_pN_per_nm": ((+1, 1e-3, "µN/m"),),
    "pressure_pN_per_nm2": ((+1, 1e-6, "Pa"),),
    "kappa_pN_nm": ((-1, 1e21, "J"),),
    "c0_per_nm": ((+1, 1e-3, "1/µm"),),
}


def implausible(name: str, value: float) -> str | None:
    """Why `value` of parameter `name` (in its unit) is no membrane's, with the unit it was probably
    given in and what that makes it; None when it is plausible (or the parameter has no bounds)."""
    if name not in PLAUSIBLE or isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        return None
    lo, hi, unit, what, why = PLAUSIBLE[name]
    if lo <= value <= hi:
        return None
    text = f"{value:g} {unit} is no membrane's {what}: it lies between {lo:g} and {hi:g} {unit} ({why})"
    for side, factor, given in _UNIT_SLIPS.get(name, ()):
        meant = value * factor
        if (side < 0) == (value < lo) and lo <= meant <= hi:
            return text + f"; was it in {given}? {value:g} {given} = {meant:.4g} {unit}"
    return text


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
        for name in PLAUSIBLE:
            why = implausible(name, getattr(self, name))
            if why is not None:
                raise ValueError(f"{name}: {why}")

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
