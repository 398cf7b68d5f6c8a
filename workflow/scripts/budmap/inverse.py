"""Shape to parameters: every parameter set of a scene whose solver shape reproduces an observed
profile within its noise (`budmap infer`).

The statistic: with independent noise of standard deviation sigma on r and z, the distance of an
observed point to the true contour is (for a contour that is straight on the scale of sigma) the
normal component of that noise, N(0, sigma^2). So chi2 = sum_i d_i^2 / sigma^2, d_i the distance
from observed point i to the model contour (budmap.contour), follows chi-square with n degrees of
freedom at the true parameters (n - 1 with a fitted vertical offset), and a parameter set is
*consistent* when chi2 <= the 95% quantile of that distribution: the true one passes with
probability 0.95 (a bit more, as curvature and cropping only shorten distances).

How the set is found (the surrogate proposes, the solver decides):
1. proposals: the scaled shape regressor on a scrambled Sobol sample of the scene's box (c0
   always free), ranked by the same distance, two more samples zooming in on the best ones; and
   the solver shapes the models were trained on (every branch; dataset.parquet beside models/,
   without its test split), ranked the same way: the regressor learns one shape per parameter
   point, so it cannot propose the omega of a fold branch where a U is the primary shape;
2. seeds: the best few proposals with distinct (tension, radius, ...), every one
   of them (a profile may fit in separate regions), are solved by budmap.folds.trace_branches
   over the scene's c0 grid, which gives every branch's shapes (the U and omega that coexist
   between two folds included; not followed on past a snap-through to where the neck closes,
   which costs several traces: step 3 does that where the fit asks for it); each is scored;
3. refinement: least squares (scipy's trust-region reflective, box = the scene's ranges) on the
   signed distances from the best solved shapes, every evaluation a solve warm-started from the
   nearest solved shape of the same branch (rescaled to the new radius). A run whose evaluations
   fail next to its branch's shapes has walked onto a fold of the branch or a closing neck (the
   profile wants a shape past it: most of the search's failed solves were there, docs/inverse.md):
   it stops; for the best two such optima that do not fit, a trace at the optimum's own
   parameters follows the branches on to where the neck closes, and least squares starts again
   from its best shape there (Search._follow_on). Where no seed reached the bound, the optima that stopped while
   still descending go on (Budget.refine_rounds), and then more seeds are traced
   (Budget.rescue_seeds) before the answer is "nothing reproduces";
4. the set: from each consistent optimum, each parameter is walked both ways along the valley
   floor (its step from the linearised region, the others following its regression slope, a
   Gauss-Newton correction where a step leaves the region, Broyden updates of the Jacobian) until
   the region ends (along a face of the box where a parameter reaches its range's end), walks that
   spent their solves inside walk on, and samples round the members widen it; every point solved
   and checked, and every interval end says why it is there (budmap.inverse_explore);
5. the best shape's branch is located by a trace at its own (tension, radius, ...);
6. where nothing fits at the given noise (or --sigma-nm auto), the set at the noise the data need
   (the Birge ratio x sigma): every solved shape scored again there, and the set explored
   (Search.answer; the optimum of a least-squares fit does not depend on sigma).
The observed profile (reading, checks, synthetic traces) is budmap.observation; step 1 is
budmap.inverse_propose, step 4 budmap.inverse_explore (Search's phases, each a module, on plain data); the answer
(fit.json, the console, the set, the noise the data need, the figure) budmap.inverse_report, on the
plain records this module builds (inverse -> inverse_explore, inverse_report; never back).
Every reported parameter set is a checked solver shape (solve.ShapeResult.converged: solve_bvp's
success and the a-posteriori residual check, no self-crossing). Work is bounded by counts of
solves, not time, so the same input gives the same answer on any machine.
"""

from __future__ import annotations

import json
import math
import time
from collections import Counter, defaultdict
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats
from scipy.optimize import least_squares

from .contour import Contour, fit_offset
from .helfrich import LAM, PSI, H, L, X, Y, Problem
from .inverse_explore import WalkEnd, explore, walk_on, widen
from .inverse_propose import Proposals
from .inverse_report import (EDGE_FRACTION, PLAUSIBLE_NOISE_FRACTION, InverseResult, Member, Observed, SceneBox,
                             SearchRecord)
from .models.features import FeatureScaler
from .observation import Observation, ProfileError, check_profile
from .params import R0_NM, MembraneParams
from .presets import SolverPreset, get_preset
from .shapes import dense_samples, label_of
from .solve import ShapeResult, cpu_deadline, solve_shape

REGRESSOR_FILE = "regressor_scaled.pt"
CONFIDENCE = 0.95


# --------------------------------------------------------------------------- the scene


@dataclass(frozen=True)
class SearchSpace(SceneBox):
    """The scene's free parameters (c0 first) with their ranges, the fixed ones, and its c0 grid."""

    c0_grid: np.ndarray  # the scene's c0 grid: the traces run on it

    def to_params(self, u: np.ndarray) -> dict[str, float]:
        theta = self.low + np.clip(u, 0.0, 1.0) * (self.high - self.low)
        return {n: float(v) for n, v in zip(self.names, theta)}

    def to_unit(self, theta: dict[str, float]) -> np.ndarray:
        return np.array([(theta[n] - lo) / (hi - lo) for n, lo, hi in zip(self.names, self.low, self.high)])

    def membrane(self, u: np.ndarray) -> MembraneParams:
        return MembraneParams(**(self.fixed | self.to_params(u)))


