"""The search's last phase (budmap.inverse.Search): the region chi2 <= bound round a consistent
optimum, walked per parameter both ways along the valley floor (profile walks, Broyden-updated
Jacobian), walked on from where a walk stopped with its solves spent, and widened by samples round
its members; every point a warm-started, checked solve.

Plain data in and out, so that nothing here imports the search: a point is anything with `u` (the
unit box), `chi2`, `signed` (the signed distances over sigma) and `family`; the solver is the
`solve_near(u, anchor, source)` callback, which returns such a point or None where no shape
converged. Each walk says why it ended (`WalkEnd.reason`), which is what the answer reports for the
set's interval ends: the noise (`region`), the scene's range (`range`), no shape on the branch past
it (`no_shape`: a fold or the neck closing) or the budget (`budget`: the set may extend beyond).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

MIN_STEP = 0.002
"""A walk's step (unit box) below which it stops: the region ends within this of its last point."""
MAX_STEP = 0.3
"""A walk's largest step (unit box), in its own parameter and in those that follow the valley."""
SAMPLE_FAILS = 10
"""Consecutive failed samples after which widening stops: the members lie where their branch
ends (a fold or a closing neck) on most sides, and further probes there fail too."""
SAMPLE_STEP = 0.05
"""A sample's largest distance from the member it is solved from (unit box): a parameter the
profile hardly pins has a linearised region wider than the box, and samples drawn across it
landed far from every solved shape, where most warm starts failed."""
REASONS = ("region", "range", "no_shape", "budget")


class Point(Protocol):
    u: np.ndarray
    chi2: float
    signed: np.ndarray
    family: int


SolveNear = Callable[[np.ndarray, Point, str], "Point | None"]


@dataclass
class WalkEnd:
    """Where a walk of parameter k in direction sign stopped: its last point inside the region,
    why it stopped, and its Jacobian then (Broyden-updated), to walk on from there."""

    k: int
    sign: float
    last: Point
    reason: str
    jac: np.ndarray
    solves: int


def walk(start: Point, k: int, sign: float, jac: np.ndarray, threshold: float, max_solves: int,
         solve_near: SolveNear, step: float | None = None) -> WalkEnd:
    """Move parameter k away from `start` (the others following the linearised valley), each step
    solved from the last; a step that leaves the region is corrected once by a Gauss-Newton step in
    the other parameters, else halved. A parameter on a face of the box is held there and the
    valley followed in the others, so the walk goes on along the face (the set's part there held
    two of four truths the walks had missed, docs/inverse.md). The Jacobian is kept current by
    Broyden updates from the solved steps (no extra solves). The parameters that follow move at
    most MAX_STEP per step: a valley slope larger than that (a parameter the profile hardly pins
    against one it pins) sent steps across the box, which no warm start reached."""
    d = start.u.size
    p, solves = start, 0
    cov = covariance(jac)
    if step is None:
        step = 0.5 * math.sqrt(max(threshold - start.chi2, 1.0) * cov[k, k])
    h = sign * float(np.clip(abs(step), 0.01, MAX_STEP))
    failed = ""  # why the last try did not land inside the region
    while True:
        if solves >= max_solves:
            return WalkEnd(k, sign, p, "budget", jac, solves)
        if abs(h) < MIN_STEP:
            return WalkEnd(k, sign, p, failed or "region", jac, solves)
        # a parameter on a face of the box cannot follow the valley out of it: the valley is
        # then the one of the parameters still free (the walk goes on along the face)
        free = [i for i in range(d) if i == k or 1e-9 < p.u[i] < 1.0 - 1e-9]
        others = [i for i in free if i != k]
        cov = covariance(jac[:, free])
        kk = free.index(k)
        slope = np.zeros(d)
        slope[free] = cov[:, kk] / cov[kk, kk]
        target = float(np.clip(p.u[k] + h, 0.0, 1.0))
        if abs(target - p.u[k]) < 1e-9:
            return WalkEnd(k, sign, p, "range", jac, solves)
        delta = (target - p.u[k]) * slope
        follow = float(np.max(np.abs(np.delete(delta, k)))) if d > 1 else 0.0
        if follow > MAX_STEP:
            delta *= MAX_STEP / follow
        q = solve_near(p.u + delta, p, "walk")
        solves += 1
        if q is not None:
            jac = broyden(jac, p, q)
        if q is not None and q.chi2 > threshold and others:
            gn = np.linalg.lstsq(jac[:, others], -q.signed, rcond=None)[0]
            u2 = q.u.copy()
            u2[others] += gn
            q2 = solve_near(u2, q, "walk")
            solves += 1
            if q2 is not None:
                jac = broyden(jac, q, q2)
                if q2.chi2 < q.chi2:
                    q = q2
        if q is not None and q.chi2 <= threshold:
            p, failed = q, ""
            h *= 1.5
        else:
            failed = "no_shape" if q is None else "region"
            h *= 0.5


