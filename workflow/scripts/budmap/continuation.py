"""Sweeps in the preferred curvature c0: natural continuation from the flat membrane.

`default` warm-starts each step from the previous shape (its mesh and values, extrapolated
along the branch by a secant through the last two shapes), shrinks the step on failure, and
reports every requested grid point. `paper` reproduces Malingen & Rangamani's protocol:
restart every step on the squared 2001-node mesh from the previous shape interpolated in x,
finite-difference Jacobian, tol 1e-2, stop at the first failure, then sweep back down from
the last converged shape.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np
from scipy.interpolate import interp1d

from .helfrich import Problem, flat_state
from .mesh import graded_mesh, paper_mesh
from .params import MembraneParams
from .presets import SolverPreset, get_preset
from .records import failure_record, shape_record
from .solve import ShapeResult, Status, cpu_deadline, solve_shape


@dataclass
class Point:
    """A solved point on a branch."""

    c0_per_nm: float
    result: ShapeResult


def _problem(params: MembraneParams, c0: float, preset: SolverPreset) -> Problem:
    return Problem(params.with_c0(float(c0)).dimensionless(), eps=preset.eps)


def _predict(history: list[Point], c0: float, use_secant: bool) -> tuple[np.ndarray, np.ndarray]:
    """Guess for c0 on the last shape's mesh: the last shape, or the secant through the last two."""
    last = history[-1].result
    a, u = last.a, last.u
    if use_secant and len(history) >= 2:
        prev = history[-2]
        dc = history[-1].c0_per_nm - prev.c0_per_nm
        if dc != 0.0:
            u = u + (c0 - history[-1].c0_per_nm) / dc * (u - prev.result.sol(a))
    return a, u


def _initial(params: MembraneParams, preset: SolverPreset, deadline: float) -> Point:
    """The shape at c0 = 0: flat without pressure (exact), inflated by pressure otherwise.

    A strong pressure on a slack membrane inflates the patch far from the flat guess; when the
    direct solve fails, the pressure is ramped up from zero (continuation in pressure).
    """
    prob = _problem(params, 0.0, preset)
    a = graded_mesh(prob, preset.n_bulk, preset.edge_spacing, preset.edge_halfwidth, preset.pole_nodes)
    res = solve_shape(prob, a, flat_state(prob, a), preset, deadline)
    if res.converged or params.pressure_pN_per_nm2 == 0.0:
        return Point(0.0, res)
    p_full = params.pressure_pN_per_nm2
    last, done, h = None, 0.0, 0.25
    while done < 1.0:
        f = min(1.0, done + h)
        prob_f = _problem(replace(params, pressure_pN_per_nm2=f * p_full), 0.0, preset)
        a_f, u_f = (a, flat_state(prob_f, a)) if last is None else (last.a, last.u)
        r = solve_shape(prob_f, a_f, u_f, preset, deadline)
        if r.converged:
            last, done, h = r, f, h * 1.5
        else:
            h *= 0.5
            if h < 1.0 / 256 or r.status is Status.TIME_LIMIT:
                return Point(0.0, res)
    return Point(0.0, last)


def no_initial_shape(params: MembraneParams, result: ShapeResult) -> str:
    """Why a sweep has no start: the failed solve at c0 = 0, and whether the pressure is past the
    Laplace bound (MembraneParams.laplace_pressure_pN_per_nm2), where no equilibrium is expected."""
    reason = f"no shape at c0 = 0: {result.status.value}: {result.message}"
    bound = params.laplace_pressure_pN_per_nm2
    if params.pressure_pN_per_nm2 > bound:
        reason += (f"; pressure_pN_per_nm2 = {params.pressure_pN_per_nm2:.4g} exceeds 2 tension / radius = "
                   f"{bound:.4g}, the most a patch closed into a sphere can hold (Laplace): no equilibrium expected")
    return reason


@dataclass
class Advance:
    """What one _advance call did: its last solve, the updated history, the work of all its
    solves, and the step size the next call may start from (the last that converged, doubled)."""

    result: ShapeResult
    history: list[Point]
    work: int
    step: float


