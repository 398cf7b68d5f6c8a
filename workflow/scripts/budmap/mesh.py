"""Meshes in the area coordinate a, graded where the shape varies fastest.

Two layers need nodes a uniform mesh never gives them: the pole, where x ~ sqrt(2 a)
(so the solution is not smooth in a), and the patch edge, a tanh step of width 1/g in
area units, which is well under a nanometre in radius for large patches.
"""

from __future__ import annotations

import numpy as np

from .helfrich import Problem

POLE_SPAN = 0.1
"""The pole nodes start at POLE_SPAN * eps^2: the layer x = sqrt(eps^2 + 2a) has width eps^2 in a."""


def _edge_cluster(a0: float, g: float, spacing: float, halfwidth: float, growth: float, coarse: float) -> np.ndarray:
    """Nodes uniform (spacing/g) over |a - a0| < halfwidth/g, then geometrically coarser up to `coarse`."""
    fine = spacing / g
    n_in = int(np.ceil(halfwidth / spacing))
    offsets = list(fine * np.arange(1, n_in + 1))
    h, off = fine, offsets[-1]
    while h < coarse:
        h *= growth
        off += h
        offsets.append(off)
    offsets = np.asarray(offsets)
    return np.concatenate([a0 - offsets[::-1], [a0], a0 + offsets])


def graded_mesh(prob: Problem, n_bulk: int, edge_spacing: float, edge_halfwidth: float, pole_nodes: int) -> np.ndarray:
    """Initial mesh: uniform in the flat radius sqrt(2 a), a graded cluster at the patch edge, geometric at the pole."""
    d = prob.d
    xi = np.linspace(0.0, np.sqrt(2.0 * d.a_max), n_bulk)
    bulk = 0.5 * xi * xi
    bulk[-1] = d.a_max  # 0.5 sqrt(2 a_max)^2 may round past a_max, and the clip below would drop the clamped edge
    coarse = np.sqrt(2.0 * d.a0) * (xi[1] - xi[0])  # bulk spacing in a next to the edge
    edge = _edge_cluster(d.a0, d.g, edge_spacing, edge_halfwidth, 1.25, coarse)
    lo, hi = edge[0], edge[-1]
    bulk = bulk[(bulk < lo) | (bulk > hi)]
    pole = np.geomspace(POLE_SPAN * prob.eps**2, bulk[1], pole_nodes + 1)[:-1] if pole_nodes else np.empty(0)
    a = np.concatenate([bulk, edge, pole])
    a = np.unique(a[(a >= 0.0) & (a <= d.a_max)])
    return _drop_close(a)


def paper_mesh(prob: Problem, n: int = 2001) -> np.ndarray:
    """The paper's mesh: a_max * (0:1/2000:1)^2."""
    return prob.d.a_max * np.linspace(0.0, 1.0, n) ** 2


def check_points(prob: Problem, nodes: np.ndarray, per_interval: int = 3) -> np.ndarray:
    """Points where an accepted shape's residual is checked.

    Interior points of every mesh interval, plus a mesh of its own that resolves the patch
    edge (spacing 0.05/g over 12/g either side) and the pole (geometric from eps^2), so that a
    layer falling between two solver nodes cannot go unseen.
    """
    d = prob.d
    t = (np.arange(1, per_interval + 1) / (per_interval + 1))[:, None]
    inner = (nodes[:-1] + t * np.diff(nodes)).ravel()
    edge = d.a0 + np.arange(-12.0, 12.0 + 1e-9, 0.05) / d.g
    start = POLE_SPAN * prob.eps**2
    pole = np.geomspace(start, max(nodes[1], 2 * start), 40)
    pts = np.concatenate([inner, edge, pole])
    return np.unique(pts[(pts > 0.0) & (pts < d.a_max)])


def _drop_close(a: np.ndarray) -> np.ndarray:
    """Drop nodes closer than round-off to their left neighbour (relative, so pole nodes survive)."""
    keep = np.concatenate([[True], np.diff(a) > 1e-12 * a[1:]])
    return a[keep]
