"""Which combinations a scene solves, and which shard (solve job) each one goes to.

The combinations come from the scene's combos file, from a seeded draw on its grid, or (with
`sampling.adaptive`) from a space-filling initial design followed by rounds that budmap.adaptive
picks. In every case the number of combinations and the shards of each round depend on the
config alone, so the workflow knows the shard count when it builds the DAG.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from budmap.config import SCENE_PARAMETERS, Scene
from budmap.dataset import SAMPLES_SCHEMA, write_parquet_atomic

ROUND_SAMPLES_SCHEMA = SAMPLES_SCHEMA.append(pa.field("round", pa.int32(), nullable=False))
"""An adaptive scene's sample table: the usual columns and the round that chose each combination
(0 = the initial design). budmap.dataset.read_samples reads it as a plain sample table."""


def adaptive(scene: Scene) -> dict | None:
    """The scene's `sampling.adaptive` settings (initial, rounds, per_round, seed), or None."""
    return scene.sampling.get("adaptive")


def round_sizes(scene: Scene) -> list[int]:
    """New combinations per round of an adaptive scene: [initial, per_round, ..., per_round]."""
    settings = adaptive(scene)
    if settings is None:
        raise ValueError(f"scene '{scene.name}' has no sampling.adaptive")
    return [int(settings["initial"])] + [int(settings["per_round"])] * int(settings["rounds"])


def n_combos(scene: Scene) -> int:
    """How many combinations the scene solves."""
    if adaptive(scene) is not None:
        return sum(round_sizes(scene))
    if "combos_file" in scene.sampling:
        return len(pd.read_csv(scene.sampling["combos_file"], usecols=list(scene.vary)))
    return int(scene.sampling["n_combos"])


def n_shards(n: int, combos_per_shard: int) -> int:
    return math.ceil(n / combos_per_shard)


