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
   between two folds included); each is scored;
3. refinement: least squares (scipy's trust-region reflective, box = the scene's ranges) on the
   signed distances from the best solved shapes, every evaluation a solve warm-started from the
   nearest solved shape of the same branch (rescaled to the new radius); where no seed reached
   the bound, the optima that stopped while still descending go on (Budget.refine_rounds), and
   then more seeds are traced (Budget.rescue_seeds) before the answer is "nothing reproduces";
4. the set: from each consistent optimum, each parameter is walked both ways along the valley
   floor (its step from the linearised region, the others following its regression slope, a
   Gauss-Newton correction where a step leaves the region, Broyden updates of the Jacobian) until
   the region ends (along a face of the box where a parameter reaches its range's end), and the
   linearised region is sampled; every point solved and checked;
5. the best shape's branch is located by a trace at its own (tension, radius, ...).
The observed profile (reading, checks, synthetic traces) is budmap.observation; step 1 is
budmap.inverse_propose, step 4 budmap.inverse_explore (Search's phases, each a module); the answer
(fit.json, the set, the noise the data need, the figure) budmap.inverse_report.
Every reported parameter set is a checked solver shape (solve.ShapeResult.converged: solve_bvp's
success and the a-posteriori residual check, no self-crossing). Work is bounded by counts of
solves, not time, so the same input gives the same answer on any machine.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats
from scipy.optimize import least_squares

from .contour import Contour, fit_offset
from .helfrich import LAM, PSI, H, L, X, Y, Problem
from .inverse_explore import Exploration
from .inverse_propose import Proposals
from .inverse_report import InverseResult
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
class SearchSpace:
    """The scene's free parameters (c0 first) with their ranges, and the fixed ones."""

    scene: str
    names: tuple[str, ...]
    low: np.ndarray
    high: np.ndarray
    fixed: dict[str, float]
    c0_grid: np.ndarray  # the scene's c0 grid: the traces run on it

    def to_params(self, u: np.ndarray) -> dict[str, float]:
        theta = self.low + np.clip(u, 0.0, 1.0) * (self.high - self.low)
        return {n: float(v) for n, v in zip(self.names, theta)}

    def to_unit(self, theta: dict[str, float]) -> np.ndarray:
        return np.array([(theta[n] - lo) / (hi - lo) for n, lo, hi in zip(self.names, self.low, self.high)])

    def membrane(self, u: np.ndarray) -> MembraneParams:
        return MembraneParams(**(self.fixed | self.to_params(u)))

    def ranges(self) -> dict[str, list[float]]:
        return {n: [float(lo), float(hi)] for n, lo, hi in zip(self.names, self.low, self.high)}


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
    family: int  # 100 x the seed's index + the branch it descends from: warm starts stay on one branch
    source: str
    chi2: float = math.nan
    rms_nm: float = math.nan
    offset_nm: float = 0.0
    label: str = ""
    signed: np.ndarray | None = None
    r_nm: np.ndarray | None = None
    z_nm: np.ndarray | None = None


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
    samples: int = 60


class Search(Proposals, Exploration):
    """One search for one observation: its solved shapes, their misfits, and the phases that make
    them (Proposals: inverse_propose; trace, solve_near and refine here; Exploration: inverse_explore)."""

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
        self.n_solves = 0
        self.n_failed = 0
        self.n_traces = 0
        self.seconds_traces = 0.0
        self.branch_info: dict | None = None
        self.phase_seconds: dict[str, float] = {}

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
    def trace(self, u: np.ndarray, family: int) -> list[Solved]:
        """Every branch's shapes for the seed's (tension, radius, ...), c0 from 0 past the seed's."""
        from .folds import trace_branches

        sp = self.space
        c0_seed = sp.to_params(u)["c0_per_nm"]
        span = sp.high[0] - sp.low[0]
        top = min(sp.high[0], max(1.5 * c0_seed, c0_seed + 0.25 * span))
        grid = sp.c0_grid[sp.c0_grid <= top + 1e-12]
        params = sp.membrane(u)
        self.n_traces += 1
        t0 = time.perf_counter()
        traced = trace_branches(params, grid, self.preset)
        self.seconds_traces += time.perf_counter() - t0
        out = []
        for rec, res in zip(traced.records, traced.results):
            if res is None or not res.converged:
                continue
            uu = u.copy()
            uu[0] = (rec["c0_per_nm"] - sp.low[0]) / span
            branch = int(rec["branch_id"])
            out.append(self.score(Solved(uu, params.with_c0(rec["c0_per_nm"]), res, branch, 100 * family + branch, "trace")))
        return out

    def solve_near(self, u: np.ndarray, anchor: Solved, source: str, depth: int = 0) -> Solved | None:
        """The shape at u, warm-started from a solved shape (rescaled to the new radius); where that
        fails, through the midpoint (at most two levels). None when it does not converge."""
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
        if res.converged:
            return self.score(Solved(u, params, res, anchor.branch, anchor.family, source))
        self.n_failed += 1
        if depth >= 2 or np.max(np.abs(u - anchor.u)) < 1e-4:
            return None
        mid = self.solve_near(0.5 * (u + anchor.u), anchor, source, depth + 1)
        return None if mid is None else self.solve_near(u, mid, source, depth + 1)

    def nearest(self, u: np.ndarray, family: int | None = None, pool: list[Solved] | None = None) -> Solved:
        pool = [s for s in (pool or self.solved) if family is None or s.family == family] or self.solved
        return min(pool, key=lambda s: float(np.sum((s.u - u) ** 2)))

    def locate_branch(self, best: Solved) -> dict:
        """Which traced branch the best shape lies on: trace_branches at its own (tension, radius,
        ...), on the scene's grid with its c0 added, and the shape there that matches it (the
        warm starts that found it may have come from another branch's parameters)."""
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
            if rec["step"] != step or res is None or not res.converged:
                continue
            r, z, max_psi = contour_nm(best.params, res, self.preset)
            gap = float(np.sqrt(np.mean(Contour(r, z).distances(best.r_nm[pick], best.z_nm[pick]) ** 2)))
            found.append({"branch": int(rec["branch_id"]), "label": label_of(max_psi), "rms_gap_nm": gap})
        match = min(found, key=lambda f: f["rms_gap_nm"]) if found else None
        branch = match["branch"] if match is not None and match["rms_gap_nm"] < 0.5 else None
        folds = [{"kind": f.kind, "c0_per_nm": f.c0_per_nm} for f in traced.folds]
        return {"branch": branch, "shapes_at_best": found, "folds": folds}

    # ---- refinement
    def refine(self, start: Solved, rounds: int = 0) -> tuple[Solved, np.ndarray | None]:
        """Least squares on the signed distances from `start`, inside the box; the best shape met
        and the Jacobian (in sigma per unit of the box) at the end. With `rounds`, a run that ends
        short of the bound while still descending (its best chi2 down by more than 2% over the
        run) goes on from its best shape, `rounds` more runs at most: a warm start that fails to
        converge returns a large residual, the trust region shrinks round it, and the run stops
        on xtol after a few evaluations (rigidity case 4 of benchmarks/inverse.py, a polyline: chi2
        372 after 7 evaluations; a second run from there reached 127 against the bound of 147)."""
        n_fail = np.full(self.obs.n, 10.0 * math.sqrt(self.threshold / self.obs.n))
        family = start.family

        def residuals(u):
            anchor = self.nearest(u, family)
            s = self.solve_near(u, anchor, "refine")
            return n_fail if s is None else s.signed

        best, jac = start, None
        for _ in range(1 + rounds):
            try:
                fit = least_squares(residuals, best.u, bounds=(0.0, 1.0), method="trf", jac="2-point", diff_step=0.004,
                                    x_scale=0.05, max_nfev=self.budget.refine_evals, xtol=1e-4, ftol=1e-4)
                jac = fit.jac
            except (ValueError, np.linalg.LinAlgError):
                jac = None
            before = best.chi2
            best = min((s for s in self.solved if s.family == family), key=lambda s: s.chi2)
            if best.chi2 <= self.threshold or best.chi2 > 0.98 * before:
                break
        return best, jac

    # ---- all of it
    def run(self, regressor, library: pd.DataFrame | None = None) -> InverseResult:
        t0 = time.perf_counter()
        clock = [t0]

        def lap(name):
            now = time.perf_counter()
            self.phase_seconds[name] = self.phase_seconds.get(name, 0.0) + now - clock[0]
            clock[0] = now

        table = self.propose(regressor, library)
        lap("propose")
        seeds = self.pick_seeds(table, self.budget.seeds + self.budget.rescue_seeds)
        optima = []
        # every seed, also after a consistent optimum: a profile may fit within the noise in
        # separate regions (pressure case 16 of benchmarks/inverse.py: the truth's region is
        # reached only from the second and third seeds; warm starts from the first land on
        # another solution there)
        self._refine_seeds(seeds[:self.budget.seeds], 0, optima, lap)
        # before answering "nothing reproduces": the optima go on while they descend, then more seeds
        self._go_on(optima, lap)
        if not self._any_consistent(optima):
            more = []
            self._refine_seeds(seeds[self.budget.seeds:], self.budget.seeds, more, lap)
            self._go_on(more, lap)
            optima += more
        rng = np.random.default_rng(self.seed)
        for best, jac in optima:
            if best.chi2 <= self.threshold:
                self.explore(best, jac, rng)
        lap("explore")
        best = self.best()
        if best is not None:
            self.branch_info = self.locate_branch(best)
            lap("locate_branch")
        return self.result(time.perf_counter() - t0, table)

    def _refine_seeds(self, seeds: list[np.ndarray], first_index: int, optima: list, lap) -> None:
        """Trace each seed and refine its best shape; append (optimum, Jacobian) to optima."""
        for index, u in enumerate(seeds, start=first_index):
            shapes = self.trace(u, index)
            lap("trace")
            if shapes:
                optima.append(self.refine(min(shapes, key=lambda s: s.chi2)))
                lap("refine")

    def _any_consistent(self, optima: list) -> bool:
        return any(best.chi2 <= self.threshold for best, _ in optima)

    def _go_on(self, optima: list, lap) -> None:
        """Where no optimum is consistent: each goes on while it descends (refine's rounds), best
        first, until one reaches the bound."""
        if self._any_consistent(optima):
            return
        for i in sorted(range(len(optima)), key=lambda i: optima[i][0].chi2):
            optima[i] = self.refine(optima[i][0], self.budget.refine_rounds)
            if optima[i][0].chi2 <= self.threshold:
                break
        lap("refine")

    def result(self, seconds: float, table: pd.DataFrame | None = None) -> InverseResult:
        return InverseResult(self, seconds)


def infer(models_dir: str | Path, profile: pd.DataFrame, sigma_nm: float, fit_offset: bool = False,
          preset: str = "balanced", budget: Budget | None = None, seed: int = 0) -> InverseResult:
    """Check the inputs (ProfileError before any solve), then search (module docstring)."""
    obs = check_profile(profile, sigma_nm)
    space, reg_path = search_space(models_dir)
    from .models.io import load_regressor

    regressor = load_regressor(reg_path)  # its inputs were checked against the scene by search_space
    return Search(obs, space, preset, fit_offset, budget, seed).run(regressor, read_library(Path(models_dir), space))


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
