"""One combination's branch family, traced in its own steps from the flat membrane, with its events
located on it (budmap.events). No c0 grid takes part: budmap.folds reads a grid off the result.

As in the standard continuation packages (AUTO-07p, pacopy, BifurcationKit), the trace is the
object and c0 is one coordinate of it:

- **Steps of its own.** Natural continuation in c0 (up, or down along the unstable middle branch of
  a snap-through) goes from lattice point to lattice point (LATTICE_STEP_PER_NM), halving where a
  step fails; where it still fails, pseudo-arclength steps in (shape, C0) (budmap.arclength) go
  round the fold, solving every lattice point they cross; two steps past it the trace hands back
  to natural continuation the other way.
- **Events as zeros of test functions**, located on the branch to TOLERANCE_C0_R in c0 r: max |psi|
  - 90 deg (an omega opens or closes: regula falsi, Illinois, between the two shapes that bracket
  it, natural solves on a natural piece and arclength solves within an arclength step), a fold
  (c0's turning point: successive parabolic interpolation in the arclength of the step that met
  it), and where the open shapes end (the trace's fate, budmap.outcomes.TraceEnd).
- **A budget of its own.** The work (Jacobian evaluations x nodes, deterministic) fold passing
  may spend is counted in units of the trace's own work up to its first failure, so it is the same
  whatever grid is read off the branch.

Why not the requested grid: a trace driven by it steps over a window narrower than its step (an
omega between two grid points at a 900 nm patch) and ends differently on different grids; why a
fixed lattice rather than steps chosen by the predictor's error: measured, such steps left more
fates unresolved at more cost (docs/folds.md).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .arclength import ArcPoint, inner, solve_arclength
from .events import TOLERANCE_C0_R
from .helfrich import PSI, X, Y
from .outcomes import TraceEnd
from .params import R0_NM, MembraneParams
from .presets import SolverPreset
from .shapes import label_of, max_tangent_angle_deg, neck_radius
from .solve import ShapeResult, Status, cpu_deadline, solve_shape
from .steps import Point, advance, initial_shape, no_initial_shape, no_start_end, predict, problem_at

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
"""... and c0, moving this many times faster than the secant says, would still not reach above
the highest shape found before the neck closes. The margin is measured: on pressure combination
384, c0 moved 4 times faster than the secant at 12 nm foretold as the neck narrowed to 4.9 nm."""

FOLD_SEARCH_STEPS = 8
"""Arclength steps after a failed c0 step within which c0 must turn back; if it does not, the
failure was not a fold (a narrowing neck needing a finer mesh) and the trace hands back to natural
continuation in the same direction from where the arc got to."""

TRACE_HALVINGS = 1
"""Natural continuation gives up after this many halvings, on small meshes only, and hands over to
arclength continuation: near a fold, further halvings and a grown mesh only fail more expensively."""

RESOLVE_FOLDS = 6
"""Where the fate above the highest shape found is not yet known when the trace would stop (after
max_folds folds or with its work budget spent: past a snap-through with no branch back above the
fold, or one that comes back and fails a little higher; or a neck narrowing with no fold at all),
the trace may pass this many more folds ..."""

RESOLVE_BUDGET = 100.0
"""... and spend this many more times the work before its first failure, to follow the branch
until its neck closes (self-contact or a pinch) or a branch reaches the range's top c0. Counted
work, so the extension is as deterministic as the budget it extends."""

LATTICE_STEP_PER_NM = 0.07 / 99
"""Natural continuation steps from multiple to multiple of this c0 (1/nm), halving where a step
fails: the trace's own lattice, the same for every grid a user reads off it (the paper's scenes'
grid step, on which fold passing and its budgets were tuned). Events between lattice points are
located on the branch; grid points on the lattice are read off the trace as they are."""

PSI_NEAR_DEG = 10.0
"""An extremum of max |psi| within this of 90 deg at three natural shapes is refined, to see
whether it crosses: a window where max |psi| rises past 90 deg and falls back between two
lattice points is found."""

PSI_DENSE_DEG = 15.0
"""Within this of 90 deg a shape's max |psi| is read on the dense points the labels use."""

LOCATE_SOLVES = 12
"""Solves a located event may take (regula falsi converges in 3-5 from a step's bracket)."""

FOLD_LOCATE_SOLVES = 6
"""Arclength solves a fold's location may take (successive parabolic interpolation: 1-3)."""

TURN_TOL = 1e-9
"""Relative to the range's top c0: a change of c0 smaller than this is no turn (rounding)."""


