"""Phase maps checked against the solver itself: a dense slice solved directly, and agreement.

The slice fixes every varied parameter but tension (radius and any others), and sweeps c0 over
the scene's grid at `tension_steps` tensions evenly spread over the scene's tension range. Each
tension is one combination (combo_id = its index), swept with budmap.continuation.sweep like the
dataset (fold passing and label policy included); the slice keeps each grid point's primary row.
"""

from __future__ import annotations

import logging
import time
from concurrent.futures import ProcessPoolExecutor
from typing import Mapping

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
from threadpoolctl import threadpool_limits
from tqdm import tqdm

from budmap.config import Scene
from budmap.dataset import SHARD_SCHEMA
from budmap.params import MembraneParams

log = logging.getLogger(__name__)


def check_slice(scene: Scene, fixed: Mapping[str, float]) -> dict[str, float]:
    """The slice's fixed values: every varied parameter but tension, each inside its range."""
    needed = sorted(name for name in scene.vary if name != "tension_pN_per_nm")
    if "tension_pN_per_nm" not in scene.vary:
        raise ValueError(f"the truth slice sweeps tension; scene '{scene.name}' does not vary it")
    if sorted(fixed) != needed:
        raise ValueError(f"truth slice of scene '{scene.name}' must fix exactly {needed}, got {dict(fixed)}")
    out = {}
    for name, value in fixed.items():
        r = scene.vary[name]
        if not r.min <= float(value) <= r.max:
            raise ValueError(f"truth slice {name} = {value!r} lies outside scene '{scene.name}' range [{r.min}, {r.max}]")
        out[name] = float(value)
    return out


DEFAULT_SLICE_RADIUS = 0.15
"""Where a scene's default slice sits in normalised radius (the paper's first phase-map panel)."""


def default_slice(scene: Scene) -> dict[str, float]:
    """The slice check_slice accepts when the config gives none: the radius grid value nearest
    normalised radius DEFAULT_SLICE_RADIUS, every other varied parameter but tension at the grid
    value nearest its range's middle."""
    out = {}
    for name, r in scene.vary.items():
        if name == "tension_pN_per_nm":
            continue
        at = DEFAULT_SLICE_RADIUS if name == "radius_nm" else 0.5
        grid = r.grid()
        out[name] = float(grid[np.argmin(np.abs(grid - (r.min + at * (r.max - r.min))))])
    return out


def slice_tensions(scene: Scene, tension_steps: int) -> np.ndarray:
    if tension_steps < 2:
        raise ValueError(f"tension_steps must be >= 2, got {tension_steps!r}")
    r = scene.vary["tension_pN_per_nm"]
    return np.linspace(r.min, r.max, tension_steps)


def _limit_threads() -> None:
    # each worker process runs one single-threaded sweep; `workers` of them share the cores
    threadpool_limits(limits=1)


def _sweep(args):
    from budmap.continuation import sweep  # imported in the worker: the solver is the heavy part

    params, c0_grid, preset, solver = args
    return [row for row in sweep(params, c0_grid, preset, **solver) if row["primary"]]


def solve_slice(
    scene: Scene, fixed: Mapping[str, float], tension_steps: int, preset: str, workers: int = 1,
    follow_folds: bool = False, label_policy: str = "first", work_budget: float = 3.0,
) -> list[dict]:
    """One record per tension x c0 step in the shard columns (combo_id = tension index, shard 0)."""
    fixed = check_slice(scene, fixed)
    c0_grid = scene.c0_per_nm.grid()
    tensions = slice_tensions(scene, tension_steps)
    solver = dict(follow_folds=follow_folds, label_policy=label_policy, work_budget=work_budget)
    jobs = [
        (MembraneParams(**{**scene.fixed, **fixed, "tension_pN_per_nm": float(t)}), c0_grid, preset, solver)
        for t in tensions
    ]
    records, start = [], time.perf_counter()
    with ProcessPoolExecutor(max_workers=max(1, workers), initializer=_limit_threads) as pool:
        for i, rows in enumerate(pool.map(_sweep, jobs)):
            if len(rows) != len(c0_grid):
                raise RuntimeError(f"sweep returned {len(rows)} records for {len(c0_grid)} c0 steps")
            for row in rows:
                row.update(scene=scene.name, combo_id=i, paper_index=None, shard=0)
            records.extend(rows)
            meter = tqdm.format_meter(i + 1, len(jobs), time.perf_counter() - start, unit="tension")
            log.info(
                "%s | tension %.4g pN/nm: %d/%d converged, %d omega",
                meter, tensions[i], sum(bool(r["converged"]) for r in rows), len(rows),
                sum(r["label"] == "omega" for r in rows),
            )
    return records


def read_slice(path) -> pd.DataFrame:
    """A solved slice (written with budmap.dataset.records_to_table: the shard schema)."""
    return pq.read_table(path, schema=SHARD_SCHEMA).to_pandas()