def shard_of(n: int, combos_per_shard: int) -> np.ndarray:
    """Shard of each of n consecutive combinations: ceil(n / combos_per_shard) shards whose
    sizes differ by at most one (so no shard is a small straggler)."""
    k = n_shards(n, combos_per_shard)
    return (np.arange(n) * k // n).astype(np.int32)


def shard_sizes(n: int, combos_per_shard: int) -> np.ndarray:
    return np.bincount(shard_of(n, combos_per_shard), minlength=n_shards(n, combos_per_shard))


def scene_shard_sizes(scene: Scene, combos_per_shard: int) -> np.ndarray:
    """Sizes of the scene's shards in shard order; an adaptive scene's rounds get shards of
    their own (round 0's first, then round 1's, ...), so a round never waits on a later one."""
    if adaptive(scene) is None:
        return shard_sizes(n_combos(scene), combos_per_shard)
    return np.concatenate([shard_sizes(n, combos_per_shard) for n in round_sizes(scene)])


def shard_rounds(scene: Scene, combos_per_shard: int) -> np.ndarray:
    """The round of each shard of an adaptive scene (aligned with scene_shard_sizes)."""
    return np.concatenate(
        [np.full(n_shards(n, combos_per_shard), k, dtype=np.int32) for k, n in enumerate(round_sizes(scene))]
    )


def unit_coordinates(scene: Scene, frame: pd.DataFrame) -> np.ndarray:
    """(n, n_varied) coordinates in [0, 1]: each varied parameter over its range (0.5 where the
    range is one value), the space in which designs are spread and distances are measured."""
    out = []
    for name, r in scene.vary.items():
        values = frame[name].to_numpy(dtype=float)
        out.append(np.full(len(values), 0.5) if r.max == r.min else (values - r.min) / (r.max - r.min))
    return np.column_stack(out) if out else np.zeros((len(frame), 0))


def grid_values(scene: Scene, index: np.ndarray) -> pd.DataFrame:
    """Varied parameter values of (n, n_varied) grid indices."""
    grids = [r.grid() for r in scene.vary.values()]
    return pd.DataFrame({name: grid[index[:, j]] for j, (name, grid) in enumerate(zip(scene.vary, grids))})


def grid_index(scene: Scene, frame: pd.DataFrame) -> np.ndarray:
    """(n, n_varied) indices of the grid points nearest to frame's values."""
    steps = np.array([r.steps for r in scene.vary.values()])
    return np.rint(unit_coordinates(scene, frame) * (steps - 1)).astype(np.int64).clip(0, steps - 1)


def snap_unique(scene: Scene, u: np.ndarray, taken: set[tuple[int, ...]] | None = None) -> np.ndarray:
    """Grid indices of points u in [0, 1)^d, one distinct free grid point each.

    A point goes to the grid cell it falls in (index floor(u * steps): a Latin hypercube's strata
    map to distinct values where the grid has enough of them); a point whose cell is taken goes
    to the free grid point nearest to it in unit coordinates, searched in growing neighbourhoods.
    Deterministic: points are placed in order.
    """
    steps = np.array([r.steps for r in scene.vary.values()])
    taken = set() if taken is None else set(taken)
    if len(u) + len(taken) > math.prod(steps.tolist()):
        raise ValueError(f"{len(u)} new points do not fit the {math.prod(steps.tolist())}-point grid beside {len(taken)} taken")
    scale = np.maximum(steps - 1, 1)
    out = np.empty((len(u), len(steps)), dtype=np.int64)
    for i, point in enumerate(u):
        cell = np.minimum((point * steps).astype(np.int64), steps - 1)
        reach = 0
        while tuple(cell) in taken:
            reach += 1
            offsets = np.stack(np.meshgrid(*[np.arange(-reach, reach + 1)] * len(steps), indexing="ij"), -1).reshape(-1, len(steps))
            near = cell + offsets
            near = near[((near >= 0) & (near < steps)).all(axis=1)]
            free = np.array([tuple(c) not in taken for c in near])
            if free.any():
                near = near[free]
                # nearest to the point itself (ties: the first in offset order)
                cell = near[np.argmin(((near / scale - point) ** 2).sum(axis=1), axis=0)]
        out[i] = cell
        taken.add(tuple(cell))
    return out


def initial_design(scene: Scene, n: int, seed: int) -> pd.DataFrame:
    """n distinct grid points spread over the varied ranges: a Latin hypercube
    (scipy.stats.qmc.LatinHypercube, centred-discrepancy optimised, seeded) snapped to the grid.

    A Latin hypercube rather than Sobol': its balance holds for any n (Sobol' points need a power
    of two), and each parameter's n strata are all visited.
    """
    from scipy.stats import qmc  # here, not at the top: the Snakefile imports this module (3 s)

    engine = qmc.LatinHypercube(d=len(scene.vary), optimization="random-cd", rng=np.random.default_rng(seed))
    return grid_values(scene, snap_unique(scene, engine.random(n)))


def with_round(table: pd.DataFrame, round_: int) -> pd.DataFrame:
    out = table.copy()
    out["round"] = np.int32(round_)
    return out


def round_table(scene: Scene, varied: pd.DataFrame, round_: int, first_combo: int, first_shard: int,
                combos_per_shard: int) -> pd.DataFrame:
    """One round's new combinations as sample rows: combo_ids and shards continue the earlier rounds'."""
    n = len(varied)
    out = pd.DataFrame(
        {
            "combo_id": np.arange(first_combo, first_combo + n, dtype=np.int64),
            "paper_index": pd.array([pd.NA] * n, dtype="Int64"),
            "shard": (first_shard + shard_of(n, combos_per_shard)).astype(np.int32),
        }
    )
    for name in SCENE_PARAMETERS:
        out[name] = varied[name].to_numpy(dtype=float) if name in scene.vary else scene.fixed[name]
    return with_round(out, round_)


def write_round_samples(samples: pd.DataFrame, path) -> None:
    table = pa.Table.from_pandas(samples[ROUND_SAMPLES_SCHEMA.names], schema=ROUND_SAMPLES_SCHEMA, preserve_index=False)
    write_parquet_atomic(table, path)


def read_round_samples(path) -> pd.DataFrame:
    return pq.read_table(path, schema=ROUND_SAMPLES_SCHEMA).to_pandas()


def _draw_from_grid(scene: Scene) -> pd.DataFrame:
    grids = [r.grid() for r in scene.vary.values()]
    shape = tuple(len(g) for g in grids)
    rng = np.random.default_rng(scene.sampling["seed"])
    flat = rng.choice(math.prod(shape), size=scene.sampling["n_combos"], replace=False)
    index = np.unravel_index(flat, shape)
    return pd.DataFrame({name: grid[i] for name, grid, i in zip(scene.vary, grids, index)})


def sample(scene: Scene, combos_per_shard: int) -> pd.DataFrame:
    """One row per combination: combo_id, paper_index, shard and every physical parameter.

    combo_id is the row order (of the combos file, or of the draw); paper_index is the file's
    column when it has one, else null. An adaptive scene's table is its initial design (round 0,
    with a `round` column); budmap.adaptive adds the later rounds.
    """
    if adaptive(scene) is not None:
        settings = adaptive(scene)
        design = initial_design(scene, int(settings["initial"]), int(settings["seed"]))
        return round_table(scene, design, 0, 0, 0, combos_per_shard)
    if "combos_file" in scene.sampling:
        table = pd.read_csv(scene.sampling["combos_file"])
        varied = table[list(scene.vary)].astype("float64")
        paper_index = (
            table["paper_index"].astype("Int64")
            if "paper_index" in table.columns
            else pd.Series(pd.NA, index=table.index, dtype="Int64")
        )
    else:
        varied = _draw_from_grid(scene)
        paper_index = pd.Series(pd.NA, index=varied.index, dtype="Int64")
    n = len(varied)
    out = pd.DataFrame(
        {
            "combo_id": np.arange(n, dtype=np.int64),
            "paper_index": paper_index.to_numpy(),
            "shard": shard_of(n, combos_per_shard),
        }
    )
    for name in SCENE_PARAMETERS:
        out[name] = varied[name].to_numpy() if name in scene.vary else scene.fixed[name]
    out["paper_index"] = out["paper_index"].astype("Int64")
    return out