@dataclass(eq=False)
class BranchPoint:
    """An accepted shape of the traced family: its c0, its solution, the branch it lies on (folds
    passed from the flat membrane) and its omega test value max |psi|."""

    c0_per_nm: float
    result: ShapeResult
    branch_id: int
    max_psi_deg: float
    natural: bool = True  # solved at a given c0 (False: an arclength step's, c0 an unknown)

    @property
    def arc(self) -> ArcPoint:
        return ArcPoint(-R0_NM * self.c0_per_nm, self.result)

    @property
    def label(self) -> str:
        return label_of(self.max_psi_deg)

    @property
    def omega_test(self) -> float:
        """max |psi| - 90 deg: its zeros are where an omega window opens or closes."""
        return self.max_psi_deg - 90.0

    @property
    def neck_nm(self) -> float:
        return neck_radius(self.result.u[X], self.result.u[PSI]) * R0_NM

    @property
    def height_nm(self) -> float:
        return float(self.result.u[Y, 0] * R0_NM)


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
    tolerance_per_nm: float = 0.0  # how far the located c0 may lie from the turning point
    point: BranchPoint | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True)
class Crossing:
    """Where max |psi| crosses 90 deg on a branch: the omega lies on the side of larger c0
    (`opens`) or of smaller c0."""

    branch_id: int
    c0_per_nm: float
    tolerance_per_nm: float
    opens: bool
    point: BranchPoint  # the located shape nearest the crossing


@dataclass
class Family:
    """What trace_family found: every accepted shape in trace order (located ones included), the
    folds and omega crossings, how the trace ended and why."""

    params: MembraneParams
    c0_max_per_nm: float
    points: list[BranchPoint] = field(default_factory=list)
    folds: list[Fold] = field(default_factory=list)
    crossings: list[Crossing] = field(default_factory=list)
    end: TraceEnd = TraceEnd.OTHER
    reason: str = ""
    first: ShapeResult | None = None  # the solve at c0 = 0 (failed where the trace has no start)
    top_tolerance_per_nm: float = 0.0  # where the highest shape is a branch's last (no fold): the
    # distance in c0 to the step that failed past it
    dropped: int = 0  # natural shapes dropped past a located fold (see _locate_fold)
    work_sweep: int = 0  # solver work up to the first failure
    work_folds: int = 0  # ... and after it
    budget_reached: bool = False
    followed_on: bool = False  # the RESOLVE_* extension was used
    seconds: float = 0.0

    def branch(self, branch_id: int) -> list[BranchPoint]:
        """A branch's shapes in c0 order (c0 is monotone along a branch: folds separate branches)."""
        pts = [p for p in self.points if p.branch_id == branch_id]
        for f in self.folds:  # the fold's own shape ends the branch before it and starts the one after
            if f.point is not None and branch_id in (f.branch_before, f.branch_after) and f.point not in pts:
                pts.append(f.point)
        return sorted(pts, key=lambda p: p.c0_per_nm)

    @property
    def branch_ids(self) -> list[int]:
        return sorted({p.branch_id for p in self.points})

    @property
    def top_per_nm(self) -> float:
        """The highest c0 with an open shape on any branch (a located upper fold counts)."""
        c = [p.c0_per_nm for p in self.points] + [f.c0_per_nm for f in self.folds if f.kind == "upper"]
        return max(c) if c else -math.inf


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
    """Whether a branch closes its neck before it can reach target_c0_per_nm (the highest c0 with
    a shape so far): the snaking approach to a pinch, the neck narrowing towards zero while c0
    creeps.

    c0_per_nm, neck_nm: the latest accepted shapes of one branch, oldest first (no fold between
    them). True when the last NECK_WINDOW of them all have a neck, it narrows at every step to
    below NECK_CLOSING_FRACTION of the patch radius, and the secant through the first and last,
    extrapolated to zero neck radius with NECK_SAFETY times its slope, stays below the target:
    NECK_SAFETY * |c_last - c_first| / (n_first - n_last) * n_last < target - c_last. No branch
    then reaches above the target with an open neck (budmap.outcomes: closed_neck there).
    """
    c = np.asarray(c0_per_nm, dtype=float)[-NECK_WINDOW:]
    n = np.asarray(neck_nm, dtype=float)[-NECK_WINDOW:]
    if n.size < NECK_WINDOW or not np.all(np.isfinite(n)) or not np.all(np.diff(n) < 0):
        return False
    if n[-1] >= NECK_CLOSING_FRACTION * radius_nm:
        return False
    return bool(NECK_SAFETY * abs(c[-1] - c[0]) / (n[0] - n[-1]) * n[-1] < target_c0_per_nm - c[-1])


