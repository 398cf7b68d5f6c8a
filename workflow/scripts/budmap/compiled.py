"""The compiled solver backend: budmap.kernel called with budmap's problems, compiled once per
machine.

`solver.backend: compiled` (the default; `SolverPreset.backend`) solves with budmap.kernel, a
numba translation of budmap.bvp's solve_bvp and of the a-posteriori check; `numpy` keeps
budmap.bvp and budmap.helfrich as the reference path. Both give the same meshes, iterations,
statuses and work counts, and shapes that agree to rounding (tests/test_kernel.py).

Compiled once per machine: numba caches the machine code on disk (`cache_dir()`: beside the
sources in `__pycache__/` where that is writable, else numba's per-user cache; NUMBA_CACHE_DIR
overrides both). The first process that needs the kernel and finds no cache compiles it (about a
minute on one core) and says so on stderr; every later process loads it in well under a second.
`budmap compile` (and the workflow's first rule, compile_solver) does it ahead of any solve.
Nothing here is imported with the numpy backend: numba is loaded only where it is used.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from .params import R0_NM

BACKENDS = ("compiled", "numpy")
N_PROFILE = 50  # budmap.shapes.N_PROFILE (tests/test_kernel.py checks they agree)
DEFAULT_BACKEND = "compiled"

_kernel = None

LINEAR_SOLVER = 0
"""budmap.kernel's banded solves: OWN_LU (0, the default), LAPACK_LU (1) or OWN_LU_OWN_SOLVES (2)
(benchmarks/kernel.py compares them)."""


def _announce(_event=None) -> None:
    """Say once per process that the kernel is being compiled (numba's compile event fires
    only on a cache miss)."""
    global _announced
    if not _announced:
        _announced = True
        print(f"budmap: compiling the solver kernel (once per machine; cached in {cache_dir()}) ...",
              file=sys.stderr, flush=True)


_announced = False


def kernel():
    """budmap.kernel, imported (and so loaded from numba's cache, or compiled) on first use."""
    global _kernel
    if _kernel is None:
        from numba.core import event

        class _Listener(event.Listener):
            def on_start(self, ev):
                # (budmap.kernel's functions only: a user's own numba code is not the kernel)
                func = getattr(ev.data.get("dispatcher"), "py_func", None)
                if getattr(func, "__module__", None) == "budmap.kernel":
                    _announce()

            def on_end(self, ev):
                pass

        event.register("numba:compile", _Listener())
        from . import kernel as k

        _kernel = k
    return _kernel


def cache_dir() -> str:
    """Where numba keeps (or will keep) the kernel's machine code."""
    from . import kernel as k

    return k.solve_bvp.stats.cache_path


POLE_SPAN = 0.1  # budmap.mesh.POLE_SPAN (tests/test_kernel.py checks they agree)


def parameters(prob, C0: float | None = None) -> np.ndarray:
    """The problem's dimensionless parameters as budmap.kernel reads them (C0 replaced if given)."""
    d = prob.d
    return np.array([d.C0 if C0 is None else float(C0), d.g, d.a0, d.delta, d.p, d.dkg, d.lam, prob.eps,
                     d.a_max, POLE_SPAN * prob.eps**2])


def _c(a) -> np.ndarray:
    """A C-contiguous, writable float64 array (one compiled signature for every call)."""
    a = np.asarray(a, dtype=float)
    if a.flags.c_contiguous and a.flags.writeable:
        return a
    return np.array(a, dtype=float, order="C")


_Spline = None


def spline(x: np.ndarray, c: np.ndarray):
    """The kernel's interpolant as scipy's PPoly (breakpoints x, coefficients (4, m - 1, n)):
    sol(x) and sol(x, 1) give an (n, len(x)) array, as solve_bvp's sol does, evaluated by the
    kernel (scipy's evaluation, bit for bit: tests/test_kernel.py) without PPoly's Python-level
    overhead; every other PPoly method is scipy's."""
    global _Spline
    if _Spline is None:
        from scipy.interpolate import PPoly

        class Spline(PPoly):
            def __call__(self, x, nu=0, extrapolate=None):
                if (nu == 0 or nu == 1) and extrapolate is None and isinstance(x, np.ndarray) and x.ndim == 1:
                    return (_kernel or kernel()).spline_values(self._x, self._c, _c(x), int(nu))
                return super().__call__(x, nu, extrapolate)

        _Spline = Spline
    return _Spline.construct_fast(c, x, extrapolate=True, axis=1)


def spline_arrays(sol) -> tuple[np.ndarray, np.ndarray]:
    """(breakpoints, coefficients (4, m - 1, 6)) of a shape's interpolant: a PPoly from either
    backend, or budmap.arclength's first-six-components view of one."""
    inner = getattr(sol, "_sol", sol)
    # (PPoly's private arrays: its x and c properties pass them through the array-API layer)
    return _c(inner._x), np.ascontiguousarray(inner._c[:, :, :6], dtype=float)


class Timeout(Exception):
    """The deadline passed inside the kernel."""


_EMPTY1 = np.empty(0)
_EMPTY3 = np.empty((4, 0, 6))


def _result(status, x, y, f, p, c, rms, niter, has_p: bool):
    from scipy.optimize import OptimizeResult  # (loaded by then: imports cost a dict lookup)

    from .bvp import MESSAGES

    k = _kernel or kernel()
    if status == k.STATUS_TIME:
        raise Timeout
    sol = spline(x, c) if c.shape[1] else None
    return OptimizeResult(sol=sol, p=p if has_p else None, x=x, y=y, yp=f if sol is not None else None,
                          rms_residuals=rms if sol is not None else None, niter=int(niter), status=int(status),
                          message=MESSAGES[int(status)], success=status == 0)


def solve_shape_bvp(prob, a, u_guess, tol, bc_tol, max_nodes, stall, analytic, deadline):
    """budmap.bvp.solve_bvp on the shape problem: (result, work), work = the analytic
    Jacobian's points (what budmap.solve counts). Raises Timeout past the deadline."""
    k = _kernel or kernel()
    out = k.solve_bvp(k.SHAPE, parameters(prob), _EMPTY1, _EMPTY1, _EMPTY3, _EMPTY1, _EMPTY3, 1.0,
                      _c(a).copy(), np.array(u_guess, dtype=float, order="C"), np.empty(0), float(tol),
                      float(bc_tol), int(max_nodes), 0.0 if stall is None else float(stall), bool(analytic),
                      np.inf if deadline is None else float(deadline), LINEAR_SOLVER)
    return _result(*out[:7], out[7], False), int(out[8])


def solve_arc_bvp(prob, sol1, sol0, norm, ds, C1, tau_C, a, guess, C0_guess, tol, bc_tol, max_nodes, deadline):
    """budmap.bvp.solve_bvp on budmap.arclength's extended problem (7 states, C0 unknown)."""
    k = kernel()
    x1, c1 = spline_arrays(sol1)
    x0, c0 = spline_arrays(sol0)
    out = k.solve_bvp(k.ARC, parameters(prob), np.array([ds, C1, tau_C], dtype=float), x1, c1, x0, c0,
                      float(norm), _c(a).copy(), np.array(guess, dtype=float, order="C"),
                      np.array([C0_guess], dtype=float), float(tol), float(bc_tol), int(max_nodes), 0.0, True,
                      float(deadline), LINEAR_SOLVER)
    return _result(*out[:7], out[7], True), int(out[8])


def check_residual(prob, sol, nodes, C0: float | None = None):
    """budmap.solve.check_residual, compiled: (max, points, per-point max)."""
    k = kernel()
    x, c = spline_arrays(sol)
    resid, pts, r = k.check_residual(parameters(prob, C0), k.EDGE_OFFSETS, x, c, _c(nodes))
    return float(resid), pts, r


def check_and_summarise(prob, sol, nodes, tol: float):
    """check_residual, plus (where the shape passes, max <= tol) budmap.shapes.summarise's
    numbers from the same evaluations: (max, points, per-point max, summary or None)."""
    k = _kernel or kernel()
    x, c = spline_arrays(sol)
    out = k.check_and_summarise(parameters(prob), k.EDGE_OFFSETS, x, c, _c(nodes), R0_NM, N_PROFILE, float(tol))
    return float(out[0]), out[1], out[2], out[4:] if out[3] else None


def crosses_itself(x, y, psi, n_points: int) -> bool:
    """budmap.shapes.crosses_itself, compiled."""
    return bool(kernel().crosses_itself(_c(x), _c(y), _c(psi), int(n_points)))


def summary(prob, sol, nodes, R0: float, n_profile: int):
    """budmap.shapes.summarise's numbers, compiled: max |psi| (rad), the neck's x, the height, the
    energy (kappa0 units), the arc-length profile scaled by R0."""
    k = kernel()
    x, c = spline_arrays(sol)
    return k.summary(parameters(prob), k.EDGE_OFFSETS, x, c, _c(nodes), float(R0), int(n_profile))


def warm(log=None) -> dict:
    """Load the kernel from numba's cache, or compile it, by solving two small problems (a
    shape and an arclength step, every signature the solver calls); returns what happened."""
    t0 = time.perf_counter()
    kernel()
    from .arclength import ArcPoint, solve_arclength
    from .helfrich import Problem, flat_state
    from .mesh import graded_mesh
    from .params import MembraneParams
    from .presets import get_preset
    from .solve import solve_shape

    preset = get_preset("balanced", backend="compiled")
    shapes = []
    for c0 in (0.0, 0.004):
        prob = Problem(MembraneParams(radius_nm=50.0, tension_pN_per_nm=0.05, c0_per_nm=c0).dimensionless(), eps=preset.eps)
        a = graded_mesh(prob, 40, preset.edge_spacing, preset.edge_halfwidth, 4)
        shapes.append(ArcPoint(prob.d.C0, solve_shape(prob, a, flat_state(prob, a), preset)))
    solve_arclength(Problem(MembraneParams(radius_nm=50.0, tension_pN_per_nm=0.05).dimensionless(), eps=preset.eps),
                    shapes[0], shapes[1], 0.01, preset, time.process_time() + 60.0)
    # the forward-difference Jacobian (the paper preset)
    solve_shape(prob, a, flat_state(prob, a), get_preset("balanced", backend="compiled", analytic_jacobian=False))
    # what a record keeps (budmap.shapes)
    from .shapes import crosses_itself, summarise

    res = shapes[1].result
    summarise(prob, res.sol, res.a, backend="compiled")
    check_and_summarise(prob, res.sol, res.a, 1.0)
    check_residual(prob, res.sol, res.a)  # (what an arclength step's check calls)
    res.sol(res.a)  # (the interpolant's evaluation: budmap.kernel.spline_values)
    res.sol(res.a, 1)
    crosses_itself(np.cos(res.a), np.sin(res.a), 4 * res.a / res.a[-1], backend="compiled")
    stats = compile_stats()
    info = {"seconds": time.perf_counter() - t0, "compiled": stats["misses"] > 0, "cache_dir": cache_dir(),
            "numba": __import__("numba").__version__, **stats}
    if log is not None:
        log.info("solver kernel %s in %.1f s (cache %s)", "compiled" if info["compiled"] else "loaded from cache",
                 info["seconds"], info["cache_dir"])
    return info


def ENTRY_POINTS(k):
    """The kernel functions Python calls (each cached on its own, with its callees compiled in)."""
    return (k.solve_bvp, k.check_residual, k.check_and_summarise, k.summary, k.crosses_itself, k.spline_values)


def compile_stats() -> dict:
    """Cache hits and misses (compilations) of the kernel's entry points in this process."""
    k = kernel()
    hits = misses = 0
    for fn in ENTRY_POINTS(k):
        hits += sum(fn.stats.cache_hits.values())
        misses += sum(fn.stats.cache_misses.values())
    return {"hits": hits, "misses": misses}
