"""Pseudo-arclength steps in (shape, C0): the extended boundary-value problem a step solves.

C0 becomes an unknown parameter of solve_bvp and the arclength constraint, an integral, one more
state with two boundary conditions, so the extended problem is still a plain BVP with analytic
Jacobians (budmap.folds traces branches with it).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.integrate import trapezoid

from . import compiled, helfrich
from .bvp import solve_bvp
from .helfrich import PSI, X, Y, Problem
from .params import R0_NM
from .presets import SolverPreset
from .shapes import crosses_itself
from .solve import ShapeResult, Status, check_residual

ARC_WORK_WEIGHT = (7 / 6) ** 3
"""An arclength step's LU works on 7x7 blocks, a plain solve's on 6x6: dense block elimination
costs the cube of the block size (measured: 10.9 against 6.6 microseconds per node and Jacobian)."""


WEIGHTS = np.array([1.0, 1.0, 1.0, 1.0, 0.0, 0.0])
"""Components in the arclength norm: the geometry (x, y, psi, h), not L or the tension."""


def inner(a: np.ndarray, u: np.ndarray, v: np.ndarray, a_max: float) -> float:
    return float(trapezoid(np.sum(WEIGHTS[:, None] * u * v, axis=0), a) / a_max)


@dataclass
class ArcPoint:
    """A shape on the traced branch: its C0 (dimensionless) and its solution."""

    C0: float
    result: ShapeResult

    @property
    def c0_per_nm(self) -> float:
        return -self.C0 / R0_NM


def solve_arclength(prob: Problem, p0: ArcPoint, p1: ArcPoint, ds: float, preset: SolverPreset, deadline: float):
    """Pseudo-arclength step of length ds from p1 along the secant p0 -> p1 in (shape, C0).

    The constraint <(u - u1, C - C1), tau> = ds is an integral; it becomes a boundary-value
    problem with one more state w, w' = sum_i W_i (u_i - u1_i) tau_i / a_max, w(0) = 0 and
    w(a_max) = ds - (C - C1) tau_C, with C0 an unknown parameter of solve_bvp.

    deadline: a cpu_deadline(); the numpy backend checks it at every right-hand side, the
    compiled one (preset.backend) before every Newton trial.
    """
    a_max = prob.d.a_max
    a1 = p1.result.a
    du = p1.result.u - p0.result.sol(a1)
    dC = p1.C0 - p0.C0
    norm = np.sqrt(inner(a1, du, du, a_max) + dC * dC)
    if not np.isfinite(norm) or norm == 0.0:
        return ShapeResult(Status.SINGULAR, "degenerate tangent", False), np.nan
    tau_C = dC / norm
    sol1, sol0 = p1.result.sol, p0.result.sol
    if preset.backend == "compiled":
        return _compiled_step(prob, p1, sol1, sol0, norm, ds, tau_C, preset, deadline)
    cache: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}

    def at(x):
        """u1(x) and the tangent tau_u(x), once per point set: every Newton iteration on a mesh
        evaluates fun and fun_jac on the same nodes and midpoints."""
        key = x.tobytes()
        if key not in cache:
            if len(cache) >= 8:
                cache.clear()
            u1 = sol1(x)
            cache[key] = (u1, (u1 - sol0(x)) / norm)
        return cache[key]

    def tau_u(x):
        return at(x)[1]

    def fun(x, y, p):
        if time.process_time() > deadline:
            raise TimeoutError
        pr = helfrich.with_C0(prob, p[0])
        f = np.empty_like(y)
        f[:6] = helfrich.rhs(pr, x, y[:6])
        u1, tau = at(x)
        f[6] = np.sum(WEIGHTS[:, None] * (y[:6] - u1) * tau, axis=0) / a_max
        return f

    work = 0

    def fun_jac(x, y, p):
        nonlocal work
        work += x.size
        pr = helfrich.with_C0(prob, p[0])
        J = np.zeros((7, 7, x.size))
        J[:6, :6] = helfrich.jac(pr, x, y[:6])
        J[6, :6] = WEIGHTS[:, None] * tau_u(x) / a_max
        dp = np.zeros((7, 1, x.size))
        dp[:6, 0] = helfrich.dfdC0(pr, x, y[:6])
        return J, dp

    def bc(ya, yb, p):
        return np.concatenate([helfrich.bc(prob, ya[:6], yb[:6]), [ya[6], yb[6] - ds + (p[0] - p1.C0) * tau_C]])

    A6, B6 = helfrich.bc_jac(prob, None, None)

    def bc_jac(ya, yb, p):
        A = np.zeros((8, 7))
        B = np.zeros((8, 7))
        A[:6, :6], B[:6, :6] = A6, B6
        A[6, 6] = 1.0
        B[7, 6] = 1.0
        dp = np.zeros((8, 1))
        dp[7, 0] = tau_C
        return A, B, dp

    t0 = time.perf_counter()
    guess = np.vstack([p1.result.u + ds * tau_u(a1), np.linspace(0.0, ds - ds * tau_C * tau_C, a1.size)])
    # a diverging step fails fast: it may not grow the mesh much (the step is halved instead)
    max_nodes = int(min(preset.node_limit, 1.5 * a1.size + 100))
    res, C0 = _arc_solve(_numpy_solve(fun, bc, a1, guess, p1.C0 + ds * tau_C, fun_jac, bc_jac, preset, max_nodes),
                         preset, prob, t0)
    res.work = int(round(ARC_WORK_WEIGHT * work))
    return res, C0


def _compiled_step(prob, p1, sol1, sol0, norm, ds, tau_C, preset, deadline):
    """The same step in budmap.kernel: the last two shapes' interpolants go in as coefficients."""
    t0 = time.perf_counter()
    a1 = p1.result.a
    u1 = sol1(a1)
    guess = np.vstack([p1.result.u + ds * ((u1 - sol0(a1)) / norm), np.linspace(0.0, ds - ds * tau_C * tau_C, a1.size)])
    max_nodes = int(min(preset.node_limit, 1.5 * a1.size + 100))
    work = [0]

    def solve():
        res, jac_points = compiled.solve_arc_bvp(prob, sol1, sol0, norm, ds, p1.C0, tau_C, a1, guess,
                                                 p1.C0 + ds * tau_C, preset.tol, preset.bc_tol, max_nodes, deadline)
        work[0] = jac_points
        return res

    res, C0 = _arc_solve(solve, preset, prob, t0)
    res.work = int(round(ARC_WORK_WEIGHT * work[0]))
    return res, C0