def search_space(models_dir: str | Path) -> tuple[SearchSpace, Path]:
    """The scene of a models dir and its regressor's path, or ProfileError naming what is missing.

    The free parameters are c0 and the scene's varied ones (whatever the regressor learnt on: raw
    parameters or groups); their ranges, the fixed values and the c0 grid come from the sidecar's
    `scene` entry when it has one, else from the provenance of the dataset the models were
    trained on (results/{scene}/dataset.parquet, beside models/).
    """
    models_dir = Path(models_dir)
    if not models_dir.is_dir():
        raise ProfileError(f"--models-dir {models_dir}: not a directory")
    reg = models_dir / REGRESSOR_FILE
    side = reg.with_name(reg.stem + ".meta.json")
    missing = [p.name for p in (reg, side) if not p.is_file()]
    if missing:
        raise ProfileError(f"--models-dir {models_dir}: missing {missing} (the scaled shape regressor proposes "
                           "candidates; train it with the workflow's train_regressor rule)")
    meta = json.loads(side.read_text())
    scene = meta.get("scene")
    if scene is None:
        dataset = models_dir.parent / "dataset.parquet"
        if not dataset.is_file():
            raise ProfileError(f"--models-dir {models_dir}: the sidecar {side.name} names no scene and there is no "
                               f"dataset at {dataset} to read the scene's ranges and fixed parameters from")
        from .dataset import read_provenance

        scene = read_provenance(dataset)["scene"]
    vary = scene["vary"]
    names = ["c0_per_nm", *vary]
    inputs = FeatureScaler.from_json(meta["scaler"]).inputs if "scaler" in meta else tuple(meta.get("features", ()))
    absent = [f for f in inputs if f not in names and f not in scene["fixed"]]
    if absent:
        raise ProfileError(f"{side}: the regressor reads {absent}, which scene {scene.get('name')!r} neither varies "
                           f"({list(vary)}) nor fixes")
    c0 = scene["c0_per_nm"]
    low = np.array([c0["min"]] + [vary[f]["min"] for f in names[1:]], float)
    high = np.array([c0["max"]] + [vary[f]["max"] for f in names[1:]], float)
    grid = np.linspace(c0["min"], c0["max"], int(c0["steps"]))
    return SearchSpace(scene.get("name", models_dir.parent.name), tuple(names), low, high,
                       {k: float(v) for k, v in scene["fixed"].items()}, grid), reg


# --------------------------------------------------------------------------- solved shapes


@dataclass
class Solved:
    """A checked solver shape at parameters u (unit box) and its misfit to the observation."""

    u: np.ndarray
    params: MembraneParams
    result: ShapeResult
    branch: int  # the branch of the seed trace its warm starts descend from (see Search.locate_branch)
    family: int  # seed x SEED_FAMILY + trace x TRACE_FAMILY + branch: warm starts stay on one branch of one trace
    source: str
    chi2: float = math.nan
    rms_nm: float = math.nan
    offset_nm: float = 0.0
    label: str = ""
    signed: np.ndarray | None = None
    r_nm: np.ndarray | None = None
    z_nm: np.ndarray | None = None

    @property
    def seed(self) -> int:
        return self.family // SEED_FAMILY

    def member(self, names: tuple[str, ...]) -> Member:
        d = self.params.as_dict()
        return Member({n: d[n] for n in names}, self.chi2, self.rms_nm, self.label, self.seed, self.branch,
                      self.offset_nm, self.source, self.r_nm, self.z_nm, self.signed)


SEED_FAMILY = 10_000
TRACE_FAMILY = 100
"""Solved.family = seed x SEED_FAMILY + trace x TRACE_FAMILY + branch (trace 0: the seed's own,
1: one that follows the branches on, at the seed's or its optimum's parameters)."""
FOLLOW_ON = 2
"""Search._follow_on traces on from at most this many optima (the best)."""
RETRACE_FACTOR = 10.0
"""A seed's trace whose best chi2 exceeds this many times its proposal's (and the bound) is traced
again, following its branches on (Search._refine_seeds)."""


def contour_nm(params: MembraneParams, res: ShapeResult, preset: SolverPreset) -> tuple[np.ndarray, np.ndarray, float]:
    """The shape's contour in nm (z from the flat membrane at the clamped edge), densely sampled,
    and its largest tangent angle (deg)."""
    prob = Problem(params.dimensionless(), eps=preset.eps)
    _, u = dense_samples(prob, res.sol, res.a)
    return u[X] * R0_NM, (u[Y] - u[Y, -1]) * R0_NM, float(np.degrees(np.max(np.abs(u[PSI]))))