@dataclass(frozen=True)
class _Stop:
    """Why arclength continuation ended the family, and what that says of its fate."""

    why: str
    end: TraceEnd = TraceEnd.OTHER


@dataclass
class _Natural:
    """How a run of natural steps ended: top / bottom (the range's ends), failed, self_contact,
    pinch (a closing neck), budget; the history to go on from, the step to go on with, the last
    failed solve."""

    why: str
    history: list[BranchPoint]
    step_per_nm: float
    failed: ShapeResult | None = None
    why_text: str = ""  # what the trace says of it (a closing neck)


def trace_family(params: MembraneParams, c0_max_per_nm: float, preset: SolverPreset, max_folds: int = 2,
                 max_arc_steps: int = 40, work_budget: float = 3.0, resolve: bool = True) -> Family:
    """Trace the branches from the flat membrane at c0 = 0 over [0, c0_max_per_nm] in steps of
    their own, passing up to max_folds folds (more where resolve and the fate above the highest
    shape is unknown), and locate the family's events on them. Never raises for a failed solve."""
    return _Tracer(params, float(c0_max_per_nm), preset, max_folds, max_arc_steps, work_budget, resolve).run()


class _Tracer:
    def __init__(self, params, c0_max, preset, max_folds, max_arc_steps, work_budget, resolve):
        if not work_budget > 0:
            raise ValueError(f"work_budget must be > 0, got {work_budget!r}")
        self.params, self.c0_max, self.preset = params, c0_max, preset
        self.max_folds, self.max_arc_steps, self.work_budget, self.resolve = max_folds, max_arc_steps, work_budget, resolve
        self.fam = Family(params, c0_max)
        self.budget = _Budget()
        self.radius = params.radius_nm
        self.tol = TOLERANCE_C0_R / self.radius  # in 1/nm
        self.turn_tol = TURN_TOL * max(c0_max, 1e-12)
        self.prob0 = problem_at(params, 0.0, preset)

    # --- the budget --------------------------------------------------------------------------
    def _fate_unknown(self) -> bool:
        return self.fam.top_per_nm < self.c0_max - self.turn_tol

    def _extend(self) -> bool:
        """Raise the limits once, where the fate above the top is unknown (RESOLVE_*)."""
        if not self.resolve or self.fam.followed_on or self.budget.limit is None or not self._fate_unknown():
            return False
        self.fam.followed_on = True
        self.max_folds += RESOLVE_FOLDS
        self.budget.limit += RESOLVE_BUDGET * max(self.fam.work_sweep, 1)
        return True

    def _budget_left(self) -> bool:
        return not self.budget.exhausted or self._extend()

    # --- solves ------------------------------------------------------------------------------
    def _deadline(self) -> float:
        return cpu_deadline(self.preset.time_limit_s)

    def _point(self, c0: float, res: ShapeResult, branch: int, natural: bool = True) -> BranchPoint:
        """A traced shape with its omega test value: max |psi| on the points its label is read on
        (budmap.shapes.max_tangent_angle_deg) within PSI_DENSE_DEG of 90 deg, where an event may
        lie, and on the mesh nodes further off (a lower bound that differs by well under a degree)."""
        psi = float(np.degrees(np.max(np.abs(res.u[PSI]))))
        if abs(psi - 90.0) < PSI_DENSE_DEG:
            psi = max_tangent_angle_deg(problem_at(self.params, c0, self.preset), res.sol, res.a)
        return BranchPoint(float(c0), res, branch, psi, natural)

    def _solve_between(self, a: BranchPoint, b: BranchPoint, c0: float, branch: int) -> BranchPoint | None:
        """The shape at c0 between two shapes of one piece of branch (natural continuation from
        their linear interpolation, on the mesh of the nearer one), or None."""
        near, far = (a, b) if abs(c0 - a.c0_per_nm) <= abs(c0 - b.c0_per_nm) else (b, a)
        mesh = near.result.a
        w = (c0 - near.c0_per_nm) / (far.c0_per_nm - near.c0_per_nm)
        guess = (1.0 - w) * near.result.u + w * far.result.sol(mesh)
        res = solve_shape(problem_at(self.params, c0, self.preset), mesh, guess, self.preset, self._deadline(),
                          max_nodes=int(self.preset.trial_node_growth * mesh.size) + 20)
        self.budget.add(res.work)
        return self._point(c0, res, branch) if res.converged else None

    def _arc_solve(self, base: tuple[BranchPoint, BranchPoint], ds: float, branch: int):
        """The arclength step of length ds from base[1] along the secant base[0] -> base[1]."""
        res, C0 = solve_arclength(self.prob0, base[0].arc, base[1].arc, ds, self.preset, self._deadline())
        self.budget.add(res.work)
        return res, (self._point(-C0 / R0_NM, res, branch, natural=False) if res.converged else None)

    # --- the trace ---------------------------------------------------------------------------
    def run(self) -> Family:
        t0 = time.perf_counter()
        fam = self.fam
        first = initial_shape(self.params, self.preset, self._deadline())
        fam.first = first.result
        self.budget.add(first.result.work)
        if not first.result.converged:
            fam.end = no_start_end(self.params)
            fam.reason = no_initial_shape(self.params, first.result)
        else:
            self._trace(self._point(0.0, first.result, 0))
        if self.budget.limit is None:  # natural continuation never failed
            fam.work_sweep = self.budget.spent
        fam.work_folds = self.budget.spent - fam.work_sweep
        fam.budget_reached = self.budget.exhausted
        fam.seconds = time.perf_counter() - t0
        return fam

    def _trace(self, p0: BranchPoint) -> None:
        fam = self.fam
        fam.points.append(p0)
        if self.c0_max <= 0.0:
            fam.end = TraceEnd.GRID
            return
        node_cap = PINCH_GROWTH * p0.result.n_nodes
        history, branch, direction = [p0], 0, 1
        step = None
        reason = ""
        while self._budget_left():
            nat = self._natural(history, direction, branch, step)
            history, step = nat.history, nat.step_per_nm
            if nat.why == "top":
                fam.end = TraceEnd.GRID
                break
            if nat.why == "bottom":
                reason = "the branch past the last fold runs down to c0 = 0 without turning back"
                break
            if nat.why == "budget":
                break
            if nat.why == "pinch":
                reason = nat.why_text
                fam.end = TraceEnd.PINCH
                break
            res = nat.failed
            last = history[-1]
            fam.top_tolerance_per_nm = max(fam.top_tolerance_per_nm, step)
            reason = f"continuation in c0 failed after c0 = {last.c0_per_nm:.6g} 1/nm ({res.status.value})"
            if fam.folds:
                reason += f" on branch {branch}, after {len(fam.folds)} fold(s)"
            if self.budget.limit is None:
                fam.work_sweep = self.budget.spent
                self.budget.limit = self.budget.spent * (1.0 + self.work_budget)
            if nat.why == "self_contact":
                fam.end = TraceEnd.SELF_CONTACT
                break
            if len(fam.folds) >= self.max_folds and not self._extend():
                reason += f"; max_folds = {self.max_folds} passed"
                break
            if last.result.n_nodes > node_cap:
                reason += f"; mesh grown past {PINCH_GROWTH}x: a pinching neck"
                fam.end = TraceEnd.PINCH
                break
            passed = self._pass_fold(history, direction, branch, node_cap)
            if isinstance(passed, _Stop):
                fam.end = passed.end
                if not self.budget.exhausted:
                    reason += f"; arclength continuation ended: {passed.why}"
                break
            history, branch, direction, step = passed
        if fam.end is not TraceEnd.GRID:
            self._refine_end(node_cap)
        if fam.followed_on:
            reason += f"; followed on to its fate ({RESOLVE_FOLDS} more folds, {RESOLVE_BUDGET:g} x more work allowed)"
        if self.budget.exhausted:
            reason += f"; fold-passing work budget ({self.work_budget:g} x the work before the first failure) spent"
        fam.reason = reason.lstrip("; ")

    def _natural(self, history: list[BranchPoint], direction: int, branch: int, step: float | None) -> _Natural:
        """Natural continuation in c0 from history[-1] in `direction`, from lattice point to lattice
        point (multiples of LATTICE_STEP_PER_NM), halving where a step fails (budmap.steps.advance:
        on small meshes, TRACE_HALVINGS times, then arclength steps take over)."""
        preset = self.preset
        necks = [(p.c0_per_nm, p.neck_nm) for p in history if p.branch_id == branch]
        while True:
            if not self._budget_left():
                return _Natural("budget", history, step)
            target = self._next_lattice(history[-1].c0_per_nm, direction)
            adv = advance(self.params, preset, [Point(p.c0_per_nm, p.result) for p in history], target,
                          self._deadline(), max_halvings=TRACE_HALVINGS, last_try_grows=False, step=step)
            self.budget.add(adv.work)
            step = adv.step
            # every shape the advance accepted on the way (a halved step's too) is a shape of the branch
            known = {id(p.result) for p in history}
            for point in adv.history:
                if id(point.result) in known:
                    continue
                pt = self._point(point.c0_per_nm, point.result, branch)
                self._omega_events(history, pt)
                self.fam.points.append(pt)
                history = [history[-1], pt]
                necks.append((pt.c0_per_nm, pt.neck_nm))
            res = adv.result
            if res.converged and history[-1].c0_per_nm == target:
                closing = self._neck_closes(necks)
                if closing:
                    return _Natural("pinch", history, step, why_text=closing)
                if direction > 0 and target == self.c0_max:
                    return _Natural("top", history, step)
                if direction < 0 and target == 0.0:
                    return _Natural("bottom", history, step)
                continue
            if res.status is Status.SELF_CROSSING:
                return _Natural("self_contact", history, step, res)
            return _Natural("failed", history, step, res)

    def _next_lattice(self, c0: float, direction: int) -> float:
        """The next lattice point past c0 in direction (within the range [0, c0_max])."""
        k = c0 / LATTICE_STEP_PER_NM
        if direction > 0:
            nxt = (math.floor(k + 1e-9) + 1) * LATTICE_STEP_PER_NM
            return self.c0_max if nxt >= self.c0_max - self.turn_tol else nxt
        nxt = (math.ceil(k - 1e-9) - 1) * LATTICE_STEP_PER_NM
        return 0.0 if nxt <= self.turn_tol else nxt

    def _refine_end(self, node_cap: int) -> None:
        """Where the highest shape is the last of a branch running up (no fold above it: the neck
        pinches, the contour meets itself, or the solver fails there), bisect natural steps past it
        until the step that fails is under the tolerance: the open shapes end within that step."""
        fam = self.fam
        top = max(fam.points, key=lambda p: p.c0_per_nm)
        if top.branch_id % 2 or any(f.kind == "upper" and f.c0_per_nm >= top.c0_per_nm - self.tol for f in fam.folds):
            return
        pts = fam.branch(top.branch_id)
        if len(pts) < 2 or pts[-1] is not top:
            return
        history = pts[-2:]
        step = max(fam.top_tolerance_per_nm, 2 * self.tol)
        for _ in range(LOCATE_SOLVES):
            if step <= self.tol:
                break
            target = history[-1].c0_per_nm + step
            if target > self.c0_max:
                break
            a, u = predict([Point(p.c0_per_nm, p.result) for p in history], target, self.preset.secant_predictor)
            res = solve_shape(problem_at(self.params, target, self.preset), a, u, self.preset, self._deadline(),
                              max_nodes=int(self.preset.trial_node_growth * a.size) + 20)
            self.budget.add(res.work)
            if res.converged and res.n_nodes <= node_cap:
                pt = self._point(target, res, top.branch_id)
                self._omega_events(history, pt)
                fam.points.append(pt)
                history = [history[-1], pt]
            step *= 0.5
        fam.top_tolerance_per_nm = step

    # --- omega events ------------------------------------------------------------------------
    def _omega_events(self, history: list[BranchPoint], new: BranchPoint, arc_base=None, ds: float = 0.0,
                      fold_sigma: float | None = None) -> None:
        """Locate where max |psi| crosses 90 deg between history[-1] and the new shape (and,
        where the test function has an extremum near 0 at history[-1], whether it crosses there).
        arc_base, ds: the new shape is the arclength step ds from arc_base (then located by
        arclength solves; a fold at fold_sigma splits the step between two branches)."""
        last = history[-1]
        if last.omega_test * new.omega_test < 0:
            self._locate_crossing(last, new, arc_base, ds, fold_sigma)
            return
        if arc_base is None and len(history) >= 2:
            prev = history[-2]
            g = (prev.omega_test, last.omega_test, new.omega_test)
            extremum = (g[1] - g[0]) * (g[2] - g[1]) < 0 and abs(g[1]) < PSI_NEAR_DEG
            if extremum and prev.branch_id == last.branch_id == new.branch_id:
                self._refine_extremum(prev, last, new)

    def _refine_extremum(self, a: BranchPoint, b: BranchPoint, c: BranchPoint) -> None:
        """Max |psi| has an extremum near 90 deg between a and c (natural shapes of one branch, b
        the middle one): refine it by parabolic interpolation in c0; where it crosses 90 deg,
        locate each crossing."""
        pts = [a, b, c]
        for _ in range(FOLD_LOCATE_SOLVES):
            pts.sort(key=lambda p: p.c0_per_nm)
            g = np.array([p.omega_test for p in pts])
            changes = np.flatnonzero(np.sign(g[1:]) != np.sign(g[:-1]))
            if changes.size:
                for i in changes:
                    self._locate_crossing(pts[i], pts[i + 1], None, 0.0, None)
                return
            x = np.array([p.c0_per_nm for p in pts])
            k = min(max(int(np.argmin(np.abs(g))), 1), len(pts) - 2)
            if x[k + 1] - x[k - 1] < 2 * self.tol:
                return
            vertex = _parabola_vertex(x[k - 1:k + 2], g[k - 1:k + 2])
            if vertex is None or not x[k - 1] < vertex[0] < x[k + 1]:
                return
            new = self._solve_between(pts[k - 1], pts[k + 1], vertex[0], b.branch_id)
            if new is None:
                return
            self.fam.points.append(new)
            pts.append(new)
            if abs(new.omega_test - vertex[1]) < 0.05 and np.sign(new.omega_test) == np.sign(g[k]):
                return  # the extremum is resolved and stays on its side of 90 deg

    def _locate_crossing(self, a: BranchPoint, b: BranchPoint, arc_base, ds: float, fold_sigma) -> None:
        """Regula falsi (Illinois) for max |psi| = 90 deg between two shapes whose test values have
        opposite signs, to TOLERANCE_C0_R: natural solves between them, or arclength solves in
        the step's own arclength sigma in (0, ds) when they are arclength shapes (arc_base)."""
        if arc_base is None:
            lo, hi = (a.c0_per_nm, a), (b.c0_per_nm, b)  # (coordinate, shape)
        else:
            lo, hi = (0.0, a), (ds, b)
        f_lo, f_hi = lo[1].omega_test, hi[1].omega_test
        for _ in range(LOCATE_SOLVES):
            if abs(hi[1].c0_per_nm - lo[1].c0_per_nm) <= 2 * self.tol:
                break
            x = (lo[0] * f_hi - hi[0] * f_lo) / (f_hi - f_lo)
            left, right = min(lo[0], hi[0]), max(lo[0], hi[0])
            x = min(max(x, left + 0.01 * (right - left)), right - 0.01 * (right - left))
            if arc_base is None:
                pt = self._solve_between(lo[1], hi[1], x, a.branch_id)
            else:
                branch = b.branch_id if fold_sigma is not None and x > fold_sigma else a.branch_id
                _, pt = self._arc_solve(arc_base, x, branch)
            if pt is None:
                break
            self.fam.points.append(pt)
            f = pt.omega_test
            if f * f_hi < 0:
                lo, f_lo = hi, f_hi
            else:
                f_lo *= 0.5  # Illinois: the end kept counts for half, so both ends move
            hi, f_hi = (x, pt), f
        ends = sorted((lo[1], hi[1]), key=lambda p: p.c0_per_nm)
        g0, g1 = ends[0].omega_test, ends[1].omega_test
        c = ends[0].c0_per_nm + (ends[1].c0_per_nm - ends[0].c0_per_nm) * (-g0) / (g1 - g0)
        half = 0.5 * abs(ends[1].c0_per_nm - ends[0].c0_per_nm)
        nearest = min(ends, key=lambda p: abs(p.c0_per_nm - c))
        branch = nearest.branch_id
        self.fam.crossings.append(Crossing(branch, float(c), float(half), opens=g1 > 0, point=nearest))

    # --- folds -------------------------------------------------------------------------------
    def _pass_fold(self, history: list[BranchPoint], direction: int, branch: int, node_cap: int):
        """Pseudo-arclength continuation from the end of history (which ran in c0's direction)
        round the fold where natural continuation failed, until the branch has made two steps in
        the new direction; then hand back to c0 control. Returns (history, branch, direction,
        step) also when no fold turns up within FOLD_SEARCH_STEPS accepted steps (direction
        unchanged), or why the family ends (a _Stop)."""
        if len(history) < 2:
            return _Stop("no two shapes to start the arc from")
        fam = self.fam
        a1 = history[-1].result.a
        du = history[-1].result.u - history[-2].result.sol(a1)
        dC = history[-1].arc.C0 - history[-2].arc.C0
        ds = 0.5 * float(np.sqrt(inner(a1, du, du, self.prob0.d.a_max) + dC * dC))
        ds_max, ds_min = 8.0 * ds, ds / 16.0
        accepted, folds_here, moved = 0, 0, 0
        branch_necks: list[tuple[float, float]] = []
        pts = list(history[-2:])
        for _ in range(self.max_arc_steps):
            if not self._budget_left():
                return _Stop("fold-passing work budget spent")
            base = (pts[-2], pts[-1])
            res, new = self._arc_solve(base, ds, branch)
            if res.status is Status.SELF_CROSSING:
                return _Stop("the contour crosses itself", TraceEnd.SELF_CONTACT)
            if new is None:
                ds *= 0.5
                if ds < ds_min:
                    return _Stop("arclength steps shrank without converging")
                continue
            if res.n_nodes > node_cap:
                return _Stop(f"mesh grown past {PINCH_GROWTH}x: a pinching neck", TraceEnd.PINCH)
            accepted += 1
            last = pts[-1]
            dc = new.c0_per_nm - last.c0_per_nm
            fold_sigma = None
            if dc * direction < -self.turn_tol:
                fold = self._locate_fold(base, ds, new, direction, branch)
                fold_sigma = fold[1]
                fam.folds.append(fold[0])  # (_locate_fold moved the shapes past it to branch + 1)
                branch += 1
                folds_here += 1
                direction = -direction
                moved = 0
                branch_necks = []
            else:
                moved += 1
            self._omega_events([last], new, base, ds, fold_sigma)
            fam.points.append(new)
            self._lattice_crossed(last, new)
            pts = [last, new]
            branch_necks.append((new.c0_per_nm, new.neck_nm))
            closing = self._neck_closes(branch_necks)
            if closing:
                return _Stop(closing, TraceEnd.PINCH)
            ds = min(ds * 1.3, ds_max)
            if new.c0_per_nm > self.c0_max:
                return _Stop("the branch reaches past the range's top c0", TraceEnd.GRID)
            if new.c0_per_nm < 0.0:
                return _Stop("the branch runs below c0 = 0")
            if (folds_here and moved >= 2) or (folds_here == 0 and accepted >= FOLD_SEARCH_STEPS):
                return pts, branch, direction, None  # natural continuation tries the whole step first
        return _Stop(f"{self.max_arc_steps} arclength steps without handing back")

    @staticmethod
    def _fold_bracket(samples, direction: int):
        """The three samples (sigma, shape) round the extreme c0."""
        pts = sorted(samples, key=lambda s: s[0])
        k = int(np.argmax([direction * p.c0_per_nm for _, p in pts]))
        k = min(max(k, 1), len(pts) - 2)
        return pts[k - 1:k + 2]

    def _lattice_crossed(self, last: BranchPoint, new: BranchPoint) -> None:
        """Every lattice point an arclength step crosses, solved at exactly its c0 (from the two
        shapes' interpolation), as a shape of the branch the step ended on: the lattice is read
        off the trace as it is, so a grid on it costs no solve of its own."""
        lo, hi = sorted((last.c0_per_nm, new.c0_per_nm))
        k0 = math.floor(lo / LATTICE_STEP_PER_NM + 1e-9) + 1
        for k in range(k0, math.ceil(hi / LATTICE_STEP_PER_NM - 1e-9)):
            c0 = k * LATTICE_STEP_PER_NM
            if not (lo + self.turn_tol < c0 < hi - self.turn_tol) or c0 > self.c0_max:
                continue
            w = (c0 - last.c0_per_nm) / (new.c0_per_nm - last.c0_per_nm)
            mesh = new.result.a
            guess = (1.0 - w) * last.result.sol(mesh) + w * new.result.u
            res = solve_shape(problem_at(self.params, c0, self.preset), mesh, guess, self.preset, self._deadline())
            self.budget.add(res.work)
            if res.converged:
                self.fam.points.append(self._point(c0, res, new.branch_id))

    def _neck_closes(self, necks: list[tuple[float, float]]) -> str:
        """Why the branch's neck closes before it can reach the lattice point above the highest shape
        so far, from its latest shapes (c0, neck nm), or ""."""
        c0 = [c for c, _ in necks]
        neck = [n for _, n in necks]
        target = self._next_lattice(max(self.fam.top_per_nm, c0[-1]), +1)
        if not neck_closing(c0, neck, target, self.radius):
            return ""
        return (f"the neck closes: it narrows to {neck[-1]:.3g} nm at c0 = {c0[-1]:.6g} 1/nm, too slowly in c0 to "
                f"reach above the highest shape, {self.fam.top_per_nm:.6g} 1/nm")

    def _locate_fold(self, base, ds: float, new: BranchPoint, direction: int, branch: int):
        """The turning point of c0 between base[0] and new (c0 turned back within the step from
        base[1]): successive parabolic interpolation of c0 in the step's arclength sigma (base[0]
        at -|secant|, base[1] at 0, new at ds), each trial an arclength solve from base[1]. Returns
        (Fold, sigma of the fold)."""
        prev, last = base
        a1 = last.result.a
        du = last.result.u - prev.result.sol(a1)
        dC = last.arc.C0 - prev.arc.C0
        norm = float(np.sqrt(inner(a1, du, du, self.prob0.d.a_max) + dC * dC))
        # natural shapes come from meshes of their own, and near a fold that shows in c0: the turning
        # point is located on arclength shapes alone, all solved from the same base (prev, last)
        samples = [(ds, new)]
        for sigma, shape in ((0.0, last), (-norm, prev)):
            if shape.natural:
                _, shape = self._arc_solve(base, sigma, branch)
            if shape is not None:
                samples.append((sigma, shape))
                if shape is not last and shape is not prev:
                    self.fam.points.append(shape)
        error = math.inf
        for _ in range(FOLD_LOCATE_SOLVES):
            if len(samples) < 3:
                break
            tri = self._fold_bracket(samples, direction)
            vertex = _parabola_vertex(np.array([s for s, _ in tri]), np.array([p.c0_per_nm for _, p in tri]))
            if vertex is None:
                break
            if not tri[0][0] < vertex[0] < tri[2][0]:
                # the turning point lies outside the samples: one step further out, on that side
                outer = tri[0][0] if vertex[0] <= tri[0][0] else tri[2][0]
                vertex = (outer + (outer - tri[1][0]), vertex[1])
            _, pt = self._arc_solve(base, vertex[0], branch)
            if pt is None:
                break
            error = abs(pt.c0_per_nm - vertex[1])
            samples.append((vertex[0], pt))
            self.fam.points.append(pt)
            if error <= self.tol:
                break
        tri = self._fold_bracket(samples, direction) if len(samples) >= 3 else samples
        sigma_f, best = max(tri, key=lambda t: direction * t[1].c0_per_nm)
        c0_f = best.c0_per_nm
        if not math.isfinite(error):
            # not refined: the turning point lies within the c0 spread of its bracket
            error = max(abs(c0_f - p.c0_per_nm) for _, p in tri)
        samples.sort(key=lambda s: s[0])
        k = next(i for i, (_, p) in enumerate(samples) if p is best)
        for s, p in samples:  # shapes past the turning point in the step lie on the next branch
            if s > sigma_f:
                p.branch_id = branch + 1
        if sigma_f < 0.0 and last.natural:
            last.branch_id = branch + 1
        # a natural shape of the branch past its located turning point is no shape of it: near a
        # fold a coarse mesh "solves" c0 a little past the turning point (45 nm, 0.02 pN/nm:
        # 0.018272 1/nm at balanced, the fold at 0.0182465 on arclength shapes, 0.0182462 at accurate)
        past = [p for p in self.fam.points if p.natural and p.branch_id in (branch, branch + 1)
                and direction * (p.c0_per_nm - c0_f) > max(error, self.tol)]
        self.fam.points = [p for p in self.fam.points if p not in past]
        self.fam.dropped += len(past)
        before = samples[k - 1][1] if k > 0 else prev
        after = samples[k + 1][1] if k + 1 < len(samples) else new
        fold = Fold(float(c0_f), best.height_nm, before.label, after.label, branch, branch + 1,
                    "upper" if direction > 0 else "lower", before.c0_per_nm, after.c0_per_nm,
                    float(error), best)
        return fold, sigma_f


def _parabola_vertex(x: np.ndarray, y: np.ndarray) -> tuple[float, float] | None:
    """(x, y) of the vertex of the parabola through three points, or None where they are collinear."""
    x0, x1, x2 = x
    y0, y1, y2 = y
    d = (x0 - x1) * (x0 - x2) * (x1 - x2)
    if d == 0:
        return None
    A = (x2 * (y1 - y0) + x1 * (y0 - y2) + x0 * (y2 - y1)) / d
    B = (x2 * x2 * (y0 - y1) + x1 * x1 * (y2 - y0) + x0 * x0 * (y1 - y2)) / d
    if A == 0:
        return None
    xv = -B / (2 * A)
    C = y0 - A * x0 * x0 - B * x0
    return float(xv), float(C - B * B / (4 * A))
