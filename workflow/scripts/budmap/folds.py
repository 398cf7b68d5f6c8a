"""Continuation through folds in c0: every branch met on the way kept, folds located and verified.

Natural continuation in c0 stops where the branch turns back (snap-through from an open U to
a closed omega). When a c0 step fails, the trace switches to pseudo-arclength continuation in
(shape, C0): C0 becomes an unknown parameter of solve_bvp and the arclength constraint, an
integral, becomes one more state with two boundary conditions, so the extended problem is
still a plain BVP with analytic Jacobians. Each turning point of c0 along the arc is a fold;
every requested c0 grid point the arc crosses is solved at exactly that c0; once c0 grows
again after an even number of folds (the stable branch beyond the snap-through) the trace
hands back to the cheaper c0 control.

Why not control by the pole height (prescribe y(0), C0 unknown)? It was tried first: on
the 45 nm, 0.02 pN/nm patch the pole height saturates (162.7 nm) at the lower fold of the
omega branch, so it stops being monotone exactly where it is needed; arclength does not.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_bvp, trapezoid

from . import helfrich
from .continuation import Point, _advance, _initial, _problem
from .helfrich import Y, Problem
from .params import R0_NM, MembraneParams
from .presets import SolverPreset, get_preset
from .records import failure_record, shape_record
from .shapes import label_of
from .solve import ShapeResult, Status, check_residual, cpu_deadline, solve_shape


PINCH_GROWTH = 3
"""Folds of the U-to-omega snap-through happen on smooth shapes that need about the initial mesh;
a mesh grown past this factor means a pinching neck (a singular limit, not a fold)."""

FOLD_SEARCH_STEPS = 8
"""Arclength steps after a failed c0 step within which c0 must turn back; if it does not, the
failure was not a fold (a pinching neck, a lost branch) and the pass gives up."""

SAFETY_SHARE = 10.0
"""A safety net only: after the first failure the rest of the trace may take at most this many
times the CPU time the sweep up to it took. The work itself is bounded deterministically (arclength
steps per pass, mesh growth, folds), so the same combination gives the same branches on any
machine; the benchmark measures the cost (benchmarks/folds.py)."""


@dataclass(frozen=True)
class Fold:
    c0_per_nm: float
    height_nm: float
    label_before: str
    label_after: str
    branch_before: int
    branch_after: int


@dataclass
class BranchTrace:
    records: list[dict] = field(default_factory=list)
    folds: list[Fold] = field(default_factory=list)
    results: list[ShapeResult | None] = field(default_factory=list)
    seconds: float = 0.0


WEIGHTS = np.array([1.0, 1.0, 1.0, 1.0, 0.0, 0.0])
"""Components in the arclength norm: the geometry (x, y, psi, h), not L or the tension."""


def _inner(a: np.ndarray, u: np.ndarray, v: np.ndarray, a_max: float) -> float:
    return float(trapezoid(np.sum(WEIGHTS[:, None] * u * v, axis=0), a) / a_max)


@dataclass
class ArcPoint:
    """A shape on the traced branch: its C0 (dimensionless) and its solution."""

    C0: float
    result: ShapeResult

    @property
    def c0_per_nm(self) -> float:
        return -self.C0 / R0_NM


def _solve_arclength(prob: Problem, p0: ArcPoint, p1: ArcPoint, ds: float, preset: SolverPreset, deadline: float):
    """Pseudo-arclength step of length ds from p1 along the secant p0 -> p1 in (shape, C0).

    The constraint <(u - u1, C - C1), tau> = ds is an integral; it becomes a boundary-value
    problem with one more state w, w' = sum_i W_i (u_i - u1_i) tau_i / a_max, w(0) = 0 and
    w(a_max) = ds - (C - C1) tau_C, with C0 an unknown parameter of solve_bvp.
    """
    a_max = prob.d.a_max
    a1 = p1.result.a
    du = p1.result.u - p0.result.sol(a1)
    dC = p1.C0 - p0.C0
    norm = np.sqrt(_inner(a1, du, du, a_max) + dC * dC)
    if not np.isfinite(norm) or norm == 0.0:
        return ShapeResult(Status.SINGULAR, "degenerate tangent", False), np.nan
    tau_C = dC / norm
    sol1, sol0 = p1.result.sol, p0.result.sol

    def tau_u(x):
        return (sol1(x) - sol0(x)) / norm

    def fun(x, y, p):
        if time.process_time() > deadline:
            raise TimeoutError
        pr = helfrich.with_C0(prob, p[0])
        f = np.empty_like(y)
        f[:6] = helfrich.rhs(pr, x, y[:6])
        f[6] = np.sum(WEIGHTS[:, None] * (y[:6] - sol1(x)) * tau_u(x), axis=0) / a_max
        return f

    def fun_jac(x, y, p):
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
    max_nodes = int(min(preset.max_nodes, 1.5 * a1.size + 100))
    try:
        with np.errstate(all="ignore"):
            res = solve_bvp(fun, bc, a1, guess, p=[p1.C0 + ds * tau_C], fun_jac=fun_jac, bc_jac=bc_jac,
                            tol=preset.tol, bc_tol=preset.bc_tol, max_nodes=max_nodes)
    except TimeoutError:
        return ShapeResult(Status.TIME_LIMIT, "time limit in arclength step", False, seconds=time.perf_counter() - t0), np.nan
    except (MemoryError, np.linalg.LinAlgError, ValueError, FloatingPointError) as exc:
        return ShapeResult(Status.SINGULAR, f"{type(exc).__name__}: {exc}", False, seconds=time.perf_counter() - t0), np.nan
    C0 = float(res.p[0])
    if res.status != 0 or not np.all(np.isfinite(res.y)):
        return ShapeResult(Status.MAX_NODES if res.status == 1 else Status.SINGULAR, res.message, False,
                           seconds=time.perf_counter() - t0), C0
    # the shape alone, as a 6-state solution, checked a posteriori like any other
    p6 = helfrich.with_C0(prob, C0)
    shape = ShapeResult(Status.CONVERGED, "pseudo-arclength step", True, res.x, res.y[:6], _Sub(res.sol), seconds=time.perf_counter() - t0)
    resid, _, _ = check_residual(p6, shape.sol, res.x)
    shape.residual = resid
    if resid > preset.check_tol:
        shape.status = Status.FAILED_CHECK
    return shape, C0


class _Sub:
    """The first six components of a 7-state solve_bvp interpolant."""

    def __init__(self, sol):
        self._sol = sol

    def __call__(self, x, nu=0):
        return self._sol(x, nu)[:6]


def _label(res: ShapeResult) -> str:
    return label_of(float(np.degrees(np.max(np.abs(res.u[helfrich.PSI])))))


def trace_branches(params: MembraneParams, c0_grid_per_nm, preset: str | SolverPreset = "balanced",
                   max_folds: int = 2, max_arc_steps: int = 80, label_policy: str = "first") -> BranchTrace:
    """Sweep the grid in c0, passing folds by pseudo-arclength. One record per solution found at a
    grid point (branch_id counts folds passed), one failure record where none was found."""
    preset = get_preset(preset)
    grid = np.asarray(c0_grid_per_nm, dtype=float)
    out = BranchTrace()
    found: dict[int, list[tuple[dict, ShapeResult]]] = {s: [] for s in range(grid.size)}
    t_start = time.perf_counter()

    def record(step: int, c0: float, res: ShapeResult, branch: int, seconds: float) -> None:
        rec = shape_record(params, step, c0, _problem(params, c0, preset), res, seconds, branch_id=branch, primary=False)
        found[step].append((rec, res))

    cpu_start = time.process_time()
    first = _initial(params, preset, cpu_deadline(preset.time_limit_s))
    reason = f"no shape at c0 = 0: {first.result.status.value}: {first.result.message}"
    branch = 0
    deadline = float("inf")  # set at the first failure (SAFETY_SHARE)
    if first.result.converged:
        history = [first]
        k = 0  # next grid index to reach
        if grid[0] == 0.0:
            record(0, 0.0, first.result, 0, first.result.seconds)
            k = 1
        while k < grid.size and time.process_time() < deadline:
            # natural continuation in c0 while it works
            t_step = time.perf_counter()
            res, history = _advance(params, preset, history, grid[k], min(cpu_deadline(preset.time_limit_s), deadline))
            if res.converged and history[-1].c0_per_nm == grid[k]:
                record(k, grid[k], res, branch, time.perf_counter() - t_step)
                k += 1
                continue
            reason = f"continuation in c0 failed after c0 = {history[-1].c0_per_nm:.6g} 1/nm ({res.status.value})"
            if deadline == float("inf"):
                deadline = time.process_time() + SAFETY_SHARE * (time.process_time() - cpu_start)
            if len(out.folds) >= max_folds or history[-1].result.n_nodes > PINCH_GROWTH * first.result.n_nodes:
                break  # (a mesh grown this much means a pinching neck, which no fold passing helps)
            # pass the fold by pseudo-arclength continuation from the last accepted shapes
            passed = _pass_folds(params, preset, history, grid, branch, record, out, deadline, max_arc_steps,
                                 PINCH_GROWTH * first.result.n_nodes)
            if passed is None:
                break
            history, branch, k = passed
            reason = f"branch lost after {len(out.folds)} fold(s)"
        if time.process_time() >= deadline:
            reason += "; time safety net reached"
    out.seconds = time.perf_counter() - t_start
    for s, c0 in enumerate(grid):
        sols = found[s]
        if not sols:
            rec = failure_record(params, s, c0, Status.NOT_REACHED if first.result.converged else first.result.status,
                                 reason, time.perf_counter())
            out.records.append(rec)
            out.results.append(None)
            continue
        for rec, res in sols:
            out.records.append(rec)
            out.results.append(res)
    choose_primary_records(out.records, "first")
    return out


def _pass_folds(params, preset, history: list[Point], grid, branch, record, out: BranchTrace, budget, max_steps, node_cap):
    """Pseudo-arclength continuation from the end of `history` until c0 grows again after an even
    number of folds (then hand back to c0 control) or the branch leaves the grid's c0 range.

    Returns (history for c0 control, branch id, next grid index) or None when the branch is lost.
    """
    if len(history) < 2:
        return None
    prob = _problem(params, 0.0, preset)
    pts = [ArcPoint(-R0_NM * p.c0_per_nm, p.result) for p in history[-2:]]
    a1 = pts[-1].result.a
    du = pts[-1].result.u - pts[-2].result.sol(a1)
    dC = pts[-1].C0 - pts[-2].C0
    ds = 0.5 * float(np.sqrt(_inner(a1, du, du, prob.d.a_max) + dC * dC))
    ds_max, ds_min = 8.0 * ds, ds / 16.0
    accepted = 0
    direction = 1.0  # sign of dc0 along the trace: growing when the natural sweep failed
    c0_lo, c0_hi = grid[0], grid[-1]
    folds_here = 0
    rising = 0  # consecutive steps with c0 growing
    for _ in range(max_steps):
        if time.process_time() > budget:
            return None
        res, C0 = _solve_arclength(prob, pts[-2], pts[-1], ds, preset, min(cpu_deadline(preset.time_limit_s), budget))
        if not res.converged:
            ds *= 0.5
            if ds < ds_min:
                return None
            continue
        if res.n_nodes > node_cap:
            return None
        accepted += 1
        if folds_here == 0 and accepted > FOLD_SEARCH_STEPS:
            return None  # the natural sweep failed for another reason than a fold
        new = ArcPoint(C0, res)
        last, prev = pts[-1], pts[-2]
        dc = new.c0_per_nm - last.c0_per_nm
        if dc * direction < 0:
            # c0 turned back: a fold at the extreme of the three latest points
            fold = max((prev, last, new), key=lambda p: p.c0_per_nm * direction)
            out.folds.append(Fold(fold.c0_per_nm, float(fold.result.u[Y, 0] * R0_NM),
                                  _label(prev.result), _label(new.result), branch, branch + 1))
            branch += 1
            folds_here += 1
            direction = -direction
        # every requested grid point this piece of branch crosses, solved at exactly that c0
        lo, hi = sorted((last.c0_per_nm, new.c0_per_nm))
        for s in np.flatnonzero((grid > lo) & (grid <= hi)):
            g = float(grid[s])
            w = (g - last.c0_per_nm) / dc
            u_g = (1 - w) * last.result.sol(res.a) + w * res.u
            t_g = time.perf_counter()
            sol_g = solve_shape(_problem(params, g, preset), res.a, u_g, preset, min(cpu_deadline(preset.time_limit_s), budget))
            if sol_g.converged:
                record(int(s), g, sol_g, branch, time.perf_counter() - t_g)
        pts = [last, new]
        rising = rising + 1 if dc > 0 else 0
        ds = min(ds * 1.3, ds_max)
        if new.c0_per_nm > c0_hi or new.c0_per_nm < c0_lo:
            return None
        if folds_here >= 2 and folds_here % 2 == 0 and rising >= 2:
            # growing in c0 again on a branch past an even number of folds: back to c0 control
            hist = [Point(p.c0_per_nm, p.result) for p in pts]
            return hist, branch, int(np.searchsorted(grid, new.c0_per_nm, side="right"))
    return None


def choose_primary_records(records: list[dict], policy: str = "first") -> list[dict]:
    """Mark, per grid point, the row that labels it: the first reached from the flat membrane
    (lowest branch id; the paper's meaning) or the converged one of lowest energy."""
    if policy not in ("first", "lowest_energy"):
        raise ValueError(f"label policy must be 'first' or 'lowest_energy', got {policy!r}")
    by_step: dict[int, list[dict]] = {}
    for r in records:
        by_step.setdefault(r["step"], []).append(r)
    for rows in by_step.values():
        for r in rows:
            r["primary"] = False
        ok = [r for r in rows if r["converged"]]
        if not ok:
            rows[0]["primary"] = True
        elif policy == "first":
            min(ok, key=lambda r: r["branch_id"])["primary"] = True
        else:
            min(ok, key=lambda r: r["energy_pN_nm"])["primary"] = True
    return records