@dataclass
class Budget:
    """Counts, not seconds: the same input does the same work on any machine."""

    proposals: int = 2**12
    zoom: int = 2**10  # per zoom round: half-widths 0.1 and 0.03 of the box round the best 8
    screen_points: int = 60  # observed points the surrogate's proposals are ranked on
    # seeds, walks and samples measured on 114 micrograph, polyline and full-domain profiles
    # (benchmarks/inverse.py, docs/inverse.md): 3 / 6 / 10 left the truth outside the set in 23 of
    # 93 consistent cases and answered "nothing reproduces" in 7; 8 / 20 / 60 in 6 and 2 (4 and 2
    # with the walks along the box's faces), at a median 6.3 s per profile instead of 2.5
    seeds: int = 8
    refine_evals: int = 50
    # where no seed's refinement reached the bound, a least squares that stopped while still
    # descending goes on from its best shape, at most this many more times (Search.run) ...
    refine_rounds: int = 3
    # ... and where still none did, this many more seeds, the next distinct proposals (pressure case
    # 131 of benchmarks/inverse.py, a polyline: a tall hill past the regressor's trained P / 2L,
    # reached from the 14th seed)
    rescue_seeds: int = 8
    walk_solves: int = 20  # per parameter and direction
    # walks that stop with their solves spent, still inside the region, walk on this many more
    # times from where they stopped (inverse_explore.walk_on): the set's end is then found, or
    # the answer says the set may extend beyond
    walk_rounds: int = 2
    samples: int = 60  # per explored optimum, round the set's members (inverse_explore.widen)


RESCUE_FACTOR = 10.0
"""Rescue seeds (Budget.rescue_seeds) are traced where the best optimum's chi2 exceeds this many
times the bound (Search._far_off)."""
NO_SHAPE_STEP = 0.02
"""A least-squares evaluation that fails this close to a solved shape of its branch (unit box) has
no shape on that branch there: the branch folds or its neck closes. NO_SHAPE_FAILS of them end the
run, and a trace at the optimum's own parameters, which passes folds, gives the branches there."""
NO_SHAPE_FAILS = 3
RETRIES = {"refine": 2, "sample": 0, "walk": 0}
"""How often a failed warm start is retried through the midpoint, per phase: the walks halve their
own steps after a failure, so a retry there solves the same point twice, and a sample is a probe
(one that fails says that no shape of its branch is there)."""


class _NoShapeNear(Exception):
    """Raised inside least squares: its evaluations fail next to solved shapes (NO_SHAPE_STEP)."""


