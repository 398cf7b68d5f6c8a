"""One shape: a solve_bvp call, checked a posteriori, returned as a result with a status.

solve_bvp estimates its residual at a few points per mesh interval; a patch edge narrower
than an interval goes unseen and the solver can report success on a shape that is not a
solution. So no shape is accepted on solve_bvp's word: its residual is evaluated again on
points that resolve the pole and the patch edge (mesh.check_points), and a shape that fails
is re-solved on a refined mesh or reported as failed. A solution whose contour crosses itself
(the equations know nothing of self-contact) is reported as `self_crossing`, not as a shape.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from enum import Enum
from functools import partial

import numpy as np

from . import compiled, helfrich
from .bvp import solve_bvp
from .helfrich import PSI, X, Y, Problem
from .mesh import check_points
from .shapes import crosses_itself
from .presets import SolverPreset


class Status(str, Enum):
    CONVERGED = "converged"
    MAX_NODES = "max_nodes"  # solve_bvp status 1
    SINGULAR = "singular_jacobian"  # solve_bvp status 2
    BC_TOL = "bc_tolerance"  # solve_bvp status 3
    MEMORY = "memory_error"
    NON_FINITE = "non_finite"
    TIME_LIMIT = "time_limit"
    FAILED_CHECK = "failed_check"
    SELF_CROSSING = "self_crossing"  # a solution of the equations whose contour crosses itself
    NEWTON_STALLED = "newton_stalled"  # solve_bvp status 4: a try stopped early (its stall argument)
    NOT_REACHED = "not_reached"  # continuation stopped before this grid point


_BVP_STATUS = {1: Status.MAX_NODES, 2: Status.SINGULAR, 3: Status.BC_TOL, 4: Status.NEWTON_STALLED}


class _Timeout(Exception):
    pass


def cpu_deadline(seconds: float) -> float:
    """A deadline in this process's CPU time (time.process_time), not wall time: other jobs on a
    loaded machine cannot make a time limit bind, so the same inputs give the same results."""
    return time.process_time() + seconds


@dataclass
class ShapeResult:
    status: Status
    message: str
    bvp_converged: bool  # solve_bvp's own verdict, before the a-posteriori check
    a: np.ndarray | None = None  # mesh nodes
    u: np.ndarray | None = None  # state at the nodes, shape (6, m)
    sol: object | None = None  # the C1 cubic interpolant solve_bvp returns (PPoly)
    residual: float = float("nan")  # a-posteriori max relative residual
    seconds: float = 0.0
    niter: int = 0  # solve_bvp calls, refinements included
    work: int = 0  # Jacobian evaluations times mesh nodes: each is one sparse LU, the bulk of the
    # cost, so this counts the effort deterministically (budmap.folds budgets fold passing in it)
    backend: str = "numpy"  # which backend solved it (SolverPreset.backend): its records use the same
    summary: tuple | None = None  # (problem, numbers): what the compiled check also computed of the
    # shape for budmap.shapes.summarise (the same dense samples), which reuses them for that problem

    @property
    def converged(self) -> bool:
        return self.status is Status.CONVERGED

    @property
    def n_nodes(self) -> int:
        return 0 if self.a is None else int(self.a.size)


def check_residual(prob: Problem, sol, nodes: np.ndarray, backend: str = "numpy") -> tuple[float, np.ndarray, np.ndarray]:
    """Max relative ODE residual |u' - f(u)| / (1 + |f(u)|) on points that resolve pole and edge.

    Returns the maximum, the points and the per-point maximum over components. backend
    "compiled": the same check in budmap.kernel (the same points but for the last bit of a few
    pole points, which numpy's power rounds differently).
    """
    if backend == "compiled":
        return compiled.check_residual(prob, sol, nodes)
    pts = check_points(prob, nodes)
    u = sol(pts)
    du = sol(pts, 1)
    with np.errstate(all="ignore"):
        f = helfrich.rhs(prob, pts, u)
        r = np.max(np.abs(du - f) / (1.0 + np.abs(f)), axis=0)
    r = np.where(np.isfinite(r), r, np.inf)
    return float(r.max()), pts, r


def _refined(nodes: np.ndarray, pts: np.ndarray, r: np.ndarray, threshold: float) -> np.ndarray:
    """Add every check point whose residual exceeds the threshold, and its neighbours."""
    bad = np.flatnonzero(r > threshold)
    extra = pts[np.unique(np.clip(np.concatenate([bad - 1, bad, bad + 1]), 0, pts.size - 1))]
    return np.unique(np.concatenate([nodes, extra]))


def solve_shape(
    prob: Problem,
    a: np.ndarray,
    u_guess: np.ndarray,
    preset: SolverPreset,
    deadline: float | None = None,
    max_nodes: int | None = None,
    stall: float | None = None,
) -> ShapeResult:
    """Solve one shape from a guess on nodes a. Never raises for a failed solve.

    deadline: a cpu_deadline() past which the solve stops with status time_limit. The numpy
    backend checks it at every right-hand-side evaluation, the compiled one (preset.backend)
    before every Newton trial, so a compiled solve may overrun it by one trial (a few ms).
    max_nodes: a tighter node limit than the preset's (node_growth times the initial mesh).
    stall: stop a stalling Newton iteration on the first mesh (budmap.bvp.solve_bvp), status
    newton_stalled; for tries whose failure is cheap to recover from (a halving follows).
    """
    t0 = time.perf_counter()
    max_nodes = int(min(preset.node_limit, preset.node_growth * a.size + 200, max_nodes or np.inf))
    solve = _compiled_solver if preset.backend == "compiled" else _numpy_solver
    work = [0]
    res = _solve_shape(prob, a, u_guess, preset, max_nodes, partial(solve, prob, preset, deadline, max_nodes, work),
                       stall, t0)
    res.work = work[0]
    res.backend = preset.backend
    return res


def _numpy_solver(prob, preset, deadline, max_nodes, work, a, u_guess, stall):
    """budmap.bvp.solve_bvp on the shape problem; work[0] += the analytic Jacobian's points."""
    def fun(x, y):
        if deadline is not None and time.process_time() > deadline:
            raise _Timeout
        return helfrich.rhs(prob, x, y)

    def fun_jac(x, y):
        work[0] += x.size
        return helfrich.jac(prob, x, y)

    kwargs = dict(tol=preset.tol, bc_tol=preset.bc_tol, max_nodes=max_nodes)
    if preset.analytic_jacobian:
        kwargs.update(fun_jac=fun_jac, bc_jac=partial(helfrich.bc_jac, prob))
    with np.errstate(all="ignore"):
        return solve_bvp(fun, partial(helfrich.bc, prob), a, u_guess, stall=stall, **kwargs)


def _compiled_solver(prob, preset, deadline, max_nodes, work, a, u_guess, stall):
    """The same solve in budmap.kernel."""
    try:
        res, jac_points = compiled.solve_shape_bvp(prob, a, u_guess, preset.tol, preset.bc_tol, max_nodes, stall,
                                                   preset.analytic_jacobian, deadline)
    except compiled.Timeout:
        raise _Timeout from None
    work[0] += jac_points
    return res


def _solve_shape(prob, a, u_guess, preset, max_nodes, solve, stall, t0) -> ShapeResult:
    niter = 0
    for attempt in range(preset.max_refinements + 1):
        niter += 1
        try:
            # (a re-solve after a failed check starts from a solution: no stall test)
            res = solve(a, u_guess, stall if attempt == 0 else None)
        except _Timeout:
            return ShapeResult(Status.TIME_LIMIT, "time limit reached inside solve_bvp", False,
                               seconds=time.perf_counter() - t0, niter=niter)
        except MemoryError:
            return ShapeResult(Status.MEMORY, "MemoryError in solve_bvp's factorisation", False,
                               seconds=time.perf_counter() - t0, niter=niter)
        except (np.linalg.LinAlgError, ValueError, FloatingPointError, ZeroDivisionError) as exc:
            return ShapeResult(Status.SINGULAR, f"{type(exc).__name__}: {exc}", False,
                               seconds=time.perf_counter() - t0, niter=niter)
        seconds = time.perf_counter() - t0
        if res.status != 0:
            message = res.message
            if res.status == 1 and max_nodes == preset.node_limit < preset.max_nodes:
                message += f" ({max_nodes} nodes: the limit memory_mb = {preset.memory_mb:g} sets)"
            return ShapeResult(_BVP_STATUS.get(res.status, Status.SINGULAR), message, False,
                               res.x, res.y, res.sol, seconds=seconds, niter=niter)
        if not np.all(np.isfinite(res.y)):
            return ShapeResult(Status.NON_FINITE, "non-finite values in the solution", True,
                               res.x, res.y, res.sol, seconds=seconds, niter=niter)
        summary = None
        if preset.backend == "compiled":
            resid, pts, r, summary = compiled.check_and_summarise(prob, res.sol, res.x, preset.check_tol)
        else:
            resid, pts, r = check_residual(prob, res.sol, res.x)
        if resid <= preset.check_tol and crosses_itself(res.y[X], res.y[Y], res.y[PSI], preset.backend):
            return ShapeResult(Status.SELF_CROSSING, "the contour crosses itself: not a membrane shape", True,
                               res.x, res.y, res.sol, resid, time.perf_counter() - t0, niter)
        if resid <= preset.check_tol:
            return ShapeResult(Status.CONVERGED, "converged and passed the a-posteriori check", True,
                               res.x, res.y, res.sol, resid, time.perf_counter() - t0, niter,
                               summary=None if summary is None else (prob, summary))
        if attempt == preset.max_refinements or res.x.size >= max_nodes:
            break
        a = _refined(res.x, pts, r, preset.check_tol)
        u_guess = res.sol(a)
    return ShapeResult(
        Status.FAILED_CHECK,
        f"solve_bvp converged but the a-posteriori residual {resid:.3g} exceeds {preset.check_tol:.3g}",
        True, res.x, res.y, res.sol, resid, time.perf_counter() - t0, niter,
    )
