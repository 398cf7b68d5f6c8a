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

import numpy as np
from scipy.interpolate import interp1d

from .folds import trace_branches
from .helfrich import Problem, flat_state
from .mesh import graded_mesh, paper_mesh
from .outcomes import TraceEnd, assign_outcomes
from .params import MembraneParams
from .presets import SolverPreset, get_preset
from .records import failure_record, shape_record
from .solve import ShapeResult, Status, cpu_deadline, solve_shape
from .steps import advance, initial_shape, no_initial_shape, no_start_end, problem_at


def sweep(params: MembraneParams, c0_grid_per_nm, preset: str | SolverPreset = "balanced",
          follow_folds: bool | None = None, label_policy: str = "first", work_budget: float = 3.0,
          resolve: bool = True) -> list[dict]:
    """Records for the requested c0 grid (ascending, >= 0). Never raises for a failed solve.

    follow_folds (default: on, except for the 'paper' protocol, which stops at the first failure
    by definition; the workflow's default too): every solution found on the branch traced
    through its folds (budmap.folds), each with its branch_id, and `primary` marking the one that
    labels the grid point (label_policy "first" reached from the flat membrane, or
    "lowest_energy"). Without it: one record per grid point, the sweep stopping at the first fold.
    resolve: with fold passing, follow the branch on where the fate of the grid points above the
    highest shape is unknown, until it is known (budmap.folds.trace_branches).
    """
    return sweep_branches(params, c0_grid_per_nm, preset, follow_folds, label_policy, work_budget, resolve)[0]


def sweep_branches(params: MembraneParams, c0_grid_per_nm, preset: str | SolverPreset = "balanced",
                   follow_folds: bool | None = None, label_policy: str = "first",
                   work_budget: float = 3.0, resolve: bool = True) -> tuple[list[dict], list, list[dict]]:
    """sweep's records, the folds found (budmap.branch.Fold) and the events located on the
    traced branches (budmap.events rows); no folds or events without follow_folds."""
    if follow_folds is None:
        follow_folds = default_follow_folds(preset)
    if follow_folds:
        grid = _check_grid(c0_grid_per_nm)
        if get_preset(preset).protocol == "paper":
            raise ValueError("follow_folds does not apply to the 'paper' protocol, which stops at the first failure")
        traced = trace_branches(params, grid, preset, label_policy=label_policy, work_budget=work_budget, resolve=resolve)
        return traced.records, traced.folds, traced.events
    return [rec for rec, _ in trace(params, c0_grid_per_nm, preset)], [], []


def default_follow_folds(preset: str | SolverPreset) -> bool:
    """Fold passing is on by default, except for the paper's protocol (which stops at the first
    failure by definition): the one default of the library, the CLI and the workflow."""
    return get_preset(preset).protocol != "paper"


def _check_grid(c0_grid_per_nm) -> np.ndarray:
    grid = np.asarray(c0_grid_per_nm, dtype=float)
    if grid.ndim != 1 or grid.size == 0 or np.any(grid < 0) or np.any(np.diff(grid) <= 0):
        raise ValueError(f"c0_grid_per_nm must be a non-empty increasing 1-D array of values >= 0, got {grid!r}")
    return grid


def trace(params: MembraneParams, c0_grid_per_nm, preset: str | SolverPreset = "balanced") -> list[tuple[dict, ShapeResult | None]]:
    """Like sweep, with each record's ShapeResult (None where nothing was solved)."""
    preset = get_preset(preset)
    grid = _check_grid(c0_grid_per_nm)
    traced = _sweep_paper(params, grid, preset) if preset.protocol == "paper" else _sweep_default(params, grid, preset)
    assign_outcomes([rec for rec, _ in traced], _plain_end(params, traced))
    return traced


def _plain_end(params: MembraneParams, traced: list[tuple[dict, ShapeResult | None]]) -> TraceEnd:
    """How a sweep without fold passing ended (budmap.outcomes): it stops at its first failure."""
    primary = [(rec, res) for rec, res in traced if rec["primary"]]
    if all(rec["converged"] for rec, _ in primary):
        return TraceEnd.GRID
    if not any(rec["converged"] for rec, _ in primary):
        return no_start_end(params)
    failed = next(res for rec, res in primary if not rec["converged"])
    return TraceEnd.SELF_CONTACT if failed is not None and failed.status is Status.SELF_CROSSING else TraceEnd.OTHER


def _sweep_default(params: MembraneParams, grid: np.ndarray, preset: SolverPreset) -> list[tuple[dict, ShapeResult | None]]:
    records: list[tuple[dict, ShapeResult | None]] = []
    first = initial_shape(params, preset, cpu_deadline(preset.time_limit_s))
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
            adv = advance(params, preset, history, c0, cpu_deadline(preset.time_limit_s))
            res, history = adv.result, adv.history
            seconds = time.perf_counter() - t_step
        if res.converged:
            records.append((shape_record(params, step, c0, problem_at(params, c0, preset), res, seconds), res))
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
    prob0 = problem_at(params, 0.0, preset)
    t = paper_mesh(prob0, preset.n_bulk)
    guess = flat_state(prob0, t)
    last: tuple[int, ShapeResult] | None = None
    failed_at: int | None = None
    for step, c0 in enumerate(grid):
        t_step = time.perf_counter()
        prob = problem_at(params, c0, preset)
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
    guess = _paper_guess(problem_at(params, grid[step0], preset), t, res)
    for s in range(step0 - 1, -1, -1):
        t_step = time.perf_counter()
        prob = problem_at(params, grid[s], preset)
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
    prob = problem_at(params, c0, preset)
    # the start's own pole nodes, not the preset's: re-meshing the pole layer from scratch at a
    # tight tolerance is what makes solve_bvp run out of nodes there
    a = graded_mesh(prob, preset.n_bulk, preset.edge_spacing, preset.edge_halfwidth, 0)
    a = np.unique(np.concatenate([a, start.a]))
    return solve_shape(prob, a, start.sol(a), preset, cpu_deadline(preset.time_limit_s))