def explore(centre: Point, jac: np.ndarray | None, threshold: float, walk_solves: int,
            solve_near: SolveNear) -> list[WalkEnd]:
    """Walk the region chi2 <= threshold round a consistent optimum: for each parameter, both
    ways along the valley floor (profile walks), to where it leaves the region, the box, or the
    branch's shapes, or its solves run out."""
    d = centre.u.size
    if centre.chi2 > threshold:
        return []
    jac = usable_jacobian(jac, centre.signed.size, d)
    return [walk(centre, k, sign, jac.copy(), threshold, walk_solves, solve_near)
            for k in range(d) for sign in (1.0, -1.0)]


def walk_on(ends: list[WalkEnd], threshold: float, walk_solves: int, solve_near: SolveNear) -> list[WalkEnd]:
    """Walk on from every walk that stopped with its solves spent, inside the region (`budget`),
    from its last point with its own Jacobian: where the set's best point lies at its own
    interval's end, or the set is a thin line, the first walks have not found the region's end."""
    return [walk(e.last, e.k, e.sign, e.jac.copy(), threshold, walk_solves, solve_near) if e.reason == "budget" else e
            for e in ends]


def widen(pool: list, jac: np.ndarray | None, threshold: float, count: int, rng: np.random.Generator,
          solve_near: SolveNear) -> None:
    """Up to `count` samples round the set's members (a member drawn at random, a point inside its own
    share of the region: the linearised ellipsoid of what its chi2 leaves below the bound), each
    solved from that member; those inside join `pool`. Walks follow the valley's floor, so a set
    of walks alone is a thin line; these fill its width (samples round the optimum alone left the
    region's far parts empty, and far from any solved shape half of them failed)."""
    if not pool:
        return
    d = pool[0].u.size
    root = covariance_root(covariance(usable_jacobian(jac, pool[0].signed.size, d)))
    fails = 0
    for _ in range(count):
        if fails >= SAMPLE_FAILS:
            return
        m = pool[int(rng.integers(len(pool)))]
        room = threshold - m.chi2
        if room <= 0:
            continue
        z = rng.normal(size=d)
        z *= rng.uniform() ** (1.0 / d) / np.linalg.norm(z)
        delta = math.sqrt(room) * (root @ z)
        big = float(np.max(np.abs(delta)))
        if big > SAMPLE_STEP:
            delta *= SAMPLE_STEP / big
        u = np.clip(m.u + delta, 0.0, 1.0)
        s = solve_near(u, m, "sample")
        fails = 0 if s is not None else fails + 1
        if s is not None and s.chi2 <= threshold:
            pool.append(s)


def usable_jacobian(jac: np.ndarray | None, n: int, d: int) -> np.ndarray:
    """The Jacobian, or a stand-in (100 sigma per unit of the box) where there is none."""
    if jac is None or not np.all(np.isfinite(jac)):
        return np.eye(n, d) * 100.0
    return jac


def covariance(jac: np.ndarray) -> np.ndarray:
    """(J^T J)^-1 with a small ridge: a parameter the shape does not pin down gets a large
    variance (its region reaches the box) rather than an infinite one."""
    hess = jac.T @ jac
    d = hess.shape[0]
    return np.linalg.inv(hess + 1e-3 * np.eye(d) + 1e-9 * float(np.trace(hess)) * np.eye(d))


def covariance_root(cov: np.ndarray) -> np.ndarray:
    """A square root of a covariance from its eigendecomposition (symmetrised, negative round-off
    clipped): a Cholesky factor of the inverse above failed on a Jacobian of widely different
    column scales ("Matrix is not positive definite", a profile with the pressure models)."""
    w, v = np.linalg.eigh(0.5 * (cov + cov.T))
    return v * np.sqrt(np.clip(w, 0.0, None))


def broyden(jac: np.ndarray, a: Point, b: Point) -> np.ndarray:
    du = b.u - a.u
    nn = float(du @ du)
    if nn < 1e-16:
        return jac
    return jac + np.outer((b.signed - a.signed) - jac @ du, du) / nn