def _advance(params, preset, history: list[Point], c0: float, deadline: float, max_halvings: int | None = None,
             last_try_grows: bool = True, step: float | None = None) -> Advance:
    """Continue from the last accepted shape to c0 (up or down), halving the step on failure.

    Every try but the last gets a small mesh budget (a diverging Newton iteration fails fast
    instead of doubling the mesh); the last may grow the mesh by the preset's node_growth unless
    last_try_grows is False (budmap.folds, which hands a failure to arclength continuation).
    step: the first step's size (default: all the way to c0); the returned step is the one to
    start the next call from: the last that converged, doubled.
    """
    max_halvings = preset.max_halvings if max_halvings is None else max_halvings
    cur = history[-1].c0_per_nm
    h = c0 - cur if step is None else np.copysign(min(step, abs(c0 - cur)), c0 - cur)
    work, halvings = 0, 0
    while (c0 - cur) * h > 0:
        target = c0 if abs(h) >= abs(c0 - cur) else cur + h
        prob = _problem(params, target, preset)
        a, u = _predict(history, target, preset.secant_predictor)
        trial = halvings < max_halvings or not last_try_grows
        cap = int(preset.trial_node_growth * a.size) + 20 if trial else None
        res = solve_shape(prob, a, u, preset, deadline, max_nodes=cap)
        work += res.work
        if res.converged:
            history = history[-1:] + [Point(target, res)]
            cur = target
            h *= 2.0  # a halved step grows back once past the hard spot (and stops at c0)
            continue
        # (a crossing contour is the end of the physical branch: smaller steps do not help)
        if res.status in (Status.TIME_LIMIT, Status.SELF_CROSSING) or halvings >= max_halvings:
            return Advance(res, history, work, abs(h))
        halvings += 1
        h *= 0.5
    return Advance(history[-1].result, history, work, abs(h))


def sweep(params: MembraneParams, c0_grid_per_nm, preset: str | SolverPreset = "balanced",
          follow_folds: bool = False, label_policy: str = "first", work_budget: float = 3.0) -> list[dict]:
    """Records for the requested c0 grid (ascending, >= 0). Never raises for a failed solve.

    Without follow_folds: one record per grid point, the sweep stopping at the first fold.
    With it (budmap.folds): every solution found on the branch traced through its folds, each
    with its branch_id, and `primary` marking the one that labels the grid point
    (label_policy "first" reached from the flat membrane, or "lowest_energy").
    """
    return sweep_branches(params, c0_grid_per_nm, preset, follow_folds, label_policy, work_budget)[0]


def sweep_branches(params: MembraneParams, c0_grid_per_nm, preset: str | SolverPreset = "balanced",
                   follow_folds: bool = False, label_policy: str = "first",
                   work_budget: float = 3.0) -> tuple[list[dict], list]:
    """sweep's records, and the folds found (budmap.folds.Fold; none without follow_folds)."""
    if follow_folds:
        from .folds import trace_branches

        grid = _check_grid(c0_grid_per_nm)
        if get_preset(preset).protocol == "paper":
            raise ValueError("follow_folds does not apply to the 'paper' protocol, which stops at the first failure")
        traced = trace_branches(params, grid, preset, label_policy=label_policy, work_budget=work_budget)
        return traced.records, traced.folds
    return [rec for rec, _ in trace(params, c0_grid_per_nm, preset)], []


def _check_grid(c0_grid_per_nm) -> np.ndarray:
    grid = np.asarray(c0_grid_per_nm, dtype=float)
    if grid.ndim != 1 or grid.size == 0 or np.any(grid < 0) or np.any(np.diff(grid) <= 0):
        raise ValueError(f"c0_grid_per_nm must be a non-empty increasing 1-D array of values >= 0, got {grid!r}")
    return grid


def trace(params: MembraneParams, c0_grid_per_nm, preset: str | SolverPreset = "balanced") -> list[tuple[dict, ShapeResult | None]]:
    """Like sweep, with each record's ShapeResult (None where nothing was solved)."""
    preset = get_preset(preset)
    grid = _check_grid(c0_grid_per_nm)
    if preset.protocol == "paper":
        return _sweep_paper(params, grid, preset)
    return _sweep_default(params, grid, preset)


