"""Step primitives of continuation in c0, shared by the plain sweep (budmap.continuation) and
the branch tracer (budmap.branch): the problem at a given c0, the start at c0 = 0, and one advance
of natural continuation with step halving. Both import from here; neither imports the other's
internals, so the dependency runs one way: continuation -> folds -> branch -> steps.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .helfrich import Problem, flat_state
from .mesh import graded_mesh
from .outcomes import TraceEnd
from .params import MembraneParams
from .presets import SolverPreset
from .solve import ShapeResult, Status, solve_shape


@dataclass
class Point:
    """A solved point on a branch."""

    c0_per_nm: float
    result: ShapeResult


def problem_at(params: MembraneParams, c0: float, preset: SolverPreset) -> Problem:
    return Problem(params.with_c0(float(c0)).dimensionless(), eps=preset.eps)


def predict(history: list[Point], c0: float, use_secant: bool) -> tuple[np.ndarray, np.ndarray]:
    """Guess for c0 on the last shape's mesh: the last shape, or the secant through the last two."""
    last = history[-1].result
    a, u = last.a, last.u
    if use_secant and len(history) >= 2:
        prev = history[-2]
        dc = history[-1].c0_per_nm - prev.c0_per_nm
        if dc != 0.0:
            u = u + (c0 - history[-1].c0_per_nm) / dc * (u - prev.result.sol(a))
    return a, u


def initial_shape(params: MembraneParams, preset: SolverPreset, deadline: float) -> Point:
    """The shape at c0 = 0: flat without pressure (exact), inflated by pressure otherwise.

    A strong pressure on a slack membrane inflates the patch far from the flat guess; when the
    direct solve fails, the pressure is ramped up from zero (continuation in pressure).
    """
    prob = problem_at(params, 0.0, preset)
    a = graded_mesh(prob, preset.n_bulk, preset.edge_spacing, preset.edge_halfwidth, preset.pole_nodes)
    res = solve_shape(prob, a, flat_state(prob, a), preset, deadline)
    if res.converged or params.pressure_pN_per_nm2 == 0.0:
        return Point(0.0, res)
    p_full = params.pressure_pN_per_nm2
    last, done, h = None, 0.0, 0.25
    while done < 1.0:
        f = min(1.0, done + h)
        prob_f = problem_at(replace(params, pressure_pN_per_nm2=f * p_full), 0.0, preset)
        a_f, u_f = (a, flat_state(prob_f, a)) if last is None else (last.a, last.u)
        r = solve_shape(prob_f, a_f, u_f, preset, deadline)
        if r.converged:
            last, done, h = r, f, h * 1.5
        else:
            h *= 0.5
            if h < 1.0 / 256 or r.status is Status.TIME_LIMIT:
                return Point(0.0, res)
    return Point(0.0, last)


def past_bound(params: MembraneParams) -> bool:
    """Whether the pressure exceeds the Laplace bound 2 tension / radius, or the bound as measured
    with bending (budmap.groups.past_laplace_bound: under tension the start's branch ends a little
    below 2 tension / radius)."""
    from budmap import groups

    m = params
    return bool(m.pressure_pN_per_nm2 > m.laplace_pressure_pN_per_nm2 or groups.past_laplace_bound(
        m.pressure_pN_per_nm2, m.tension_pN_per_nm, m.radius_nm, m.kappa_pN_nm, m.rigidity_ratio,
        m.gaussian_modulus_step))


def no_initial_shape(params: MembraneParams, result: ShapeResult) -> str:
    """Why a sweep has no start: the failed solve at c0 = 0, and whether the pressure is past the
    Laplace bound (past_bound), where no equilibrium is expected."""
    reason = f"no shape at c0 = 0: {result.status.value}: {result.message}"
    bound = params.laplace_pressure_pN_per_nm2
    if params.pressure_pN_per_nm2 > bound:
        reason += (f"; pressure_pN_per_nm2 = {params.pressure_pN_per_nm2:.4g} exceeds 2 tension / radius = "
                   f"{bound:.4g}, the most a patch closed into a sphere can hold (Laplace): no equilibrium expected")
    elif past_bound(params):
        reason += (f"; pressure_pN_per_nm2 = {params.pressure_pN_per_nm2:.4g} is below 2 tension / radius = {bound:.4g} "
                   "but past the bound with bending (budmap.groups.pressure_group_max: under tension the branch "
                   "from the flat membrane ends a little below it): no equilibrium expected")
    return reason


def no_start_end(params: MembraneParams) -> TraceEnd:
    """How a sweep with no shape at c0 = 0 ended: at the Laplace bound, or for another reason."""
    return TraceEnd.LAPLACE if past_bound(params) else TraceEnd.NO_START


@dataclass
class Advance:
    """What one _advance call did: its last solve, the updated history, the work of all its
    solves, and the step size the next call may start from (the last that converged, doubled)."""

    result: ShapeResult
    history: list[Point]
    work: int
    step: float


def advance(params, preset, history: list[Point], c0: float, deadline: float, max_halvings: int | None = None,
             last_try_grows: bool = True, step: float | None = None) -> Advance:
    """Continue from the last accepted shape to c0 (up or down), halving the step on failure.

    Every try but the last gets a small mesh budget (a diverging Newton iteration fails fast
    instead of doubling the mesh); the last may grow the mesh by the preset's node_growth unless
    last_try_grows is False (budmap.folds, which hands a failure to arclength continuation).
    step: the first step's size (default: all the way to c0); the returned step is the one to
    start the next call from: the last that converged, doubled.
    A try that stalls (budmap.bvp.solve_bvp's stall) stops early where a cheaper way on follows:
    the preset's newton_stall where a halving follows, its looser newton_stall_handover for the
    last try when last_try_grows is False (fold passing follows); the plain sweep's last try runs
    in full (nothing follows it).
    """
    max_halvings = preset.max_halvings if max_halvings is None else max_halvings
    cur = history[-1].c0_per_nm
    h = c0 - cur if step is None else np.copysign(min(step, abs(c0 - cur)), c0 - cur)
    work, halvings = 0, 0
    while (c0 - cur) * h > 0:
        target = c0 if abs(h) >= abs(c0 - cur) else cur + h
        prob = problem_at(params, target, preset)
        a, u = predict(history, target, preset.secant_predictor)
        trial = halvings < max_halvings or not last_try_grows
        cap = int(preset.trial_node_growth * a.size) + 20 if trial else None
        # a try that stalls is stopped early where a cheaper way on follows: a halving, or (the last
        # try of a trace) fold passing, with a looser test; the plain sweep's last try runs in full
        stall = (preset.newton_stall if halvings < max_halvings
                 else None if last_try_grows else preset.newton_stall_handover)
        res = solve_shape(prob, a, u, preset, deadline, max_nodes=cap, stall=stall)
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
