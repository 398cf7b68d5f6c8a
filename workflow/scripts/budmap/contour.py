"""Distance from observed points to a model contour (nm), not point-to-point by index.

A traced profile's points do not sit at the model's arc-length positions, and it may cover only
part of the contour, so each observed point is compared with the nearest point of the model's
polyline (its segments, not only its vertices). The polyline is resampled finely in arc length
first; a KD-tree finds the nearest vertex, and the exact distance is taken to the two segments
that meet there (exact whenever the nearest segment ends at the nearest vertex, which holds for
vertex spacing well below the curve's radius of curvature).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from .shapes import arc_length_profile

SPACING_NM = 0.5
"""Vertex spacing of the resampled model contour: the chord of a bud of 10 nm radius between
two vertices lies within SPACING_NM^2 / (8 * 10 nm) = 0.003 nm of the arc."""


@dataclass(frozen=True)
class Nearest:
    distance_nm: np.ndarray  # (n,) unsigned distance of each observed point to the contour
    signed_nm: np.ndarray  # (n,) the same, signed by the side of the contour (left of its direction: +)
    foot_r_nm: np.ndarray  # (n,) nearest contour point
    foot_z_nm: np.ndarray


def resample(r_nm: np.ndarray, z_nm: np.ndarray, spacing_nm: float = SPACING_NM) -> tuple[np.ndarray, np.ndarray]:
    """The polyline (r, z) resampled at about spacing_nm in arc length (ends kept)."""
    r, z = np.asarray(r_nm, float), np.asarray(z_nm, float)
    length = float(np.sum(np.hypot(np.diff(r), np.diff(z))))
    n = max(2, int(np.ceil(length / spacing_nm)) + 1)
    return arc_length_profile(r, z, n)


class Contour:
    """A model contour (pole to edge, nm), ready for nearest-point queries."""

    def __init__(self, r_nm: np.ndarray, z_nm: np.ndarray, spacing_nm: float = SPACING_NM):
        self.r, self.z = resample(r_nm, z_nm, spacing_nm)
        self._pts = np.column_stack([self.r, self.z])
        self._tree = cKDTree(self._pts)

    def nearest(self, r_nm: np.ndarray, z_nm: np.ndarray) -> Nearest:
        p = np.column_stack([np.asarray(r_nm, float), np.asarray(z_nm, float)])
        _, j = self._tree.query(p)
        m = len(self._pts)
        best_d = np.full(len(p), np.inf)
        best_s = np.zeros(len(p))
        foot = np.zeros_like(p)
        for k0 in (j - 1, j):  # the segments (j-1, j) and (j, j+1)
            k = np.clip(k0, 0, m - 2)
            a, b = self._pts[k], self._pts[k + 1]
            ab = b - a
            t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300), 0.0, 1.0)
            q = a + t[:, None] * ab
            d = np.hypot(*(p - q).T)
            side = np.sign(ab[:, 0] * (p - q)[:, 1] - ab[:, 1] * (p - q)[:, 0])
            better = d < best_d
            best_d = np.where(better, d, best_d)
            best_s = np.where(better, np.where(side == 0, 1.0, side) * d, best_s)
            foot = np.where(better[:, None], q, foot)
        return Nearest(best_d, best_s, foot[:, 0], foot[:, 1])

    def distances(self, r_nm: np.ndarray, z_nm: np.ndarray) -> np.ndarray:
        return self.nearest(r_nm, z_nm).distance_nm


def fit_offset(contour: Contour, r_nm: np.ndarray, z_nm: np.ndarray, iterations: int = 20) -> tuple[float, Nearest]:
    """The vertical offset dz minimising sum d_i^2 between (r, z - dz) and the contour.

    Iterated closest points in one dimension: each step moves by the mean vertical gap to the
    current nearest points, which is the least-squares step for fixed correspondences.
    """
    dz = 0.0
    near = contour.nearest(r_nm, z_nm)
    for _ in range(iterations):
        step = float(np.mean((z_nm - dz) - near.foot_z_nm))
        dz += step
        near = contour.nearest(r_nm, z_nm - dz)
        if abs(step) < 1e-4:
            break
    return dz, near


def polyline_distances_batch(r_obs: np.ndarray, z_obs: np.ndarray, r_model: np.ndarray, z_model: np.ndarray,
                             cells: int = 2_000_000) -> np.ndarray:
    """(k, n) distances of n observed points to each of k polylines (k, m): the surrogate's
    50-point profiles, screened all at once (segments, exact; `cells` bounds the memory of a chunk)."""
    k = r_model.shape[0]
    chunk = max(1, cells // max(1, r_obs.size * r_model.shape[1]))
    out = np.empty((k, r_obs.size))
    po = np.asarray(r_obs, np.float32)[None, :, None]
    qo = np.asarray(z_obs, np.float32)[None, :, None]
    for i in range(0, k, chunk):
        ra = np.asarray(r_model[i:i + chunk], np.float32)
        za = np.asarray(z_model[i:i + chunk], np.float32)
        ax, ay = ra[:, None, :-1], za[:, None, :-1]  # (c, 1, m-1)
        bx, by = ra[:, None, 1:] - ax, za[:, None, 1:] - ay
        px, py = po - ax, qo - ay  # (c, n, m-1)
        t = np.clip((px * bx + py * by) / np.maximum(bx * bx + by * by, 1e-30), 0.0, 1.0)
        px -= t * bx
        py -= t * by
        out[i:i + chunk] = np.sqrt(np.min(px * px + py * py, axis=-1))
    return out
