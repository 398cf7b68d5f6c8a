"""Which combinations a scene solves, and which shard (solve job) each one goes to.

The combinations come from the scene's combos file or from a seeded draw on its grid; either
way the table and its shards depend on the config alone, so the workflow knows the shard count
when it builds the DAG.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from budmap.config import SCENE_PARAMETERS, Scene


def n_combos(scene: Scene) -> int:
    """How many combinations the scene solves."""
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
    column when it has one, else null.
    """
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