class Search(Proposals):
    """One search for one observation: its solved shapes, their misfits, and the phases that make
    them (Proposals: inverse_propose; trace, solve_near and refine here; the set's walks and
    samples: inverse_explore, through solve_near)."""

    def __init__(self, obs: Observation, space: SearchSpace, preset: str | SolverPreset = "balanced",
                 fit_offset: bool = False, budget: Budget | None = None, seed: int = 0):
        self.obs = obs
        self.space = space
        self.preset = get_preset(preset)
        self.fit_offset = fit_offset
        self.budget = budget or Budget()
        self.seed = seed
        self.dof = obs.n - (1 if fit_offset else 0)
        self.confidence = CONFIDENCE
        self.threshold = float(stats.chi2.ppf(CONFIDENCE, self.dof))
        self.solved: list[Solved] = []
        self.optima: list[tuple[Solved, np.ndarray | None]] = []
        self.ends: list[WalkEnd] = []
        self.stuck: set[int] = set()  # families whose least squares stopped where their branch has no shapes
        self.seed_chi2: list[float] = []  # each seed's proposed chi2 (Proposals.pick_seeds)
        self.retraces = 0  # seeds traced again following their branches on
        self.last_trace_limited = False
        self.why = "given"
        self.branch_info: dict | None = None
        self.records: list[SearchRecord] = []
        self._reset_counts()

    def _reset_counts(self) -> None:
        self.n_solves = 0
        self.n_failed = 0
        self.n_traces = 0
        self.seconds_traces = 0.0
        self.solves: dict[str, Counter] = defaultdict(Counter)  # phase -> status -> count
        self.phase_seconds: dict[str, float] = {}
        self.phase_cpu_seconds: dict[str, float] = {}  # CPU: what a loaded machine does not change
        self.reused = len(self.solved)

    # ---- scoring
    def score(self, s: Solved) -> Solved:
        r, z, max_psi = contour_nm(s.params, s.result, self.preset)
        contour = Contour(r, z)
        if self.fit_offset:
            dz, near = fit_offset(contour, self.obs.r_nm, self.obs.z_nm)
        else:
            dz, near = 0.0, contour.nearest(self.obs.r_nm, self.obs.z_nm)
        s.offset_nm = float(dz)
        s.signed = near.signed_nm / self.obs.sigma_nm
        s.chi2 = float(np.sum(s.signed**2))
        s.rms_nm = float(np.sqrt(np.mean(near.distance_nm**2)))
        s.label = label_of(max_psi)
        s.r_nm, s.z_nm = r, z
        self.solved.append(s)
        return s

    @property
    def consistent(self) -> list[Solved]:
        return [s for s in self.solved if s.chi2 <= self.threshold]

    def best(self) -> Solved | None:
        return min(self.solved, key=lambda s: s.chi2) if self.solved else None

    # ---- the solver
    def trace(self, u: np.ndarray, family: int, phase: str = "trace", resolve: bool = True) -> list[Solved]:
        """Every branch's shapes for the seed's (tension, radius, ...), c0 from 0 past the seed's.
        resolve False: no branch followed on past a snap-through to where its neck closes
        (budmap.folds.trace_branches; a seventh of the cost, the closing necks' shapes left out)."""
        from .folds import trace_branches

        sp = self.space
        c0_seed = sp.to_params(u)["c0_per_nm"]
        span = sp.high[0] - sp.low[0]
        top = min(sp.high[0], max(1.5 * c0_seed, c0_seed + 0.25 * span))
        grid = sp.c0_grid[sp.c0_grid <= top + 1e-12]
        params = sp.membrane(u)
        self.n_traces += 1
        t0 = time.perf_counter()
        traced = trace_branches(params, grid, self.preset, resolve=resolve)
        self.seconds_traces += time.perf_counter() - t0
        # stopped by its limits (max folds, work budget), not at the grid's top, a closing neck or
        # the Laplace bound: following the branches on would go further (Search._refine_seeds)
        self.last_trace_limited = getattr(traced.end, "value", "other") == "other"
        out = []
        for rec, res in zip(traced.records, traced.results):
            self.solves[phase][str(rec["status"])] += 1
            if res is None or not res.converged:
                continue
            uu = u.copy()
            uu[0] = (rec["c0_per_nm"] - sp.low[0]) / span
            branch = int(rec["branch_id"])
            out.append(self.score(Solved(uu, params.with_c0(rec["c0_per_nm"]), res, branch, family + branch, phase)))
        return out

    def solve_near(self, u: np.ndarray, anchor: Solved, source: str, depth: int = 0) -> Solved | None:
        """The shape at u, warm-started from a solved shape (rescaled to the new radius); where that
        fails, through the midpoint (RETRIES levels for the phase). None when it does not converge."""
        u = np.clip(u, 0.0, 1.0)
        params = self.space.membrane(u)
        prob = Problem(params.dimensionless(), eps=self.preset.eps)
        s = params.radius_nm / anchor.params.radius_nm
        lam_old = anchor.result.u[LAM, -1]
        a = anchor.result.a * (s * s)
        a[-1] = prob.d.a_max
        g = anchor.result.sol(np.minimum(a / (s * s), anchor.result.a[-1]))
        g[X] *= s
        g[Y] *= s
        g[H] /= s
        g[L] /= s
        g[LAM] = prob.d.lam + (g[LAM] - lam_old) / (s * s)
        # a small mesh budget: a diverging guess fails fast and goes through the midpoint instead
        res = solve_shape(prob, a, g, self.preset, cpu_deadline(self.preset.time_limit_s),
                          max_nodes=int(1.5 * a.size) + 50)
        self.n_solves += 1
        self.solves[source][res.status.value] += 1
        if res.converged:
            return self.score(Solved(u, params, res, anchor.branch, anchor.family, source))
        self.n_failed += 1
        if depth >= RETRIES.get(source, 2) or np.max(np.abs(u - anchor.u)) < 1e-4:
            return None
        mid = self.solve_near(0.5 * (u + anchor.u), anchor, source, depth + 1)
        return None if mid is None else self.solve_near(u, mid, source, depth + 1)

    def nearest(self, u: np.ndarray, family: int | None = None, pool: list[Solved] | None = None) -> Solved:
        pool = [s for s in (pool or self.solved) if family is None or s.family == family] or self.solved
        return min(pool, key=lambda s: float(np.sum((s.u - u) ** 2)))

    def locate_branch(self, best: Solved) -> dict:
        """Which traced branch the best shape lies on: trace_branches at its own (tension, radius,
        ...), on the scene's grid with its c0 added, and the shape there that matches it (the
        warm starts that found it may have come from another branch's parameters). Where none
        matches, the branch of the seed trace its warm starts came from (`located` false)."""
        from .folds import trace_branches

        sp = self.space
        c0 = best.params.c0_per_nm
        span = sp.high[0] - sp.low[0]
        top = min(sp.high[0], max(1.5 * c0, c0 + 0.25 * span))
        grid = np.union1d(sp.c0_grid[sp.c0_grid <= top + 1e-12], [c0])
        step = int(np.searchsorted(grid, c0))
        self.n_traces += 1
        traced = trace_branches(best.params.with_c0(0.0), grid, self.preset)
        pick = np.linspace(0, best.r_nm.size - 1, 400).round().astype(int)
        found = []
        for rec, res in zip(traced.records, traced.results):
            self.solves["locate"][str(rec["status"])] += 1
            if rec["step"] != step or res is None or not res.converged:
                continue
            r, z, max_psi = contour_nm(best.params, res, self.preset)
            gap = float(np.sqrt(np.mean(Contour(r, z).distances(best.r_nm[pick], best.z_nm[pick]) ** 2)))
            found.append({"branch": int(rec["branch_id"]), "label": label_of(max_psi), "rms_gap_nm": gap})
        match = min(found, key=lambda f: f["rms_gap_nm"]) if found else None
        located = match is not None and match["rms_gap_nm"] < 0.5
        folds = [{"kind": f.kind, "c0_per_nm": f.c0_per_nm} for f in traced.folds]
        return {"branch": match["branch"] if located else best.branch, "located": located,
                "seed_branch": best.branch, "shapes_at_best": found, "folds": folds}

    # ---- refinement
    def refine(self, start: Solved, rounds: int = 0) -> tuple[Solved, np.ndarray | None, bool]:
        """Least squares on the signed distances from `start`, inside the box; the best shape met,
        the Jacobian (in sigma per unit of the box) at the end, and whether the run stopped where
        its branch has no shapes (NO_SHAPE_STEP). With `rounds`, a run that ends short of the
        bound while still descending (its best chi2 down by more than 2% over the run) goes on
        from its best shape, `rounds` more runs at most: a warm start that fails to converge
        returns a large residual, the trust region shrinks round it, and the run stops on xtol
        after a few evaluations (rigidity case 4 of benchmarks/inverse.py, a polyline: chi2 372
        after 7 evaluations; a second run from there reached 127 against the bound of 147)."""
        n_fail = np.full(self.obs.n, 10.0 * math.sqrt(self.threshold / self.obs.n))
        family = start.family
        near_fails = [0]

        def residuals(u):
            anchor = self.nearest(u, family)
            s = self.solve_near(u, anchor, "refine")
            if s is not None:
                return s.signed
            if np.max(np.abs(np.clip(u, 0.0, 1.0) - anchor.u)) < NO_SHAPE_STEP:
                near_fails[0] += 1
                if near_fails[0] >= NO_SHAPE_FAILS:
                    raise _NoShapeNear
            return n_fail

        best, jac, stuck = start, None, False
        for _ in range(1 + rounds):
            try:
                fit = least_squares(residuals, best.u, bounds=(0.0, 1.0), method="trf", jac="2-point", diff_step=0.004,
                                    x_scale=0.05, max_nfev=self.budget.refine_evals, xtol=1e-4, ftol=1e-4)
                jac = fit.jac
            except _NoShapeNear:
                jac, stuck = None, True
            except (ValueError, np.linalg.LinAlgError):
                jac = None
            before = best.chi2
            best = min((s for s in self.solved if s.family == family), key=lambda s: s.chi2)
            if stuck or best.chi2 <= self.threshold or best.chi2 > 0.98 * before:
                break
        if jac is None:
            jac = self.jacobian(best)
        return best, jac, stuck

    def jacobian(self, at: Solved, h: float = 0.004) -> np.ndarray | None:
        """One-sided differences of the signed distances (sigma per unit of the box), each parameter
        stepped the way its branch has a shape (d to 2d solves): where least squares stopped
        without one."""
        cols = []
        for k in range(at.u.size):
            for sign in (1.0, -1.0):
                u = at.u.copy()
                u[k] = min(1.0, max(0.0, u[k] + sign * h))
                if abs(u[k] - at.u[k]) < 1e-12:
                    continue
                q = self.solve_near(u, at, "refine", depth=RETRIES["refine"])
                if q is not None:
                    cols.append((q.signed - at.signed) / (u[k] - at.u[k]))
                    break
            else:
                return None
        return np.column_stack(cols)

    # ---- all of it
    def run(self, regressor, library: pd.DataFrame | None = None) -> InverseResult:
        """The first search: proposals, seeds, refinement, and the set where one fits."""
        t0 = time.perf_counter()
        lap = self._lap(t0)
        table = self.propose(regressor, library)
        lap("propose")
        seeds = self.pick_seeds(table, self.budget.seeds + self.budget.rescue_seeds)
        # every seed, also after a consistent optimum: a profile may fit within the noise in
        # separate regions (pressure case 16 of benchmarks/inverse.py: the truth's region is
        # reached only from the second and third seeds; warm starts from the first land on
        # another solution there)
        self._refine_seeds(seeds[:self.budget.seeds], 0, self.optima, lap)
        self._follow_on(self.optima, lap)
        # before answering "nothing reproduces": the optima go on while they descend, then more seeds
        self._go_on(self.optima, lap)
        if self._far_off(self.optima):
            more = []
            self._refine_seeds(seeds[self.budget.seeds:], self.budget.seeds, more, lap, "rescue")
            self._go_on(more, lap)
            self.optima += more
        self._explore(lap)
        self._locate(lap)
        self.records.append(self.record(time.perf_counter() - t0))
        return self.result()

    def answer(self, regressor, library: pd.DataFrame | None = None, auto: bool = False) -> InverseResult:
        """`budmap infer`'s whole answer: the first search (at 1 nm for auto), then, where it is
        auto or nothing fits at the given noise, the set at the noise the data need (the Birge
        ratio times the sigma searched at), from the same solved shapes scored again there (no
        proposal, trace or least squares is repeated: the fit's optimum does not depend on sigma)
        and explored at that noise. No second search where the profile is too flat, nor where that
        noise would exceed a tenth of the profile's height (no fit at a plausible noise)."""
        if auto:
            self.why = "auto"
        first = self.run(regressor, library)
        best = self.best()
        if best is None or self.obs.flatness():
            return first
        needed = self.obs.sigma_nm * math.sqrt(max(best.chi2, 0.0) / self.dof)
        if not (auto or not self.consistent):
            return first
        if needed > PLAUSIBLE_NOISE_FRACTION * self.obs.height_nm:
            return self.result(plausible=False)
        if auto:
            note = (f"sigma estimated from the data (auto): {needed:.3g} nm, the Birge ratio of a first search at "
                    f"{self.obs.sigma_nm:g} nm")
        else:
            note = (f"at the noise these data need: sigma {needed:.3g} nm (the Birge ratio "
                    f"{needed / self.obs.sigma_nm:.3g} times the given {self.obs.sigma_nm:g} nm), not the given sigma")
        t0 = time.perf_counter()
        explored = any(b.chi2 <= self.threshold for b, _ in self.optima)
        self.at_sigma(needed)
        lap = self._lap(t0)
        if not (explored and needed <= self.records[0].sigma_nm):
            self._explore(lap)  # (a smaller noise: the set is inside what the first search walked)
        if self.best() is not best:
            self._locate(lap)
        self.records.append(self.record(time.perf_counter() - t0, "needed"))
        return self.result(note=note)

    def at_sigma(self, sigma_nm: float) -> None:
        """Score every solved shape, the optima and their Jacobians again at another noise (chi2
        scales as 1 / sigma^2; the bound depends on the points alone)."""
        f = self.obs.sigma_nm / sigma_nm
        self.obs = replace(self.obs, sigma_nm=float(sigma_nm))
        for s in self.solved:
            s.signed = s.signed * f
            s.chi2 *= f * f
        self.optima = [(b, None if j is None else j * f) for b, j in self.optima]
        if f < 1.0:  # a larger noise: the set grows past where the walks stopped
            self.ends = []
        self._reset_counts()

    def _lap(self, t0: float):
        clock = [t0, time.process_time()]

        def lap(name):
            now, cpu = time.perf_counter(), time.process_time()
            self.phase_seconds[name] = self.phase_seconds.get(name, 0.0) + now - clock[0]
            self.phase_cpu_seconds[name] = self.phase_cpu_seconds.get(name, 0.0) + cpu - clock[1]
            clock[:] = [now, cpu]

        return lap

    def _refine_seeds(self, seeds: list[np.ndarray], first_index: int, optima: list, lap, phase: str = "trace") -> None:
        """Trace each seed (not following its branches on past a snap-through to where the neck
        closes) and refine its best shape; append (optimum, Jacobian) to optima, and the optimum's
        family to self.stuck where its least squares stopped where its branch has no shapes. A
        trace whose best shape misfits by over RETRACE_FACTOR times what its proposal promised
        (and the bound) did not reach the shape the proposal saw, which lies further on: it is
        traced again following its branches on (a hill past three folds, rigidity combinations 16
        and 201 of benchmarks/inverse.py, lay only there). Only where the trace stopped by its
        limits (there is more to follow), and for the first FOLLOW_ON such seeds: a sphere on a
        neck, which no solver shape fits, promises more than any trace keeps."""
        for index, u in enumerate(seeds, start=first_index):
            shapes = self.trace(u, index * SEED_FAMILY, phase, resolve=False)
            promised = self.seed_chi2[index] if index < len(self.seed_chi2) else math.nan
            best = min((s.chi2 for s in shapes), default=math.inf)
            # (NaN promised: never)
            if (best > RETRACE_FACTOR * max(promised, self.threshold) and self.last_trace_limited
                    and self.retraces < FOLLOW_ON):
                self.retraces += 1
                shapes += self.trace(u, index * SEED_FAMILY + TRACE_FAMILY, "follow", resolve=True)
            lap("trace")
            if shapes:
                best, jac, stuck = self.refine(min(shapes, key=lambda s: s.chi2))
                optima.append((best, jac))
                if stuck:
                    self.stuck.add(best.family)
                lap("refine")

    def _follow_on(self, optima: list, lap) -> None:
        """Where the best optima are not consistent and their least squares stopped where the
        branch has no shapes (a fold, or a neck that closes past a snap-through: the profile wants
        a shape beyond), a trace at the optimum's own parameters that follows the branches on to
        where the neck closes (budmap.folds.trace_branches, resolve), and least squares again from
        its best shape where that fits better. For the best FOLLOW_ON optima only: such a trace
        costs several seed traces (a sphere on a neck fitted 20% better so, chi2 119 against 148;
        a profile that fits lost nothing without it)."""
        ranked = sorted(range(len(optima)), key=lambda i: optima[i][0].chi2)[:FOLLOW_ON]
        for i in ranked:
            best = optima[i][0]
            if best.chi2 <= self.threshold or best.family not in self.stuck:
                continue
            there = self.trace(best.u, best.seed * SEED_FAMILY + TRACE_FAMILY, "follow", resolve=True)
            lap("follow")
            better = min(there, key=lambda s: s.chi2, default=None)
            if better is not None and better.chi2 < best.chi2:
                new, jac, stuck = self.refine(better)
                if stuck:
                    self.stuck.add(new.family)
                if new.chi2 < best.chi2:
                    optima[i] = (new, jac)
                lap("refine")

    def _any_consistent(self, optima: list) -> bool:
        return any(best.chi2 <= self.threshold for best, _ in optima)

    def _far_off(self, optima: list) -> bool:
        """Whether the best optimum is so far off (chi2 over RESCUE_FACTOR times the bound) that
        another region may hold the answer: rescue seeds are traced then. A best fit closer than
        that fits at the noise the data need (at most sqrt(RESCUE_FACTOR) times the given), in the
        region found; the one benchmark case rescued (pressure combination 131, a polyline) had
        its first eight seeds at 177 times the bound."""
        best = min((b.chi2 for b, _ in optima), default=math.inf)
        return best > RESCUE_FACTOR * self.threshold

    def _go_on(self, optima: list, lap) -> None:
        """Where no optimum is consistent: each goes on while it descends (refine's rounds), best
        first, until one reaches the bound."""
        if self._any_consistent(optima):
            return
        for i in sorted(range(len(optima)), key=lambda i: optima[i][0].chi2):
            best, jac, _ = self.refine(optima[i][0], self.budget.refine_rounds)
            optima[i] = (best, jac if jac is not None else optima[i][1])
            if best.chi2 <= self.threshold:
                break
        lap("refine")

    def _explore(self, lap) -> None:
        """The consistent set round every consistent optimum: profile walks both ways per
        parameter, walks on from those that spent their solves inside, and samples round the
        members (inverse_explore)."""
        rng = np.random.default_rng(self.seed)
        b = self.budget
        for best, jac in self.optima:
            if best.chi2 > self.threshold:
                continue
            ends = explore(best, jac, self.threshold, b.walk_solves, self.solve_near)
            for _ in range(b.walk_rounds):
                if not any(e.reason == "budget" for e in ends):
                    break
                ends = walk_on(ends, self.threshold, b.walk_solves, self.solve_near)
            self.ends += ends
            pool = [s for s in self.consistent if s.family == best.family] or [best]
            widen(pool, ends[-1].jac if ends else jac, self.threshold, b.samples, rng, self.solve_near)
        lap("explore")

    def _locate(self, lap) -> None:
        best = self.best()
        if best is not None:
            self.branch_info = self.locate_branch(best)
            lap("locate_branch")

    def interval_ends(self) -> dict[str, list[str]] | None:
        """Why the consistent set's interval ends where it does, per parameter, low and high:
        the scene's range where the set reaches it; else the reason of the walk in that direction
        that went furthest (inverse_explore.WalkEnd.reason)."""
        members = self.consistent
        if not members:
            return None
        u = np.array([m.u for m in members])
        out = {}
        for k, name in enumerate(self.space.names):
            sides = []
            for sign, value in ((-1.0, u[:, k].min()), (1.0, u[:, k].max())):
                if (value <= EDGE_FRACTION) if sign < 0 else (value >= 1.0 - EDGE_FRACTION):
                    sides.append("range")
                    continue
                walks = [e for e in self.ends if e.k == k and e.sign == sign]
                far = max(walks, key=lambda e: sign * e.last.u[k], default=None)
                sides.append("budget" if far is None else far.reason)
            out[name] = sides
        return out

    def record(self, seconds: float, why: str | None = None) -> SearchRecord:
        best = self.best()
        names = self.space.names
        per_seed: dict[int, float] = {}
        for m in self.solved:
            per_seed[m.seed] = min(per_seed.get(m.seed, math.inf), m.chi2)
        return SearchRecord(
            sigma_nm=self.obs.sigma_nm, why=why or self.why, threshold=self.threshold,
            members=[m.member(names) for m in self.consistent], best=None if best is None else best.member(names),
            best_chi2_per_seed={str(k): float(v) for k, v in sorted(per_seed.items())},
            n_solved=len(self.solved) - self.reused, n_solves=self.n_solves, n_failed=self.n_failed,
            n_traces=self.n_traces, solves={k: dict(v) for k, v in self.solves.items()},
            phase_seconds=dict(self.phase_seconds), phase_cpu_seconds=dict(self.phase_cpu_seconds), seconds=seconds, reused=self.reused,
            interval_ends=self.interval_ends())

    def result(self, note: str = "", plausible: bool = True) -> InverseResult:
        """The answer as plain records (budmap.inverse_report), every search so far in it."""
        sp, obs = self.space, self.obs
        best = self.best()
        observed = Observed(obs.r_nm, obs.z_nm, self.dof, self.fit_offset, obs.height_nm, obs.flatness(),
                            obs.resampled_polyline())
        far = None if best is None else far_field(obs, best, self.fit_offset, self.threshold)
        return InverseResult(SceneBox(sp.name, sp.names, sp.low, sp.high, sp.fixed), observed, list(self.records),
                             self.confidence, self.branch_info, far, note, plausible,
                             sum(r.seconds for r in self.records))


