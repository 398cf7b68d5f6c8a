"""Continuation through folds in c0: every branch met on the way kept, folds located and verified.

Natural continuation in c0 stops where the branch turns back (snap-through from an open U to
a closed omega). When a c0 step fails, the trace switches to pseudo-arclength continuation in
(shape, C0): C0 becomes an unknown parameter of solve_bvp and the arclength constraint, an
integral, becomes one more state with two boundary conditions, so the extended problem is
still a plain BVP with analytic Jacobians. Each turning point of c0 along the arc is a fold;
every requested c0 grid point the arc crosses is solved at exactly that c0; two steps past a
fold the trace hands back to the cheaper c0 control, now running in the other direction (the
unstable middle branch of a snap-through runs down in c0, the omega branch beyond up again).
Natural continuation there starts from the step that last worked and, near a fold, gives up
early and on a small mesh, since arclength steps get round a fold far more cheaply than
halvings. Where a contour would cross itself the branch ends (budmap.shapes.crosses_itself).

Why not control by the pole height (prescribe y(0), C0 unknown)? It was tried first: on
the 45 nm, 0.02 pN/nm patch the pole height saturates (162.7 nm) at the lower fold of the
omega branch, so it stops being monotone exactly where it is needed; arclength does not.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field

import numpy as np
import pandas as pd

from .arclength import ArcPoint, inner, solve_arclength
from .dataset import primary_mask
from .helfrich import PSI, X, Y
from .outcomes import TraceEnd, assign_outcomes
from .params import R0_NM, MembraneParams
from .presets import SolverPreset, get_preset
from .records import failure_record, shape_record
from .shapes import label_of, neck_radius
from .solve import ShapeResult, Status, cpu_deadline, solve_shape
from .steps import Point, advance, initial_shape, no_initial_shape, no_start_end, problem_at


PINCH_GROWTH = 3
"""Folds of the U-to-omega snap-through happen on smooth shapes that need about the initial mesh;
a mesh grown past this factor means a pinching neck (a singular limit, not a fold)."""

NECK_WINDOW = 3
"""Latest accepted arclength shapes on one branch from which a closing neck is recognised
(neck_closing): the neck narrows at each of them ..."""

NECK_CLOSING_FRACTION = 0.2
"""... to below this fraction of the patch radius (traces that end in a pinch narrow their necks
to 5-12% of it on the branch that closes; at an ordinary fold the neck is of the bud's size) ..."""

NECK_SAFETY = 10.0
"""... and c0, moving this many times faster than the secant says, would still not reach the
first grid point above every shape found before the neck closes. The margin is measured: on
pressure combination 384, c0 moved 4 times faster than the secant at 12 nm foretold as the neck
narrowed to 4.9 nm."""

FOLD_SEARCH_STEPS = 8
"""Arclength steps after a failed c0 step within which c0 must turn back; if it does not, the
failure was not a fold (a narrowing neck needing a finer mesh) and the trace hands back to natural
continuation in the same direction from where the arc got to (every grid point crossed solved)."""

TRACE_HALVINGS = 1
"""Natural continuation gives up after this many halvings, on small meshes only, and hands over to
arclength continuation: near a fold, further halvings and a grown mesh only fail more expensively."""

GRID_TOL = 1e-9
"""Relative to the grid's span: c0 values closer than this to a grid point are that grid point."""

RESOLVE_FOLDS = 6
"""Where the fate of the grid points above the highest shape found is not yet known when the
trace would stop (after max_folds folds or with its work budget spent: past a snap-through with
no branch back above the fold, or one that comes back and fails a little higher; or a neck
narrowing with no fold at all), the trace may pass this many more folds ..."""

RESOLVE_BUDGET = 50.0
"""... and spend this many more times the plain sweep's work, to follow the branch until its neck
closes (self-contact or a pinch) or a branch reaches the top of the grid (budmap.outcomes). Counted work,
so the extension is as deterministic as the budget it extends; spent only on combinations whose
grid points above the highest shape would otherwise be unresolved."""


@dataclass(frozen=True)
class Fold:
    c0_per_nm: float
    height_nm: float
    label_before: str
    label_after: str
    branch_before: int
    branch_after: int
    kind: str  # "upper": c0 has a maximum there (the branch turns back down); "lower": a minimum
    c0_before_per_nm: float  # the accepted shapes either side: both below an upper fold's c0,
    c0_after_per_nm: float  # both above a lower fold's


@dataclass
class BranchTrace:
    records: list[dict] = field(default_factory=list)
    folds: list[Fold] = field(default_factory=list)
    results: list[ShapeResult | None] = field(default_factory=list)
    seconds: float = 0.0
    work_sweep: int = 0  # solver work (ShapeResult.work) up to the first failure: the plain sweep's
    work_folds: int = 0  # ... and after it, passing folds
    budget_reached: bool = False
    end: TraceEnd = TraceEnd.GRID  # how the trace ended (budmap.outcomes decides the grid points' fate)
    followed_on: bool = False  # the RESOLVE_* extension was used (the fate above the top was unknown)


class _Budget:
    """Solver work left to fold passing: deterministic, so the same inputs trace the same branches."""

    def __init__(self):
        self.limit = None  # set when natural continuation first fails
        self.spent = 0

    def add(self, work: int) -> None:
        self.spent += work

    @property
    def exhausted(self) -> bool:
        return self.limit is not None and self.spent >= self.limit


def neck_closing(c0_per_nm, neck_nm, target_c0_per_nm: float, radius_nm: float) -> bool:
    """Whether a branch closes its neck before it can reach target_c0_per_nm, the lowest grid c0
    above every shape found: the snaking approach to a pinch, the neck narrowing towards zero
    while c0 creeps.

    c0_per_nm, neck_nm: the latest accepted shapes of one branch, oldest first (no fold between
    them). True when the last NECK_WINDOW of them all have a neck, it narrows at every step to
    below NECK_CLOSING_FRACTION of the patch radius, and the secant through the first and last,
    extrapolated to zero neck radius with NECK_SAFETY times its slope, stays below the target:
    NECK_SAFETY * |c_last - c_first| / (n_first - n_last) * n_last < target - c_last. No branch
    then reaches a grid point above the top with an open neck (budmap.outcomes: closed_neck there).
    """
    c = np.asarray(c0_per_nm, dtype=float)[-NECK_WINDOW:]
    n = np.asarray(neck_nm, dtype=float)[-NECK_WINDOW:]
    if n.size < NECK_WINDOW or not np.all(np.isfinite(n)) or not np.all(np.diff(n) < 0):
        return False
    if n[-1] >= NECK_CLOSING_FRACTION * radius_nm:
        return False
    return bool(NECK_SAFETY * abs(c[-1] - c[0]) / (n[0] - n[-1]) * n[-1] < target_c0_per_nm - c[-1])


def _neck_nm(res: ShapeResult) -> float:
    return neck_radius(res.u[X], res.u[PSI]) * R0_NM


def _label(res: ShapeResult) -> str:
    return label_of(float(np.degrees(np.max(np.abs(res.u[PSI])))))


def trace_branches(params: MembraneParams, c0_grid_per_nm, preset: str | SolverPreset = "balanced",
                   max_folds: int = 2, max_arc_steps: int = 40, label_policy: str = "first",
                   work_budget: float = 3.0, resolve: bool = True) -> BranchTrace:
    """Sweep the grid in c0, passing folds by pseudo-arclength. One record per solution found at a
    grid point (branch_id counts folds passed), one failure record where none was found.

    Between folds the branch is followed by natural continuation in c0, up or down (the unstable
    middle branch of a snap-through runs down in c0): it is several times cheaper per grid point
    than arclength steps, which are used only to get round each fold.

    work_budget bounds the cost: after natural continuation first fails (where the plain sweep
    stops), fold passing may spend at most this many times the solver work the sweep took to get
    there (ShapeResult.work, which tracks CPU time; benchmarks/folds.py), so the trace costs at
    most about 1 + work_budget times the plain sweep. Work is counted, not timed: the same inputs
    give the same branches on any machine and under any load.

    resolve: where the fate of the grid points above the highest shape is still unknown when
    max_folds or the budget would end the trace (past a snap-through, or a neck narrowing without
    a fold), follow the branch on (RESOLVE_FOLDS more folds, RESOLVE_BUDGET more work) until
    the neck closes or a branch reaches the top of the grid. Every record gets its `outcome`
    (budmap.outcomes.grid_outcomes, from BranchTrace.end).
    """
    if not work_budget > 0:
        raise ValueError(f"work_budget must be > 0, got {work_budget!r}")
    preset = get_preset(preset)
    grid = np.asarray(c0_grid_per_nm, dtype=float)
    out = BranchTrace()
    found: dict[int, list[tuple[dict, ShapeResult]]] = {s: [] for s in range(grid.size)}
    budget = _Budget()
    t_start = time.perf_counter()

    def record(step: int, c0: float, res: ShapeResult, branch: int, seconds: float) -> None:
        rec = shape_record(params, step, c0, problem_at(params, c0, preset), res, seconds, branch_id=branch, primary=False)
        found[step].append((rec, res))

    first = initial_shape(params, preset, cpu_deadline(preset.time_limit_s))
    budget.add(first.result.work)
    reason = no_initial_shape(params, first.result)
    limits = {"max_folds": max_folds}

    def top_c0() -> float:
        """The highest grid c0 with a shape on any branch (-inf before the first)."""
        return max((grid[s] for s, sols in found.items() if any(r.converged for _, r in sols)), default=-np.inf)

    def fate_unknown() -> bool:
        """Grid points above the highest shape found have none, and the trace has not ended: their
        fate (a branch coming back up, or a closing neck) is not yet known."""
        top = top_c0()
        return -np.inf < top < grid[-1]

    def target_c0() -> float:
        """The lowest grid c0 above every shape found: the one a branch must reach (neck_closing)."""
        above = grid[grid > top_c0()]
        return float(above[0]) if above.size else np.inf

    def extend() -> bool:
        """Raise the limits once, where the fate above the top is unknown (RESOLVE_FOLDS, RESOLVE_BUDGET)."""
        if not resolve or out.followed_on or budget.limit is None or not fate_unknown():
            return False
        out.followed_on = True
        limits["max_folds"] += RESOLVE_FOLDS
        budget.limit += RESOLVE_BUDGET * max(out.work_sweep, 1)
        return True

    def budget_left() -> bool:
        return not budget.exhausted or extend()

    if not first.result.converged:
        out.end = no_start_end(params)
    else:
        node_cap = PINCH_GROWTH * first.result.n_nodes
        history, branch, direction, k = [first], 0, 1, 0  # k: next grid index to reach
        step = None
        if grid[0] == 0.0:
            record(0, 0.0, first.result, 0, first.result.seconds)
            k = 1
        out.end = TraceEnd.OTHER  # unless the loop below runs off the top of the grid or the neck closes
        while 0 <= k < grid.size and budget_left():
            # natural continuation in c0 (in the branch's direction) while it works
            t_step = time.perf_counter()
            adv = advance(params, preset, history, grid[k], cpu_deadline(preset.time_limit_s),
                           max_halvings=TRACE_HALVINGS, last_try_grows=False, step=step)
            res, history = adv.result, adv.history
            budget.add(adv.work)
            # the next grid point starts from the step that worked, doubled: a hard stretch of
            # branch is not re-entered with a step that just failed
            step = adv.step
            if res.converged and history[-1].c0_per_nm == grid[k]:
                record(k, grid[k], res, branch, time.perf_counter() - t_step)
                k += direction
                continue
            reason = f"continuation in c0 failed after c0 = {history[-1].c0_per_nm:.6g} 1/nm ({res.status.value})"
            if out.folds:
                reason += f" on branch {branch}, after {len(out.folds)} fold(s)"
            if budget.limit is None:
                out.work_sweep = budget.spent
                budget.limit = budget.spent * (1.0 + work_budget)
            if res.status is Status.SELF_CROSSING:
                out.end = TraceEnd.SELF_CONTACT
                break  # the neck has closed: the branch goes on only through unphysical shapes
            if len(out.folds) >= limits["max_folds"] and not extend():
                reason += f"; max_folds = {limits['max_folds']} passed"
                break
            if history[-1].result.n_nodes > node_cap:
                reason += f"; mesh grown past {PINCH_GROWTH}x: a pinching neck"
                out.end = TraceEnd.PINCH
                break  # which no fold passing helps
            passed = _pass_fold(params, preset, history, grid, direction, branch, record, out, budget,
                                max_arc_steps, node_cap, budget_left, target_c0)
            if isinstance(passed, _Stop):
                out.end = passed.end
                if not budget.exhausted:  # (which the reason says below)
                    reason += f"; arclength continuation ended: {passed.why}"
                break
            history, branch, direction, k = passed
            step = None
        else:
            if k >= grid.size:
                out.end = TraceEnd.GRID
            elif k < 0:
                reason += "; the branch past the last fold runs down below the grid's lowest c0 without turning back"
        if out.followed_on:
            reason += f"; followed on to its fate ({RESOLVE_FOLDS} more folds, {RESOLVE_BUDGET:g} x more work allowed)"
        if budget.exhausted:
            out.budget_reached = True
            reason += f"; fold-passing work budget ({work_budget:g} x the plain sweep) spent"
    if budget.limit is None:  # natural continuation never failed: all of it was the plain sweep
        out.work_sweep = budget.spent
    out.work_folds = budget.spent - out.work_sweep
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
    choose_primary_records(out.records, label_policy)
    assign_outcomes(out.records, out.end)
    return out


@dataclass(frozen=True)
class _Stop:
    """Why arclength continuation ended the branch, and what that says of its fate."""

    why: str
    end: TraceEnd = TraceEnd.OTHER


def _pass_fold(params, preset, history: list[Point], grid, direction: int, branch: int, record, out: BranchTrace,
               budget: _Budget, max_steps: int, node_cap: int, budget_left, target_c0):
    """Pseudo-arclength continuation from the end of `history` (which ran in c0's `direction`)
    round the fold where natural continuation failed, until the branch has made two steps in the
    new direction; then hand back to c0 control. Grid points crossed on the way are solved at
    exactly their c0. Returns (history, branch id, direction, next grid index), also when no fold
    turns up within FOLD_SEARCH_STEPS accepted steps (direction unchanged), or why the branch
    ends (a _Stop: the contour crosses itself, the neck pinches, steps shrink, the budget is spent).
    budget_left() says whether work is left (and may extend the budget where the fate above the
    top is unknown); target_c0() is the lowest grid c0 above every shape so far (neck_closing).
    """
    if len(history) < 2:
        return _Stop("no two shapes to start the arc from")
    prob = problem_at(params, 0.0, preset)
    pts = [ArcPoint(-R0_NM * p.c0_per_nm, p.result) for p in history[-2:]]
    a1 = pts[-1].result.a
    du = pts[-1].result.u - pts[-2].result.sol(a1)
    dC = pts[-1].C0 - pts[-2].C0
    ds = 0.5 * float(np.sqrt(inner(a1, du, du, prob.d.a_max) + dC * dC))
    ds_max, ds_min = 8.0 * ds, ds / 16.0
    accepted, folds_here, moved = 0, 0, 0  # moved: consecutive steps in `direction` since the last fold
    branch_c0, branch_neck = [], []  # accepted shapes on this branch since the last fold (neck_closing)
    for _ in range(max_steps):
        if not budget_left():
            return _Stop("fold-passing work budget spent")
        res, C0 = solve_arclength(prob, pts[-2], pts[-1], ds, preset, cpu_deadline(preset.time_limit_s))
        budget.add(res.work)
        if res.status is Status.SELF_CROSSING:
            return _Stop("the contour crosses itself", TraceEnd.SELF_CONTACT)  # the branch goes on only through shapes a membrane cannot take
        if not res.converged:
            ds *= 0.5
            if ds < ds_min:
                return _Stop("arclength steps shrank without converging")
            continue
        if res.n_nodes > node_cap:
            return _Stop(f"mesh grown past {PINCH_GROWTH}x: a pinching neck", TraceEnd.PINCH)
        accepted += 1
        new = ArcPoint(C0, res)
        last, prev = pts[-1], pts[-2]
        dc = new.c0_per_nm - last.c0_per_nm
        if dc * direction < 0:
            # c0 turned back: a fold at the extreme of the three latest points (all checked shapes)
            fold = max((prev, last, new), key=lambda p: p.c0_per_nm * direction)
            out.folds.append(Fold(fold.c0_per_nm, float(fold.result.u[Y, 0] * R0_NM),
                                  _label(prev.result), _label(new.result), branch, branch + 1,
                                  "upper" if direction > 0 else "lower", prev.c0_per_nm, new.c0_per_nm))
            branch += 1
            folds_here += 1
            direction = -direction
            moved = 0
            branch_c0, branch_neck = [], []
        else:
            moved += 1
        # every requested grid point this piece of branch crosses, solved at exactly that c0
        # (strictly past `last`, which may sit on a grid point already solved, up to `new`; c0
        # round-trips through C0 = -R0 c0, so "strictly" allows for rounding)
        past = (grid - last.c0_per_nm) * np.sign(dc) > GRID_TOL * (grid[-1] - grid[0])
        for s in np.flatnonzero(past & ((grid - new.c0_per_nm) * dc <= 0)):
            g = float(grid[s])
            w = (g - last.c0_per_nm) / dc
            u_g = (1 - w) * last.result.sol(res.a) + w * res.u
            t_g = time.perf_counter()
            sol_g = solve_shape(problem_at(params, g, preset), res.a, u_g, preset, cpu_deadline(preset.time_limit_s))
            budget.add(sol_g.work)
            if sol_g.converged:
                record(int(s), g, sol_g, branch, time.perf_counter() - t_g)
        pts = [last, new]
        branch_c0.append(new.c0_per_nm)
        branch_neck.append(_neck_nm(res))
        target = target_c0()
        if neck_closing(branch_c0, branch_neck, target, params.radius_nm):
            return _Stop(f"the neck closes: it narrows to {branch_neck[-1]:.3g} nm at c0 = {new.c0_per_nm:.6g} "
                         f"1/nm, too slowly in c0 to reach {target:.6g} 1/nm", TraceEnd.PINCH)
        ds = min(ds * 1.3, ds_max)
        if not grid[0] <= new.c0_per_nm <= grid[-1]:
            return _Stop("the branch leaves the c0 grid")
        if (folds_here and moved >= 2) or (folds_here == 0 and accepted >= FOLD_SEARCH_STEPS):
            c = new.c0_per_nm
            k = int(np.searchsorted(grid, c, side="right")) if direction > 0 else int(np.searchsorted(grid, c, side="left")) - 1
            return [Point(p.c0_per_nm, p.result) for p in pts], branch, direction, k
    return _Stop(f"{max_steps} arclength steps without handing back")


def choose_primary_records(records: list[dict], policy: str = "first") -> list[dict]:
    """Mark, per grid point, the row that labels it (budmap.dataset.primary_mask)."""
    frame = pd.DataFrame({k: [r[k] for r in records] for k in ("step", "branch_id", "converged", "energy_pN_nm")})
    for r, primary in zip(records, primary_mask(frame, policy)):
        r["primary"] = bool(primary)
    return records


def fold_records(folds: list[Fold]) -> list[dict]:
    """Folds as rows of budmap.dataset.FOLD_SCHEMA (without the combination's columns)."""
    return [dict(asdict(f), fold_index=i) for i, f in enumerate(folds)]