def _sweep_default(params: MembraneParams, grid: np.ndarray, preset: SolverPreset) -> list[tuple[dict, ShapeResult | None]]:
    records: list[tuple[dict, ShapeResult | None]] = []
    first = _initial(params, preset, cpu_deadline(preset.time_limit_s))
    history = [first] if first.result.converged else []
    stopped: str | None = None if history else no_initial_shape(params, first.result)
    for step, c0 in enumerate(grid):
        t_step = time.perf_counter()
        if stopped:
            records.append((failure_record(params, step, c0, Status.NOT_REACHED, stopped, t_step), None))
            continue
        if c0 == 0.0:
            res = first.result
            seconds = res.seconds
        else:
            adv = _advance(params, preset, history, c0, cpu_deadline(preset.time_limit_s))
            res, history = adv.result, adv.history
            seconds = time.perf_counter() - t_step
        if res.converged:
            records.append((shape_record(params, step, c0, _problem(params, c0, preset), res, seconds), res))
        else:
            records.append((failure_record(params, step, c0, res.status, res.message, t_step, res), res))
            stopped = (
                f"continuation stopped at c0 = {c0:.6g} 1/nm ({res.status.value}); "
                "a fold in c0 or no solution on this branch"
            )
    return records


def _paper_guess(prob: Problem, t: np.ndarray, res: ShapeResult) -> np.ndarray:
    """The paper's warm start: the previous shape interpolated as a function of x onto the flat mesh."""
    guess = flat_state(prob, t)
    x_prev = res.u[0]
    for k in range(1, 6):
        guess[k] = interp1d(x_prev, res.u[k], fill_value="extrapolate")(guess[0])
    return guess


def _sweep_paper(params: MembraneParams, grid: np.ndarray, preset: SolverPreset) -> list[tuple[dict, ShapeResult | None]]:
    records: list[tuple[dict, ShapeResult | None]] = []
    prob0 = _problem(params, 0.0, preset)
    t = paper_mesh(prob0, preset.n_bulk)
    guess = flat_state(prob0, t)
    last: tuple[int, ShapeResult] | None = None
    failed_at: int | None = None
    for step, c0 in enumerate(grid):
        t_step = time.perf_counter()
        prob = _problem(params, c0, preset)
        res = solve_shape(prob, t, guess, preset, cpu_deadline(preset.time_limit_s))
        seconds = time.perf_counter() - t_step
        if not res.bvp_converged:
            records.append((failure_record(params, step, c0, res.status, res.message, t_step, res), res))
            failed_at = step
            break
        records.append((shape_record(params, step, c0, prob, res, seconds), res))
        last = (step, res)
        guess = _paper_guess(prob, t, res)
    if failed_at is None:
        return records
    stop_msg = f"paper protocol stopped at c0 = {grid[failed_at]:.6g} 1/nm"
    records += [
        (failure_record(params, s, grid[s], Status.NOT_REACHED, stop_msg, time.perf_counter()), None)
        for s in range(failed_at + 1, grid.size)
    ]
    if last is None:
        return records
    # Sweep back down from the last converged shape (the paper's snap-through workaround);
    # these shapes are extra rows on branch 1, not the grid point's primary label.
    step0, res = last
    guess = _paper_guess(_problem(params, grid[step0], preset), t, res)
    for s in range(step0 - 1, -1, -1):
        t_step = time.perf_counter()
        prob = _problem(params, grid[s], preset)
        res = solve_shape(prob, t, guess, preset, cpu_deadline(preset.time_limit_s))
        if not res.bvp_converged:
            break
        rec = shape_record(params, s, grid[s], prob, res, time.perf_counter() - t_step, branch_id=1, primary=False)
        records.append((rec, res))
        guess = _paper_guess(prob, t, res)
    return records


def polish(params: MembraneParams, c0: float, start: ShapeResult, preset: str | SolverPreset = "reference") -> ShapeResult:
    """Re-solve an accepted shape with a tighter preset, from that shape, on the union of both meshes.

    This is how reference shapes are made: continuation at a tight tolerance needs tiny steps,
    while polishing a shape already on the branch converges in a few Newton iterations.
    """
    preset = get_preset(preset)
    prob = _problem(params, c0, preset)
    # the start's own pole nodes, not the preset's: re-meshing the pole layer from scratch at a
    # tight tolerance is what makes solve_bvp run out of nodes there
    a = graded_mesh(prob, preset.n_bulk, preset.edge_spacing, preset.edge_halfwidth, 0)
    a = np.unique(np.concatenate([a, start.a]))
    return solve_shape(prob, a, start.sol(a), preset, cpu_deadline(preset.time_limit_s))
