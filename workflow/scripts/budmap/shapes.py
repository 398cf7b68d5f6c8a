"""What a converged shape is, in physical units: label, neck, height, energy, profile."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import trapezoid

from . import helfrich
from .helfrich import PSI, H, X, Y, Problem
from .mesh import check_points
from .params import KAPPA0_PN_NM, R0_NM

N_PROFILE = 50
OMEGA_PSI_DEG = 90.0  # the paper's rule: omega when the tangent turns past vertical


def label_of(max_psi_deg: float) -> str:
    """The paper's rule: omega when the tangent turns past vertical, else hill."""
    return "omega" if max_psi_deg > OMEGA_PSI_DEG else "hill"


@dataclass(frozen=True)
class ShapeSummary:
    label: str  # "omega" or "hill"
    max_psi_deg: float
    neck_radius_nm: float  # NaN for hills
    height_nm: float
    energy_pN_nm: float
    r_nm: np.ndarray  # N_PROFILE points equally spaced in arc length, pole to edge
    z_nm: np.ndarray

    @property
    def omega(self) -> bool:
        return self.label == "omega"


def dense_samples(prob: Problem, sol, nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Nodes plus the checking points (they resolve pole and patch edge), with the state there."""
    a = np.unique(np.concatenate([nodes, check_points(prob, nodes)]))
    return a, sol(a)


def max_tangent_angle_deg(prob: Problem, sol, nodes: np.ndarray) -> float:
    """max |psi| (deg) on the points the labels are read on (dense_samples): the omega test
    function of a shape, so that an event located on a branch and a grid point's label agree."""
    _, u = dense_samples(prob, sol, nodes)
    return float(np.degrees(np.max(np.abs(u[PSI]))))


def neck_radius(x: np.ndarray, psi: np.ndarray) -> float:
    """Narrowest radius of the neck: the first local minimum of x after the bud's widest point.

    Going out from the pole, x grows while |psi| < 90 deg, shrinks while the bud overhangs
    (|psi| > 90 deg) and grows again once the tangent swings back: the neck is where cos(psi)
    turns positive again.
    """
    c = np.cos(psi)
    over = np.flatnonzero(c < 0.0)
    if over.size == 0:
        return math.nan
    after = np.flatnonzero(c[over[0]:] >= 0.0)
    if after.size == 0:
        return math.nan
    return float(x[over[0] + after[0]])


def arc_length_profile(x: np.ndarray, y: np.ndarray, n: int = N_PROFILE) -> tuple[np.ndarray, np.ndarray]:
    """n points equally spaced in arc length along the polyline (x, y), pole to edge."""
    s = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
    s_new = np.linspace(0.0, s[-1], n)
    return np.interp(s_new, s, x), np.interp(s_new, s, y)


CROSSING_POINTS = 400
"""Points (equally spaced in arc length) of the contour tested for crossings."""


def crosses_itself(x: np.ndarray, y: np.ndarray, psi: np.ndarray) -> bool:
    """Whether the contour (x, y) from pole to edge crosses itself: a shape the Helfrich
    equations allow but a membrane cannot take (it would have touched and fused first).

    A contour whose tangent angle psi stays within a half-turn is monotone along some direction
    and cannot cross itself, so only contours that turn further are tested, segment against
    segment (proper crossings: strict orientation changes).
    """
    if np.ptp(psi) < np.pi:
        return False
    xs, ys = arc_length_profile(x, y, CROSSING_POINTS)
    ex, ey = np.diff(xs), np.diff(ys)
    # side[s, t]: on which side of segment s point t lies (sign of the cross product)
    side = np.sign(ex[:, None] * (ys[None, :] - ys[:-1, None]) - ey[:, None] * (xs[None, :] - xs[:-1, None]))
    straddles = side[:, :-1] * side[:, 1:] < 0  # [s, t]: segment t's ends on either side of segment s
    cross = straddles & straddles.T
    return bool(np.any(np.triu(cross, 2)))  # segment pairs that share no end point


def energy(prob: Problem, a: np.ndarray, u: np.ndarray) -> float:
    """Helfrich energy in units of kappa0: 2 pi [ int b (h - c)^2 da + int kG K da + lam0 (a_max - x_edge^2 / 2) ].

    Bending plus tension times excess area (area minus projected area). Pressure work is not
    included: the pressure acts on the patch only and has no volume to multiply.
    """
    pr = helfrich.profiles(prob, a)
    bend = trapezoid(np.broadcast_to(pr.b, a.shape) * (u[H] - pr.c) ** 2, a)
    excess = prob.d.a_max - 0.5 * u[X, -1] ** 2
    total = bend + prob.d.lam * excess
    if prob.has_gaussian_step:
        # K = psi' sin(psi) in the area parametrisation; the step is kG/kappa0 on the patch
        dpsi = helfrich.rhs(prob, a, u)[PSI]
        step = 0.5 * (1.0 - np.tanh(prob.d.g * (a - prob.d.a0)))
        total += trapezoid(prob.d.dkg * step * dpsi * np.sin(u[PSI]), a)
    return 2.0 * math.pi * total


def summarise(prob: Problem, sol, nodes: np.ndarray, kappa_pN_nm: float = KAPPA0_PN_NM) -> ShapeSummary:
    a, u = dense_samples(prob, sol, nodes)
    x, y, psi = u[X], u[Y], u[PSI]
    max_psi = float(np.degrees(np.max(np.abs(psi))))
    label = label_of(max_psi)
    neck = neck_radius(x, psi) * R0_NM if label == "omega" else math.nan
    r, z = arc_length_profile(x * R0_NM, (y - y[-1]) * R0_NM)
    return ShapeSummary(
        label=label,
        max_psi_deg=max_psi,
        neck_radius_nm=neck,
        height_nm=float((y[0] - y[-1]) * R0_NM),
        energy_pN_nm=energy(prob, a, u) * kappa_pN_nm,
        r_nm=r,
        z_nm=z,
    )


def profile_distance_nm(prob: Problem, sol_a, nodes_a, sol_b, nodes_b) -> float:
    """Largest distance (nm) between two shapes of the same problem, compared at equal area a.

    The area coordinate is material: the same a is the same membrane point in both shapes.
    """
    a = np.unique(np.concatenate([nodes_a, nodes_b, check_points(prob, nodes_a)]))
    ua, ub = sol_a(a), sol_b(a)
    return float(np.max(np.hypot(ua[X] - ub[X], ua[Y] - ub[Y])) * R0_NM)