def to_grid(frame: pd.DataFrame, values) -> np.ndarray:
    """Values aligned with frame's rows as an (n_tensions, n_c0) grid (combo_id, then step)."""
    n_t, n_c = frame["combo_id"].nunique(), frame["step"].nunique()
    if len(frame) != n_t * n_c:
        raise ValueError(f"slice is not a full grid: {len(frame)} rows for {n_t} tensions x {n_c} c0 steps")
    order = np.lexsort((frame["step"].to_numpy(), frame["combo_id"].to_numpy()))
    return np.asarray(values)[order].reshape(n_t, n_c)


def label_grid(frame: pd.DataFrame) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(tensions, c0 values, converged, omega), the last two (n_tensions, n_c0) bool grids."""
    converged = to_grid(frame, frame["converged"].to_numpy(dtype=bool))
    omega = to_grid(frame, (frame["label"] == "omega").fillna(False).to_numpy(dtype=bool)) & converged
    tensions = to_grid(frame, frame["tension_pN_per_nm"].to_numpy(dtype=float))[:, 0]
    c0 = to_grid(frame, frame["c0_per_nm"].to_numpy(dtype=float))[0]
    return tensions, c0, converged, omega


def boundary_band(converged: np.ndarray, omega: np.ndarray, steps: int) -> np.ndarray:
    """Converged points within `steps` c0 steps, at the same tension, of a converged point of the
    other label: the band next to the solver's boundary. (Along c0 only: tensions are coarser,
    and a boundary that rises with tension would otherwise widen the band.)"""
    if steps < 1:
        raise ValueError(f"band steps must be >= 1, got {steps!r}")
    from scipy.ndimage import binary_dilation  # scipy and sklearn imported where used: the Snakefile imports this module

    hill = converged & ~omega
    structure = np.ones((1, 2 * steps + 1), dtype=bool)  # grids are (tension, c0)
    near_omega = binary_dilation(omega, structure=structure)
    near_hill = binary_dilation(hill, structure=structure)
    return (hill & near_omega) | (omega & near_hill)


def agreement(frame: pd.DataFrame, proba: np.ndarray, threshold: float, band_steps: int) -> dict:
    """Fraction of converged slice points where the classifier (p >= threshold) and the solver
    agree, overall and in the boundary band; failed points have no label and are not counted."""
    from sklearn.metrics import accuracy_score

    _, _, converged, omega = label_grid(frame)
    predicted = to_grid(frame, np.asarray(proba, dtype=float)) >= threshold
    band = boundary_band(converged, omega, band_steps)
    out = {"n_points": int(converged.size), "n_converged": int(converged.sum()), "n_omega": int(omega.sum())}
    out["overall"] = float(accuracy_score(omega[converged], predicted[converged])) if converged.any() else None
    out["n_band"] = int(band.sum())
    out["band"] = float(accuracy_score(omega[band], predicted[band])) if band.any() else None
    return out


def omega_given_shape(table: pd.DataFrame) -> np.ndarray:
    """P(omega) / (P(hill) + P(omega)) from a budmap.models.portable.outcome_probabilities table: the
    omega probability where the point has an open shape, which the hill/omega scores compare
    with the solver's label (for a binary model, its own P(omega))."""
    p_shape = (table["hill"] + table["omega"]).to_numpy(dtype=float)
    omega = table["omega"].to_numpy(dtype=float)
    return np.divide(omega, p_shape, out=np.full(len(table), 0.5), where=p_shape > 0)


def slice_scores(frame: pd.DataFrame, table: pd.DataFrame, threshold: float, band_steps: int) -> dict:
    """A classifier's truth-slice scores from its outcome_probabilities table of the slice rows:
    hill/omega on the solver's hill and omega points (agreement of omega_given_shape at the
    threshold, overall and in the band) and the most probable outcome (outcome_agreement)."""
    return agreement(frame, omega_given_shape(table), threshold, band_steps) | outcome_agreement(frame, table)


def outcome_agreement(frame: pd.DataFrame, table: pd.DataFrame) -> dict:
    """Agreement of the most probable outcome with the solver's outcome (budmap.outcomes) over
    every slice point with a physical outcome (unresolved points counted, not scored), and per
    outcome. table: outcome_probabilities of the slice rows (one column per class)."""
    from budmap.outcomes import OUTCOMES, PHYSICAL_OUTCOMES

    if "outcome" not in frame.columns:
        raise ValueError("the truth slice has no outcome column: it was solved before outcomes existed; solve it again")
    truth = frame["outcome"].to_numpy(dtype=object)
    predicted = np.asarray(table.columns, dtype=object)[table.to_numpy(dtype=float).argmax(axis=1)]
    physical = np.isin(truth, PHYSICAL_OUTCOMES)
    out = {
        "n_points": int(len(frame)),
        "n_by_outcome": {o: int((truth == o).sum()) for o in OUTCOMES},
        "n_physical": int(physical.sum()),
        "overall_outcome": float(np.mean(predicted[physical] == truth[physical])) if physical.any() else None,
    }
    out["by_outcome"] = {
        o: float(np.mean(predicted[truth == o] == o)) if (truth == o).any() else None for o in PHYSICAL_OUTCOMES
    }
    shape = np.isin(truth, ("hill", "omega"))
    out["shape_points_outcome"] = float(np.mean(predicted[shape] == truth[shape])) if shape.any() else None
    return out
