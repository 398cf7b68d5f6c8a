"""The search's last phase (budmap.inverse.Search): the region chi2 <= bound round a consistent
optimum, walked per parameter both ways along the valley floor (profile walks, Broyden-updated
Jacobian) and sampled inside its linearisation; every point a warm-started, checked solve."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .inverse import Solved


class Exploration:
    """Search's exploration phase; reads self.space, self.obs, self.budget, self.threshold, self.consistent and
    solves through self.solve_near and self.nearest."""

    def explore(self, centre: Solved, jac: np.ndarray | None, rng: np.random.Generator) -> None:
        """Walk the region chi2 <= threshold round a consistent optimum: for each parameter, both
        ways along the valley floor (profile walks) to where it leaves the region or the box;
        then samples inside the linearised region."""
        d = len(self.space.names)
        if centre.chi2 > self.threshold:
            return
        if jac is None or not np.all(np.isfinite(jac)):
            jac = np.eye(self.obs.n, d) * 100.0
        for k in range(d):
            for sign in (1.0, -1.0):
                self._walk(centre, k, sign, jac.copy())
        room = self.threshold - centre.chi2
        cov = _covariance(jac)
        chol = np.linalg.cholesky(cov) * math.sqrt(room)
        inside = [s for s in self.consistent if s.family == centre.family] or [centre]
        for _ in range(self.budget.samples):
            z = rng.normal(size=d)
            z *= rng.uniform() ** (1.0 / d) / np.linalg.norm(z)
            u = np.clip(centre.u + chol @ z, 0.0, 1.0)
            s = self.solve_near(u, self.nearest(u, pool=inside), "sample")
            if s is not None and s.chi2 <= self.threshold:
                inside.append(s)

    def _walk(self, centre: Solved, k: int, sign: float, jac: np.ndarray) -> None:
        """Move parameter k away from the optimum (the others following the linearised valley),
        each step solved from the last; a step that leaves the region is corrected once by a
        Gauss-Newton step in the other parameters, else halved. A parameter on a face of the box
        is held there and the valley followed in the others, so the walk goes on along the face
        (the set's part there held two of four truths the walks had missed, docs/inverse.md). The
        Jacobian is kept current by Broyden updates from the solved steps (no extra solves)."""
        d = len(self.space.names)
        p, solves = centre, 0
        cov = _covariance(jac)
        h = sign * 0.5 * math.sqrt(max(self.threshold - centre.chi2, 1.0) * cov[k, k])
        h = float(np.clip(h, -0.3, 0.3)) or sign * 0.01
        while solves < self.budget.walk_solves and abs(h) >= 0.002:
            # a parameter on a face of the box cannot follow the valley out of it: the valley is
            # then the one of the parameters still free (the walk goes on along the face)
            free = [i for i in range(d) if i == k or 1e-9 < p.u[i] < 1.0 - 1e-9]
            others = [i for i in free if i != k]
            cov = _covariance(jac[:, free])
            kk = free.index(k)
            slope = np.zeros(d)
            slope[free] = cov[:, kk] / cov[kk, kk]
            target = float(np.clip(p.u[k] + h, 0.0, 1.0))
            if abs(target - p.u[k]) < 1e-9:
                return
            q = self.solve_near(p.u + (target - p.u[k]) * slope, p, "walk")
            solves += 1
            if q is not None:
                jac = _broyden(jac, p, q)
            if q is not None and q.chi2 > self.threshold and others:
                step = np.linalg.lstsq(jac[:, others], -q.signed, rcond=None)[0]
                u2 = q.u.copy()
                u2[others] += step
                q2 = self.solve_near(u2, q, "walk")
                solves += 1
                if q2 is not None:
                    jac = _broyden(jac, q, q2)
                    if q2.chi2 < q.chi2:
                        q = q2
            if q is not None and q.chi2 <= self.threshold:
                p = q
                h *= 1.5
            else:
                h *= 0.5


def _covariance(jac: np.ndarray) -> np.ndarray:
    """(J^T J)^-1 with a small ridge: a parameter the shape does not pin down gets a large
    variance (its region reaches the box) rather than an infinite one."""
    hess = jac.T @ jac
    d = hess.shape[0]
    return np.linalg.inv(hess + 1e-3 * np.eye(d) + 1e-9 * float(np.trace(hess)) * np.eye(d))


def _broyden(jac: np.ndarray, a: Solved, b: Solved) -> np.ndarray:
    du = b.u - a.u
    nn = float(du @ du)
    if nn < 1e-16:
        return jac
    return jac + np.outer((b.signed - a.signed) - jac @ du, du) / nn
