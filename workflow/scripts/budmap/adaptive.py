"""Adaptive sampling rounds: where to solve next, from the classifiers trained on what is solved.

Every solve gives a whole c0 line, so a round picks combinations (points of the varied
parameters' grid), not (combination, c0) points, and what decides a map is where along the line
the outcome changes: the omega onset. For a candidate combination each classifier m gives its
onset, the first c0 grid point where its omega probability p_m reaches 0.5 (the grid's end if
none), and the acquisition is, in units of the c0 grid's length,

    (max_m onset_m - min_m onset_m) + sum over c0 of max(0, 1 - 4 |p_mean - 0.5|)

the classifiers' disagreement on the onset, plus the width of the band where their mean is
unsure. A line that both models call hill (or omega) throughout scores 0; so does the plateau
of a tree model that extrapolates a constant 0.9 past the data. (A first version averaged
1 - |2 p_mean - 1| plus |p_1 - p_2| over the whole line: on the Gaussian-modulus scene it
sent its rounds to lines without a boundary, scored by such plateaus: 3 of 8 new lines crossed
the boundary, against 13 of 16 in the initial design; docs/adaptive.md.)

Only c0 a solve can answer counts: a line's shapes end at a snap-through or a closing neck, and
past that the models extrapolate. With the merged dataset at hand, each candidate's reach is
the mean highest shape step of its 3 nearest solved lines, and none (-1) above the Laplace
bound 2 tension / radius; the band and the onsets are counted up to it (acquisition(..., reach)).
(Without the bound, a pressure round put 9 of 25 picks above it, where no solve gives a shape.)

Spread: a round is picked greedily, one combination at a time, each scored

    (acquisition + FLOOR) x (1 - exp(-(d / spacing)^2))

with d the distance (unit coordinates of the varied ranges) to the nearest combination already
solved or picked and spacing = SPREAD x n_final^(-1/d_varied), half the side of the cell one
combination of the final design would own: a pick damps the score of its neighbours, so a round
does not pile its combinations onto one uncertain spot, and FLOOR lets the spread fill the space
once nothing is uncertain. (A hard cut-off, min(1, d / spacing), left points beyond the spacing
unpenalised: on a boundary that depends on tension alone it put all 24 picks of a round on one
tension; the Gaussian damping spreads them over several, tests/test_adaptive.py.) Candidates are a scrambled Sobol' set on the grid, seeded by
(seed, round), minus the grid points already solved: the same config, seed and models give the
same picks.

The classifiers are used through omega_probability() only (their predict_proba is P(omega)
for binary and multi-class models alike).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import numpy as np
import pandas as pd
from scipy.stats import qmc

from budmap.config import Scene
from budmap.models.features import OutsideTrainingRange
from budmap.params import laplace_pressure_pN_per_nm2
from budmap.sampling import (
    adaptive,
    grid_index,
    grid_values,
    n_combos,
    round_sizes,
    round_table,
    snap_unique,
    unit_coordinates,
)

CANDIDATES_LOG2 = 12
"""2^12 = 4096 Sobol' candidate points per round (each predicted along the whole c0 grid)."""

SPREAD = 0.5
"""Spacing of the spread term, in units of the final design's cell side."""

FLOOR = 1e-3
"""Acquisition floor: where no line is uncertain, the spread alone orders the candidates."""

REACH_NEIGHBOURS = 3
"""Solved lines whose highest shape predicts how far up in c0 a candidate's solve will get."""


