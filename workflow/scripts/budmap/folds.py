"""The requested c0 grid read off a combination's traced branches: every solution at every grid
point, on every branch, with its folds and events.

budmap.branch traces the family from the flat membrane in steps of its own, passing folds by
pseudo-arclength, and locates its events on it (budmap.events). This module reads the grid off
the result, as AUTO's user-requested output points are read off a branch: each grid c0 on each
branch piece that spans it is solved at exactly that c0 from the two traced shapes that bracket
it. The grid takes no part in the trace, so adding or removing grid points changes no other grid
point's row or outcome, and a grid coarser than a window still gets the window as an event.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from .branch import BranchPoint, Family, Fold, trace_family
from .dataset import primary_mask
from .events import family_events
from .outcomes import TraceEnd, assign_outcomes
from .params import MembraneParams
from .presets import SolverPreset, get_preset
from .records import failure_record, shape_record
from .shapes import summarise
from .solve import ShapeResult, Status, cpu_deadline, solve_shape
from .steps import problem_at

GRID_TOL = 1e-9
"""Relative to the grid's span: a traced shape closer than this to a grid point is that grid point's."""


@dataclass
class BranchTrace:
    records: list[dict] = field(default_factory=list)
    folds: list[Fold] = field(default_factory=list)
    results: list[ShapeResult | None] = field(default_factory=list)
    seconds: float = 0.0
    work_sweep: int = 0  # solver work (ShapeResult.work) up to the trace's first failure
    work_folds: int = 0  # ... and after it, passing folds (the grid's own solves not counted)
    budget_reached: bool = False
    end: TraceEnd = TraceEnd.GRID  # how the trace ended (budmap.outcomes decides the grid points' fate)
    followed_on: bool = False  # the RESOLVE_* extension was used (the fate above the top was unknown)
    events: list[dict] = field(default_factory=list)  # budmap.events rows (EVENT_SCHEMA without the run keys)
    family: Family | None = None  # the traced family itself


def trace_branches(params: MembraneParams, c0_grid_per_nm, preset: str | SolverPreset = "balanced",
                   max_folds: int = 2, max_arc_steps: int = 40, label_policy: str = "first",
                   work_budget: float = 3.0, resolve: bool = True) -> BranchTrace:
    """Trace the combination's branches over [0, the grid's top c0] (budmap.branch.trace_family)
    and read the grid off them: one record per solution at a grid point (branch_id counts folds
    passed), one failure record where no branch has one. Every record gets its `outcome`
    (budmap.outcomes.grid_outcomes, from how the trace ended).

    work_budget bounds the cost of fold passing: after natural continuation first fails it may
    spend at most this many times the solver work the trace took to get there (counted, not
    timed: the same inputs give the same branches on any machine and under any load, and the same
    on any grid). resolve: where the fate above the highest shape is still unknown when max_folds
    or the budget would end the trace, follow the branch on until it is known.
    """
    preset = get_preset(preset)
    grid = np.asarray(c0_grid_per_nm, dtype=float)
    t_start = time.perf_counter()
    family = trace_family(params, float(grid[-1]), preset, max_folds, max_arc_steps, work_budget, resolve)
    out = BranchTrace(folds=family.folds, work_sweep=family.work_sweep, work_folds=family.work_folds,
                      budget_reached=family.budget_reached, end=family.end, followed_on=family.followed_on,
                      family=family)
    found, failed = read_grid(family, grid, preset)
    for s, c0 in enumerate(grid):
        if not found[s]:
            why = failed.get(s)
            if why is None:
                status = Status.NOT_REACHED if family.first.converged else family.first.status
                rec = failure_record(params, s, c0, status, family.reason, time.perf_counter())
            else:
                res, branch = why
                rec = failure_record(params, s, c0, res.status,
                                     f"no shape at this c0 on branch {branch}: {res.message}", time.perf_counter(), res)
            out.records.append(rec)
            out.results.append(None)
            continue
        for branch, res, seconds in found[s]:
            out.records.append(shape_record(params, s, float(c0), problem_at(params, c0, preset), res, seconds,
                                            branch_id=branch, primary=False))
            out.results.append(res)
    choose_primary_records(out.records, label_policy)
    assign_outcomes(out.records, family.end)
    out.events = family_events(family, event_summary(params, preset))
    out.seconds = time.perf_counter() - t_start
    return out


def read_grid(family: Family, grid: np.ndarray, preset: SolverPreset):
    """Each grid point on each branch that spans it: the traced shape there when one lies on the
    grid point (within GRID_TOL of the grid's span), else a solve at exactly that c0 from the
    linear interpolation of the two traced shapes that bracket it (again from the farther one's
    mesh where that fails). Returns ({step: [(branch, result, seconds)]}, {step: (failed result,
    branch)} for grid points inside a branch whose solve failed)."""
    found: dict[int, list[tuple[int, ShapeResult, float]]] = {s: [] for s in range(grid.size)}
    failed: dict[int, tuple[ShapeResult, int]] = {}
    tol = GRID_TOL * max(float(grid[-1] - grid[0]), float(abs(grid[-1])), 1e-300)
    for branch in family.branch_ids:
        pts = family.branch(branch)
        c = np.array([p.c0_per_nm for p in pts])
        for s in np.flatnonzero((grid >= c[0] - tol) & (grid <= c[-1] + tol)):
            g = float(grid[s])
            j = int(np.argmin(np.abs(c - g)))
            if abs(c[j] - g) <= tol:
                found[s].append((branch, pts[j].result, 0.0))
                continue
            i = int(np.clip(np.searchsorted(c, g), 1, c.size - 1))
            t0 = time.perf_counter()
            res = _solve_between(family.params, preset, pts[i - 1], pts[i], g)
            if res.converged:
                found[s].append((branch, res, time.perf_counter() - t0))
            else:
                failed[int(s)] = (res, branch)
    return found, failed


def _solve_between(params: MembraneParams, preset: SolverPreset, a: BranchPoint, b: BranchPoint,
                   c0: float) -> ShapeResult:
    """The shape at c0 between two traced shapes of one branch piece (c0 between theirs)."""
    prob = problem_at(params, c0, preset)
    w = (c0 - a.c0_per_nm) / (b.c0_per_nm - a.c0_per_nm)
    near, far = (a, b) if w <= 0.5 else (b, a)
    res = None
    for mesh_of in (near, far):
        mesh = mesh_of.result.a
        guess = (1.0 - w) * a.result.sol(mesh) + w * b.result.sol(mesh)
        res = solve_shape(prob, mesh, guess, preset, cpu_deadline(preset.time_limit_s))
        if res.converged:
            return res
    return res


def event_summary(params: MembraneParams, preset: str | SolverPreset):
    """An event's shape summary (budmap.events.family_events, budmap.scan.branch_report): its
    label's angle, height, neck and energy, from a traced shape (budmap.branch.BranchPoint)."""
    preset = get_preset(preset)

    def summary(point: BranchPoint) -> dict:
        s = summarise(problem_at(params, point.c0_per_nm, preset), point.result.sol, point.result.a, params.kappa_pN_nm)
        return dict(max_psi_deg=s.max_psi_deg, height_nm=s.height_nm, neck_radius_nm=s.neck_radius_nm,
                    energy_pN_nm=s.energy_pN_nm)

    return summary


def choose_primary_records(records: list[dict], policy: str = "first") -> list[dict]:
    """Mark, per grid point, the row that labels it (budmap.dataset.primary_mask)."""
    frame = pd.DataFrame({k: [r[k] for r in records] for k in ("step", "branch_id", "converged", "energy_pN_nm")})
    for r, primary in zip(records, primary_mask(frame, policy)):
        r["primary"] = bool(primary)
    return records


FOLD_FIELDS = ("c0_per_nm", "height_nm", "label_before", "label_after", "branch_before", "branch_after", "kind",
               "c0_before_per_nm", "c0_after_per_nm")
"""The Fold fields of a fold row (budmap.dataset.FOLD_SCHEMA; the located shape itself is not one)."""


def fold_records(folds: list[Fold]) -> list[dict]:
    """Folds as rows of budmap.dataset.FOLD_SCHEMA (without the combination's columns)."""
    return [dict({k: getattr(f, k) for k in FOLD_FIELDS}, fold_index=i) for i, f in enumerate(folds)]