FAR_FIELD_SHARE = 0.25
"""The far field: the outermost quarter of the traced points in r (at least FAR_FIELD_POINTS)."""
FAR_FIELD_POINTS = 5


def far_field(obs: Observation, best: Solved, fitted_offset: bool, threshold: float) -> dict | None:
    """Where the profile's far field sits against the solver's membrane, which is clamped flat at
    z = 0 far out and approaches it from above, never rising away from the bud: a line z = a + b r
    fitted to the outermost points (FAR_FIELD_SHARE; z less the fitted offset with --fit-offset).
    A far field that does not fall (by over 3 standard errors and over sigma across its span) but
    sits off z = 0 (|a| over 3 standard errors and over sigma) is a baseline offset, as a tomogram
    slice's often is, where the best shape does not fit (chi2 over the bound) or misses those
    points by as much: named, with --fit-offset (a low-tension membrane's tail is still a few nm up
    at the edge of a trace, and a shape that fits it is not second-guessed; the best shape may
    also absorb an offset, a broad hill reaching a far field 12 nm up, so its misfit alone does not
    show it). One that rises (over 3 standard errors and over sigma across its span), which no
    clamped membrane does, is a tilted trace: named, to be levelled (a tilt smaller than the tail's
    own fall there, or than sigma across the outer points, is not seen). A cropped trace's outer points
    are its bud's skirt, which falls: nothing is named. None where too few points."""
    k = max(FAR_FIELD_POINTS, int(round(FAR_FIELD_SHARE * obs.n)))
    if obs.n < 2 * FAR_FIELD_POINTS:
        return None
    outer = np.argsort(obs.r_nm)[-k:]
    ro, zo = obs.r_nm[outer], obs.z_nm[outer] - (best.offset_nm if fitted_offset else 0.0)
    rc = ro - ro.mean()
    sxx = float(np.sum(rc * rc))
    if sxx <= 0:
        return None
    slope = float(np.sum(rc * zo) / sxx)
    level = float(np.mean(zo))
    sigma = obs.sigma_nm
    se_level, se_slope = sigma / math.sqrt(k), sigma / math.sqrt(sxx)
    span = float(np.ptp(ro))
    falls = slope < -3 * se_slope and -slope * span > sigma
    gaps = zo - np.interp(ro, *_outer_part(best))
    gap = float(np.mean(gaps))
    misses = abs(gap) > 3 * se_level and abs(gap) > sigma
    out = {"points": k, "from_r_nm": float(ro.min()), "level_nm": level, "slope": slope, "gap_nm": gap,
           "offset_significant": bool(not falls and abs(level) > 3 * se_level and abs(level) > sigma
                                      and (best.chi2 > threshold or misses)),
           "slope_significant": bool(slope > 3 * se_slope and slope * span > sigma)}
    words = []
    if out["offset_significant"]:
        words.append(f"sits at z = {level:.3g} nm")
    if out["slope_significant"]:
        words.append(f"rises {slope:.2g} nm per nm of r")
    if words:
        fixes = []
        if out["offset_significant"]:
            fixes.append("--fit-offset fits a vertical offset" if not fitted_offset else
                         "its fitted offset does not bring it there")
        if out["slope_significant"]:
            fixes.append("a far field that rises is a tilted trace: level it (subtract the slope) before inferring")
        out["message"] = (f"the profile's far field (its {k} outermost points, r >= {ro.min():.3g} nm) "
                          + " and ".join(words) + ", where the solver's membrane is flat at z = 0: "
                          + "; ".join(fixes))
    return out