def _numpy_solve(fun, bc, a1, guess, C0_guess, fun_jac, bc_jac, preset, max_nodes):
    def solve():
        with np.errstate(all="ignore"):
            return solve_bvp(fun, bc, a1, guess, p=[C0_guess], fun_jac=fun_jac, bc_jac=bc_jac,
                             tol=preset.tol, bc_tol=preset.bc_tol, max_nodes=max_nodes)
    return solve


def _arc_solve(solve, preset, prob, t0):
    try:
        res = solve()
    except (TimeoutError, compiled.Timeout):
        return ShapeResult(Status.TIME_LIMIT, "time limit in arclength step", False, seconds=time.perf_counter() - t0), np.nan
    except (MemoryError, np.linalg.LinAlgError, ValueError, FloatingPointError) as exc:
        return ShapeResult(Status.SINGULAR, f"{type(exc).__name__}: {exc}", False, seconds=time.perf_counter() - t0), np.nan
    C0 = float(res.p[0])
    if res.status != 0 or not np.all(np.isfinite(res.y)):
        return ShapeResult(Status.MAX_NODES if res.status == 1 else Status.SINGULAR, res.message, False,
                           seconds=time.perf_counter() - t0), C0
    # the shape alone, as a 6-state solution, checked a posteriori like any other
    p6 = helfrich.with_C0(prob, C0)
    if preset.backend == "compiled":  # (the same values as _Sub's: a PPoly of the first six components)
        sol = compiled.spline(res.x, np.ascontiguousarray(res.sol.c[:, :, :6]))
    else:
        sol = _Sub(res.sol)
    shape = ShapeResult(Status.CONVERGED, "pseudo-arclength step", True, res.x, res.y[:6], sol,
                        seconds=time.perf_counter() - t0, backend=preset.backend)
    resid, _, _ = check_residual(p6, shape.sol, res.x, preset.backend)
    shape.residual = resid
    if resid > preset.check_tol:
        shape.status = Status.FAILED_CHECK
    elif crosses_itself(shape.u[X], shape.u[Y], shape.u[PSI], preset.backend):
        shape.status = Status.SELF_CROSSING
    return shape, C0


class _Sub:
    """The first six components of a 7-state solve_bvp interpolant."""

    def __init__(self, sol):
        self._sol = sol

    def __call__(self, x, nu=0):
        return self._sol(x, nu)[:6]