def omega_probability(model, frame: pd.DataFrame) -> np.ndarray:
    """P(omega) of each row from one classifier (the one place adaptive sampling and the
    sensitivity call a model). Candidates span the whole scene, so rows outside the training
    ranges are expected here: that warning is for a user's single prediction, not for this."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OutsideTrainingRange)
        return np.asarray(model.predict_proba(frame), dtype=float)


def line_frame(scene: Scene, varied: pd.DataFrame, c0: np.ndarray | None = None) -> pd.DataFrame:
    """Every (combination, c0 grid point) as a feature frame: combination-major, c0-minor (c0:
    some of the grid's points instead of all)."""
    c0 = scene.c0_per_nm.grid() if c0 is None else np.asarray(c0, dtype=float)
    out = {name: np.repeat(varied[name].to_numpy(dtype=float), len(c0)) for name in scene.vary}
    return pd.DataFrame({"c0_per_nm": np.tile(c0, len(varied)), **out})[list(scene.features)]


def line_probabilities(scene: Scene, varied: pd.DataFrame, models: Sequence) -> np.ndarray:
    """(n_models, n_combinations, n_c0) omega probabilities along each combination's c0 line."""
    frame = line_frame(scene, varied)
    n_c0 = scene.c0_per_nm.steps
    return np.stack([omega_probability(m, frame).reshape(len(varied), n_c0) for m in models])


def onsets(probabilities: np.ndarray, threshold: float = 0.5) -> np.ndarray:
    """Where the probability first reaches threshold along the last axis, in grid points: linear
    between the two grid points either side (0 when the first reaches it, the axis length when
    none does). Fractional, so that two lines whose boundaries differ by less than a step do not
    tie (ties leave the choice to the spread alone)."""
    p = np.asarray(probabilities, dtype=float)
    above = p >= threshold
    first = above.argmax(axis=-1)
    before = np.take_along_axis(p, np.maximum(first - 1, 0)[..., None], axis=-1)[..., 0]
    at = np.take_along_axis(p, first[..., None], axis=-1)[..., 0]
    with np.errstate(invalid="ignore", divide="ignore"):
        frac = np.clip((threshold - before) / (at - before), 0.0, 1.0)
    position = np.where(first > 0, first - 1 + np.nan_to_num(frac, nan=1.0), 0.0)
    return np.where(above.any(axis=-1), position, float(p.shape[-1]))


def acquisition(probabilities: np.ndarray, reach: np.ndarray | None = None) -> np.ndarray:
    """(n_combinations,) onset uncertainty from (n_models, n_combinations, n_c0) probabilities:
    the spread of the models' (fractional) onsets plus the c0 points where their mean is unsure
    (weight 1 - 4 |p_mean - 0.5|, 0 outside 0.25-0.75), both over the number of c0 points.

    reach: per combination, the last c0 grid point where the solver is expected to find a shape
    (expected_reach); the band counts only points up to it and onsets beyond it count as at
    reach + 1, so a dispute about c0 no solve will reach scores nothing."""
    p = np.asarray(probabilities, dtype=float)
    n_c0 = p.shape[-1]
    onset = onsets(p)
    mean = p.mean(axis=0)
    # 1 at p_mean = 0.5 falling linearly to 0 at 0.25 and 0.75: continuous, so near-equal lines
    # score near-equal and the spread term, not the grid's alignment, separates them
    weight = np.clip(1.0 - 4.0 * np.abs(mean - 0.5), 0.0, None)
    if reach is not None:
        reach = np.asarray(reach, dtype=float)
        weight = weight * (np.arange(n_c0)[None, :] <= reach[:, None])
        onset = np.minimum(onset, reach[None, :] + 1.0)
    return (onset.max(axis=0) - onset.min(axis=0) + weight.sum(axis=-1)) / n_c0


def solved_reach(dataset: pd.DataFrame) -> pd.Series:
    """Per combo_id, the highest c0 step with a checked primary shape (-1 where none)."""
    rows = dataset[dataset["primary"].astype(bool) & dataset["converged"].astype(bool)]
    top = rows.groupby("combo_id")["step"].max()
    return top.reindex(dataset["combo_id"].unique(), fill_value=-1).astype(float)


def above_laplace_bound(scene: Scene, varied: pd.DataFrame) -> np.ndarray:
    """Combinations whose pressure exceeds 2 tension / radius (budmap.params)."""
    values = {**scene.fixed, **{k: varied[k].to_numpy(dtype=float) for k in scene.vary}}
    bound = laplace_pressure_pN_per_nm2(np.asarray(values["tension_pN_per_nm"]), np.asarray(values["radius_nm"]))
    return np.asarray(values["pressure_pN_per_nm2"]) > bound


def expected_reach(solved_units: np.ndarray, solved_top: np.ndarray, units: np.ndarray, k: int = REACH_NEIGHBOURS) -> np.ndarray:
    """The c0 step a new line's shapes are expected to reach: the mean over its k nearest solved
    lines (unit coordinates) of their highest step with a shape."""
    d = ((units[:, None, :] - solved_units[None, :, :]) ** 2).sum(axis=2)
    k = min(k, len(solved_top))
    nearest = np.argsort(d, axis=1, kind="stable")[:, :k]
    return np.asarray(solved_top, dtype=float)[nearest].mean(axis=1)


def spacing(scene: Scene) -> float:
    """The spread term's length: SPREAD x the side of one final combination's cell."""
    return SPREAD * n_combos(scene) ** (-1.0 / max(len(scene.vary), 1))


def greedy_spread(score: np.ndarray, candidates: np.ndarray, solved: np.ndarray, n: int, length: float) -> np.ndarray:
    """Indices of n candidates picked one at a time by (score + FLOOR) x (1 - exp(-(d / length)^2)),
    d the distance to the nearest solved or already picked point (unit coordinates). Ties go to
    the lower index, so the picks are a function of the inputs alone."""
    if n > len(candidates):
        raise ValueError(f"{n} picks asked from {len(candidates)} candidates")
    base = np.asarray(score, dtype=float) + FLOOR
    if len(solved):
        d = np.sqrt(((candidates[:, None, :] - solved[None, :, :]) ** 2).sum(axis=2)).min(axis=1)
    else:
        d = np.full(len(candidates), np.inf)
    picked = []
    available = np.ones(len(candidates), dtype=bool)
    for _ in range(n):
        value = np.where(available, base * -np.expm1(-((d / length) ** 2)), -np.inf)
        i = int(np.argmax(value))
        picked.append(i)
        available[i] = False
        d = np.minimum(d, np.sqrt(((candidates - candidates[i]) ** 2).sum(axis=1)))
    return np.array(picked, dtype=np.int64)


def spread_picks(score: np.ndarray, candidates: np.ndarray, solved: np.ndarray, n: int, explore: float,
                 length: float) -> np.ndarray:
    """Indices of a round's n picks among candidates (unit coordinates): explore_picks(n, explore)
    of them by the spread alone, after the rest by score with the spread (greedy_spread)."""
    n_explore = explore_picks(n, explore)
    chosen = greedy_spread(score, candidates, solved, n - n_explore, length)
    if n_explore:
        # the rest fill the space: with a constant score the spread factor alone orders them. It
        # grows with the distance d to the nearest solved or picked combination up to d ~ 6 l,
        # where it is 1 in floating point; among candidates that far the candidates' order decides.
        # (The strict farthest point instead, maximin: worse on the one seed tried, docs/adaptive.md.)
        rest = np.setdiff1d(np.arange(len(candidates)), chosen)
        far = greedy_spread(np.zeros(len(rest)), candidates[rest], np.vstack([solved, candidates[chosen]]), n_explore,
                            length)
        chosen = np.concatenate([chosen, rest[far]])
    return chosen


def candidates(scene: Scene, solved: pd.DataFrame, seed: int, round_: int) -> np.ndarray:
    """Grid indices of the round's candidates: 2^CANDIDATES_LOG2 scrambled Sobol' points (seed,
    round) snapped to the grid, without repeats and without the solved grid points."""
    engine = qmc.Sobol(d=len(scene.vary), scramble=True, rng=np.random.default_rng([seed, round_]))
    u = engine.random_base2(CANDIDATES_LOG2)
    steps = np.array([r.steps for r in scene.vary.values()])
    cells = np.minimum((u * steps).astype(np.int64), steps - 1)
    _, first = np.unique(cells, axis=0, return_index=True)
    cells = cells[np.sort(first)]
    taken = {tuple(c) for c in grid_index(scene, solved)}
    return cells[[tuple(c) not in taken for c in cells]]


def explore_picks(n: int, explore: float) -> int:
    """How many of a round's n picks the spread alone places (config sampling.adaptive.explore)."""
    return int(np.floor(n * explore + 1e-9))


def pick_round(scene: Scene, solved: pd.DataFrame, models: Sequence, n: int, seed: int, round_: int,
               dataset: pd.DataFrame | None = None, explore: float = 0.0) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The round's n new combinations (varied columns) and every candidate's score.

    solved: the combinations of the rounds before (varied columns, combo_id); models:
    classifiers trained on their merged dataset; dataset: that dataset (its highest shape per
    line limits the acquisition to the c0 a solve is expected to reach; None: the whole grid);
    explore: the share of the picks placed by the spread alone, after the acquisition's
    (`explore_picks`; 0 here, the acquisition alone; a scene's config defaults to 0.5).
    Returns (picks, candidates with columns of the varied parameters, `reach`, `acquisition`
    and `picked`).
    """
    cells = candidates(scene, solved, seed, round_)
    if len(cells) < n:
        # a nearly exhausted grid: fall back on every free grid point the Sobol' set missed
        extra = snap_unique(scene, np.random.default_rng([seed, round_]).random((n - len(cells), len(scene.vary))),
                            taken={tuple(c) for c in grid_index(scene, solved)} | {tuple(c) for c in cells})
        cells = np.vstack([cells, extra])
    varied = grid_values(scene, cells)
    units = unit_coordinates(scene, varied)
    reach = None
    if dataset is not None:
        top = solved_reach(dataset).reindex(solved["combo_id"]).fillna(-1.0).to_numpy()
        reach = expected_reach(unit_coordinates(scene, solved), top, units)
        # above the Laplace bound no shape is expected at all (the solver's census: every paper
        # combination without a shape at c0 = 0 lies above 0.97 of it), whatever the neighbours
        reach = np.where(above_laplace_bound(scene, varied), -1.0, reach)
    score = acquisition(line_probabilities(scene, varied, models), reach)
    chosen = spread_picks(score, units, unit_coordinates(scene, solved), n, explore, spacing(scene))
    table = varied.assign(reach=np.nan if reach is None else reach, acquisition=score, picked=False)
    table.loc[chosen, "picked"] = True
    return varied.iloc[chosen].reset_index(drop=True), table


def next_round_samples(
    scene: Scene, samples: pd.DataFrame, models: Sequence, round_: int, combos_per_shard: int,
    dataset: pd.DataFrame | None = None,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Round `round_`'s sample table: the rounds before (samples, with `round`) plus the new picks,
    whose combo_ids and shards continue theirs. Also returns the candidates' scores."""
    settings = adaptive(scene)
    if settings is None:
        raise ValueError(f"scene '{scene.name}' has no sampling.adaptive")
    sizes = round_sizes(scene)
    if not 1 <= round_ < len(sizes):
        raise ValueError(f"round {round_} is not one of scene '{scene.name}''s rounds 1..{len(sizes) - 1}")
    if sorted(set(samples["round"])) != list(range(round_)):
        raise ValueError(f"round {round_} needs the samples of rounds 0..{round_ - 1}, got rounds {sorted(set(samples['round']))}")
    picks, scored = pick_round(scene, samples, models, sizes[round_], int(settings["seed"]), round_, dataset,
                               float(settings["explore"]))
    new = round_table(scene, picks, round_, int(samples["combo_id"].max()) + 1, int(samples["shard"].max()) + 1,
                      combos_per_shard)
    return pd.concat([samples, new], ignore_index=True), scored.assign(round=np.int32(round_))