def _outer_part(best: Solved) -> tuple[np.ndarray, np.ndarray]:
    """The best shape's skirt and far field: its contour from its last point above a tenth of its
    height on, where r increases (as np.interp needs it)."""
    high = np.flatnonzero(best.z_nm >= 0.1 * np.max(best.z_nm))
    start = int(high[-1]) if high.size else 0
    r, z = best.r_nm[start:], best.z_nm[start:] + best.offset_nm
    keep = np.concatenate([[True], np.diff(np.maximum.accumulate(r)) > 0]) & (r >= np.maximum.accumulate(r))
    return r[keep], z[keep]


def infer(models_dir: str | Path, profile: pd.DataFrame, sigma_nm: float | None, fit_offset: bool = False,
          preset: str = "balanced", budget: Budget | None = None, seed: int = 0) -> InverseResult:
    """Check the inputs (ProfileError before any solve), then search (module docstring) and answer
    as `budmap infer` does (Search.answer: the set at the noise the data need where nothing fits at
    the given one). sigma_nm None: estimated from the data (auto)."""
    obs = check_profile(profile, AUTO_FIRST_SIGMA_NM if sigma_nm is None else sigma_nm, sigma_given=sigma_nm is not None)
    space, reg_path = search_space(models_dir)
    regressor = load_proposer(reg_path)  # its inputs were checked against the scene by search_space
    search = Search(obs, space, preset, fit_offset, budget, seed)
    return search.answer(regressor, read_library(Path(models_dir), space), auto=sigma_nm is None)


def load_proposer(path: Path):
    """The scaled shape regressor as its portable numpy copy (the same forward pass to float32
    rounding, tests/test_models.py): no torch import, a second or more of every command; the torch
    model where a models dir has no copy."""
    from .models import portable

    if portable.portable_path(path).is_file():
        return portable.load_portable(path)
    from .models.io import load_regressor

    return load_regressor(path)


AUTO_FIRST_SIGMA_NM = 1.0
"""--sigma-nm auto: the noise of the first search, whose Birge ratio estimates the data's."""


def read_library(models_dir: Path, space: SearchSpace) -> pd.DataFrame | None:
    """The solver shapes the models were trained on (results/{scene}/dataset.parquet beside models/,
    converged rows of every branch, the test split left out), as proposals: unlike the regressor,
    which learns one shape per parameter point, they hold the shapes of every fold branch."""
    path = models_dir.parent / "dataset.parquet"
    if not path.is_file():
        return None
    import pyarrow.parquet as pq

    columns = [*space.names, "converged", "split", "r_nm", "z_nm"]
    have = pq.read_schema(path).names
    if any(c not in have for c in columns):
        return None
    frame = pq.read_table(path, columns=columns).to_pandas()
    keep = frame["converged"].astype(bool) & (frame["split"] != "test")
    return frame[keep].reset_index(drop=True)
