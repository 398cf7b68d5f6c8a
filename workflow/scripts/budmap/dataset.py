"""The dataset's one schema, atomic Parquet writes, the merge of shards and the split.

Solve, merge, models and figures all read and write through SCHEMA (DESIGN.md, "Dataset
columns"); a shard is SCHEMA without the split column, which only the merge can assign.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
from dataclasses import asdict
from importlib import metadata
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from budmap.presets import get_preset

PROFILE_POINTS = 50
"""Points of the stored (r, z) profile, equally spaced in arc length from pole to edge."""

PHYSICAL_COLUMNS = (
    "radius_nm",
    "tension_pN_per_nm",
    "pressure_pN_per_nm2",
    "rigidity_ratio",
    "kappa_pN_nm",
    "edge_steepness",
    "gaussian_modulus_step",
)
"""Every physical input of a combination, varied or fixed (c0 is per row)."""

SPLITS = ("train", "validation", "test")

LABEL_POLICIES = ("first", "lowest_energy")
"""Which solution labels a grid point with several (config solver.label_policy)."""

RUN_KEYS = ("scene", "combo_id", "paper_index", "shard")
"""Columns only a workflow run has (which scene, combination and solve job a row comes from)."""

METADATA_KEY = b"budmap"
"""Parquet key-value metadata entry holding the provenance JSON."""

_profile = pa.list_(pa.float64(), PROFILE_POINTS)

SCHEMA = pa.schema(
    [
        pa.field("scene", pa.string(), nullable=False),
        pa.field("combo_id", pa.int64(), nullable=False),
        pa.field("paper_index", pa.int64()),
        pa.field("shard", pa.int32(), nullable=False),
        *(pa.field(name, pa.float64(), nullable=False) for name in PHYSICAL_COLUMNS),
        pa.field("step", pa.int32(), nullable=False),
        pa.field("branch_id", pa.int32(), nullable=False),
        pa.field("primary", pa.bool_(), nullable=False),
        pa.field("bvp_converged", pa.bool_(), nullable=False),
        pa.field("c0_per_nm", pa.float64(), nullable=False),
        pa.field("status", pa.string(), nullable=False),
        pa.field("message", pa.string(), nullable=False),
        pa.field("converged", pa.bool_(), nullable=False),
        pa.field("label", pa.string()),
        pa.field("omega", pa.bool_()),
        pa.field("outcome", pa.string(), nullable=False),
        pa.field("max_psi_deg", pa.float64()),
        pa.field("neck_radius_nm", pa.float64()),
        pa.field("height_nm", pa.float64()),
        pa.field("energy_pN_nm", pa.float64()),
        pa.field("r_nm", _profile),
        pa.field("z_nm", _profile),
        pa.field("n_nodes", pa.int32()),
        pa.field("residual", pa.float64()),
        pa.field("seconds", pa.float64()),
        pa.field("n_solutions", pa.int32(), nullable=False),
        pa.field("split", pa.string(), nullable=False),
    ]
)
"""A merged dataset: one primary row per combination x c0 grid point, plus any extra rows on
other traced branches (primary false); n_solutions counts the checked shapes at the grid point."""

MERGE_COLUMNS = ("n_solutions", "split")
"""Columns only the merge can fill: they need every row of a grid point, or every combination."""

SHARD_SCHEMA = pa.schema([f for f in SCHEMA if f.name not in MERGE_COLUMNS])
"""A solve job's output: SCHEMA before the merge adds n_solutions and the split."""

_FOLD_KEYS = [SCHEMA.field(name) for name in (*RUN_KEYS, *PHYSICAL_COLUMNS)]

FOLD_SCHEMA = pa.schema(
    [
        *_FOLD_KEYS,
        pa.field("fold_index", pa.int32(), nullable=False),
        pa.field("kind", pa.string(), nullable=False),
        pa.field("c0_per_nm", pa.float64(), nullable=False),
        pa.field("height_nm", pa.float64(), nullable=False),
        pa.field("label_before", pa.string(), nullable=False),
        pa.field("label_after", pa.string(), nullable=False),
        pa.field("branch_before", pa.int32(), nullable=False),
        pa.field("branch_after", pa.int32(), nullable=False),
        pa.field("c0_before_per_nm", pa.float64(), nullable=False),
        pa.field("c0_after_per_nm", pa.float64(), nullable=False),
    ]
)
"""The folds (turning points in c0) found by budmap.folds: one row per fold, in trace order.
kind "upper": c0 has a maximum there (the branch turns back down), "lower": a minimum; the
c0 of the checked shapes either side lies below (upper) or above (lower) the fold's."""

EVENT_SCHEMA = pa.schema(
    [
        *_FOLD_KEYS,
        pa.field("event_index", pa.int32(), nullable=False),
        pa.field("kind", pa.string(), nullable=False),
        pa.field("branch_id", pa.int32(), nullable=False),
        pa.field("c0_per_nm", pa.float64(), nullable=False),
        pa.field("c0_r", pa.float64(), nullable=False),
        pa.field("tolerance_c0_r", pa.float64(), nullable=False),
        pa.field("how", pa.string(), nullable=False),
        pa.field("max_psi_deg", pa.float64()),
        pa.field("height_nm", pa.float64()),
        pa.field("neck_radius_nm", pa.float64()),
        pa.field("energy_pN_nm", pa.float64()),
        pa.field("message", pa.string(), nullable=False),
    ]
)
"""The events of each combination's traced branches (budmap.events, DESIGN.md "Event table"): one
row per event, in trace order, the branch events first and then the combination's boundary."""

SAMPLES_SCHEMA = pa.schema([SCHEMA.field(name) for name in ("combo_id", "paper_index", "shard", *PHYSICAL_COLUMNS)])
"""The sample table: one row per combination, with its shard."""

PROVENANCE_PACKAGES = ("budmap", "numpy", "scipy", "pandas", "pyarrow", "snakemake")


def primary_mask(frame: pd.DataFrame, policy: str) -> np.ndarray:
    """Per grid point (combo_id, step), the row that labels it: the first reached from the flat
    membrane ("first": lowest branch_id, the paper's meaning) or the checked shape of lowest
    energy among the stable ones ("lowest_energy"); a grid point without a checked shape keeps
    its first row.

    Stable: an even branch_id. Each fold exchanges stability along a traced branch, so from the
    stable flat membrane the branches past an odd number of folds are saddles (tests/test_folds.py:
    above both stable branches in energy); a membrane rests in a minimum, not on a saddle. Only
    where a grid point has no stable checked shape does an odd branch label it.
    """
    if policy not in LABEL_POLICIES:
        raise ValueError(f"label policy must be one of {LABEL_POLICIES}, got {policy!r}")
    keys = ["combo_id", "step"] if "combo_id" in frame.columns else ["step"]
    converged = frame["converged"].astype(bool).to_numpy()
    branch = frame["branch_id"].to_numpy()
    if policy == "first":
        unstable, rank = np.zeros(len(frame), dtype=bool), branch.astype(float)
    else:
        unstable, rank = branch % 2 == 1, frame["energy_pN_nm"].to_numpy(dtype=float)
    # failed rows rank after every checked one, saddles after minima; ties go to the lower branch id
    order = pd.DataFrame({"failed": ~converged, "unstable": unstable, "rank": np.where(converged, rank, 0.0),
                          "branch": branch}, index=frame.index)
    order[keys] = frame[keys]
    by = [*keys, "failed", "unstable", "rank", "branch"]
    best = order.sort_values(by, kind="stable").groupby(keys, sort=False).head(1).index
    return frame.index.isin(best)


def above_snap_through(frame: pd.DataFrame, folds: pd.DataFrame) -> np.ndarray:
    """Rows without a shape above their combination's snap-through: the highest c0 with a checked
    shape is an upper fold (the branch from the flat membrane turns back there and no branch
    traced after it comes back higher), and the row's c0 lies above that fold.

    Such grid points are not solver failures in the ordinary sense: continuation from the flat
    membrane has no shape there at all (benchmarks/uncovered.py counts them). frame: dataset rows
    (combo_id, c0_per_nm, converged); folds: FOLD_SCHEMA rows (combo_id, kind, c0_per_nm).
    """
    converged = frame["converged"].astype(bool).to_numpy()
    top = frame["c0_per_nm"].where(converged).groupby(frame["combo_id"]).transform("max").to_numpy()
    upper = folds[folds["kind"] == "upper"].groupby("combo_id")["c0_per_nm"].max()
    snap = frame["combo_id"].map(upper).to_numpy(dtype=float)
    # the fold is the extreme of checked shapes, so no grid point on that branch lies above it
    # (1e-12 1/nm: c0 round-trips through the solver's dimensionless C0)
    topped = ~np.isnan(top) & ~np.isnan(snap) & (snap >= top - 1e-12)
    return topped & ~converged & (frame["c0_per_nm"].to_numpy() > snap)


def records_to_table(records: Sequence[dict[str, Any]], schema: pa.Schema = SHARD_SCHEMA) -> pa.Table:
    """Rows (dicts keyed by column) -> a table of exactly `schema`; a missing or extra key fails."""
    names = set(schema.names)
    for i, record in enumerate(records):
        if set(record) != names:
            missing, extra = sorted(names - set(record)), sorted(set(record) - names)
            raise ValueError(f"record {i} does not match the schema: missing {missing}, extra {extra}")
    return pa.Table.from_pylist(list(records), schema=schema)


def write_parquet_atomic(table: pa.Table, path: str | Path) -> None:
    """Write to a temporary file beside `path`, then rename: readers never see half a file,
    and a killed job leaves no output that looks complete."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        pq.write_table(table, tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def samples_table(samples: pd.DataFrame) -> pa.Table:
    return pa.Table.from_pandas(samples[SAMPLES_SCHEMA.names], schema=SAMPLES_SCHEMA, preserve_index=False)


def read_samples(path: str | Path) -> pd.DataFrame:
    return pq.read_table(path, schema=SAMPLES_SCHEMA).to_pandas()


def _check_schema(table: pa.Table, expected: pa.Schema, what: str) -> None:
    actual = table.schema.remove_metadata()
    if not actual.equals(expected.remove_metadata()):
        diff = [
            f"{f.name}: expected {f.type}, got "
            f"{actual.field(f.name).type if f.name in actual.names else 'no such column'}"
            for f in expected
            if f.name not in actual.names or actual.field(f.name).type != f.type
        ]
        extra = [n for n in actual.names if n not in expected.names]
        raise ValueError(f"{what}: schema differs from budmap.dataset: {diff}, extra columns {extra}")


def assign_splits(combo_ids: Iterable[int], fractions: dict[str, float], seed: int) -> dict[int, str]:
    """Split combinations train/validation/test by a seeded permutation.

    Counts follow the fractions by largest remainder; every split with a positive fraction gets
    at least one combination when there are enough (so a tiny smoke run still has a test set).
    """
    ids = np.sort(np.fromiter(combo_ids, dtype=np.int64))
    n = len(ids)
    share = np.array([fractions[s] for s in SPLITS]) * n
    counts = np.floor(share).astype(int)
    for i in np.argsort(-(share - counts), kind="stable")[: n - counts.sum()]:
        counts[i] += 1
    positive = [i for i, s in enumerate(SPLITS) if fractions[s] > 0]
    if n >= len(positive):
        for i in positive:
            while counts[i] == 0:
                donor = int(np.argmax(counts))
                counts[donor] -= 1
                counts[i] += 1
    order = np.random.default_rng(seed).permutation(ids)
    labels = np.repeat(np.array(SPLITS), counts)
    return dict(zip(order.tolist(), labels.tolist()))


def merge_shards(
    shard_paths: Sequence[str | Path],
    samples: pd.DataFrame,
    n_steps: int,
    split: dict[str, Any],
) -> pa.Table:
    """Concatenate a scene's shards, check them, sort by (combo_id, step, branch_id) and add the split.

    Checks: each shard has SHARD_SCHEMA and exactly the combinations the sample gave it, the
    merged row count is the sum of the shards', and every combination is present with each of
    its n_steps c0 points exactly once as a primary row.
    """
    tables = []
    for path in shard_paths:
        table = pq.read_table(path)
        _check_schema(table, SHARD_SCHEMA, str(path))
        tables.append((path, table))
    merged = pa.concat_tables([t for _, t in tables]) if tables else SHARD_SCHEMA.empty_table()
    expected_rows = sum(t.num_rows for _, t in tables)
    if merged.num_rows != expected_rows:
        raise ValueError(f"merged {merged.num_rows} rows, the shards hold {expected_rows}")

    for path, table in tables:
        shards = set(table.column("shard").unique().to_pylist())
        got = set(table.column("combo_id").unique().to_pylist())
        want = set(samples.loc[samples["shard"].isin(shards), "combo_id"].tolist())
        if len(shards) != 1 or got != want:
            raise ValueError(
                f"{path}: holds shard(s) {sorted(shards)} with combinations {sorted(got)[:10]}..., "
                f"the sample assigns {sorted(want)[:10]}..."
            )

    frame = merged.select(["combo_id", "step", "branch_id", "primary", *PHYSICAL_COLUMNS]).to_pandas()
    missing = sorted(set(samples["combo_id"]) - set(frame["combo_id"]))
    if missing:
        raise ValueError(f"combinations missing from the shards: {missing[:20]} ({len(missing)} in all)")
    if frame.duplicated(["combo_id", "step", "branch_id"]).any():
        dup = frame[frame.duplicated(["combo_id", "step", "branch_id"])].iloc[0]
        raise ValueError(f"two rows for combo_id {dup.combo_id}, step {dup.step}, branch_id {dup.branch_id}")
    per_combo = frame[frame["primary"]].groupby("combo_id")["step"].agg(["count", "nunique", "min", "max"])
    bad = per_combo[
        (per_combo["count"] != n_steps)
        | (per_combo["nunique"] != n_steps)
        | (per_combo["min"] != 0)
        | (per_combo["max"] != n_steps - 1)
    ]
    lacking = sorted(set(samples["combo_id"]) - set(per_combo.index))
    if len(bad) or lacking:
        raise ValueError(
            f"combinations without exactly one primary row for each step 0..{n_steps - 1}: "
            f"{sorted(bad.index.tolist() + lacking)[:20]}"
        )
    first = frame.drop_duplicates("combo_id").set_index("combo_id")[list(PHYSICAL_COLUMNS)]
    want = samples.set_index("combo_id").loc[first.index, list(PHYSICAL_COLUMNS)]
    if not np.array_equal(first.to_numpy(), want.to_numpy()):
        raise ValueError("some shard rows carry physical parameters that differ from the sample's")

    # Shard order and job order must not show in the result: -j1 and -j2 give equal datasets.
    merged = merged.sort_by([("combo_id", "ascending"), ("step", "ascending"), ("branch_id", "ascending")])
    keys = merged.select(["combo_id", "step", "converged"]).to_pandas()
    n_solutions = keys.groupby(["combo_id", "step"])["converged"].transform("sum").to_numpy(np.int32)
    merged = merged.append_column(SCHEMA.field("n_solutions"), pa.array(n_solutions, pa.int32()))
    splits = assign_splits(samples["combo_id"], split, split["seed"])
    column = pa.array([splits[c] for c in merged.column("combo_id").to_pylist()], pa.string())
    return merged.append_column(SCHEMA.field("split"), column).cast(SCHEMA)


def merge_fold_shards(shard_paths: Sequence[str | Path], samples: pd.DataFrame) -> pa.Table:
    """Concatenate a scene's fold tables (FOLD_SCHEMA), sorted by (combo_id, fold_index)."""
    return _merge_combination_tables(shard_paths, samples, FOLD_SCHEMA, "fold_index", "folds")


def merge_event_shards(shard_paths: Sequence[str | Path], samples: pd.DataFrame) -> pa.Table:
    """Concatenate a scene's event tables (EVENT_SCHEMA), sorted by (combo_id, event_index); every
    combination has its events (an `end` at least)."""
    table = _merge_combination_tables(shard_paths, samples, EVENT_SCHEMA, "event_index", "events")
    missing = sorted(set(samples["combo_id"]) - set(table.column("combo_id").unique().to_pylist()))
    if missing:
        raise ValueError(f"combinations without events: {missing[:20]} ({len(missing)} in all)")
    return table


def _merge_combination_tables(shard_paths, samples: pd.DataFrame, schema: pa.Schema, index: str, what: str) -> pa.Table:
    """Concatenate per-shard tables of per-combination rows, sorted by (combo_id, index); each must
    have the schema and hold only combinations of its own shard."""
    tables = []
    for path in shard_paths:
        table = pq.read_table(path)
        _check_schema(table, schema, str(path))
        shards = set(table.column("shard").unique().to_pylist())
        got = set(table.column("combo_id").unique().to_pylist())
        allowed = set(samples.loc[samples["shard"].isin(shards), "combo_id"].tolist())
        if len(shards) > 1:
            raise ValueError(f"{path}: {what} of several shards {sorted(shards)}")
        if not got <= allowed:
            raise ValueError(f"{path}: {what} of shard(s) {sorted(shards)} for combinations outside them: {sorted(got - allowed)[:10]}")
        tables.append(table)
    merged = pa.concat_tables(tables) if tables else schema.empty_table()
    return merged.sort_by([("combo_id", "ascending"), (index, "ascending")]).cast(schema)


def git_commit(repo_dir: str | Path) -> dict[str, Any]:
    """HEAD of the repository the workflow runs from, and whether its tree was dirty."""

    def git(*args: str) -> str | None:
        try:
            done = subprocess.run(["git", "-C", str(repo_dir), *args], capture_output=True, text=True, timeout=30)
        except (OSError, subprocess.TimeoutExpired):
            return None
        return done.stdout.strip() if done.returncode == 0 else None

    commit = git("rev-parse", "HEAD")
    status = git("status", "--porcelain") if commit else None
    return {"commit": commit, "dirty": None if status is None else bool(status)}


def package_versions() -> dict[str, str | None]:
    versions: dict[str, str | None] = {"python": platform.python_version()}
    for name in PROVENANCE_PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return versions


def arithmetic() -> dict[str, Any]:
    """The floating-point path this process computes on: the CPU, numpy's SIMD dispatch targets
    in use and each loaded BLAS with the kernels it chose. Two machines that differ here give
    shapes that differ in their last bits, and a trace at the edge of convergence may end
    resolved on one and unresolved on the other (docs/outcomes.md, "On another CPU")."""
    cpu = platform.processor() or None
    try:
        with open("/proc/cpuinfo") as info:
            cpu = next((line.split(":", 1)[1].strip() for line in info if line.startswith("model name")), cpu)
    except OSError:
        pass
    try:  # numpy's own record of its run-time dispatch (what np.show_runtime prints)
        from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
        simd = [target for target in __cpu_dispatch__ if __cpu_features__.get(target)]
    except ImportError:
        simd = None
    from threadpoolctl import threadpool_info

    blas = sorted({f"{lib['internal_api']} {lib.get('version')} {lib.get('architecture')}"
                   for lib in threadpool_info() if lib["user_api"] == "blas"})
    return {"machine": platform.machine(), "cpu": cpu, "numpy_simd": simd, "blas": blas}


def shard_arithmetic(shard_paths: Sequence[str | Path]) -> list[dict[str, Any]]:
    """The distinct floating-point paths a scene's shards were solved on (`arithmetic`, from each
    shard's metadata), each with its shard ids; a shard that did not record one counts as None."""
    shards: dict[str, list[int]] = {}
    for path in shard_paths:
        meta = pq.read_schema(path).metadata or {}
        recorded = json.loads(meta[METADATA_KEY]).get("arithmetic") if METADATA_KEY in meta else None
        ids = pq.read_table(path, columns=["shard"]).column("shard").unique().to_pylist()
        shards.setdefault(json.dumps(recorded, sort_keys=True), []).extend(ids)
    groups = [{"arithmetic": json.loads(key), "shards": sorted(ids)} for key, ids in shards.items()]
    return sorted(groups, key=lambda group: group["shards"])


def provenance(scene: dict[str, Any], preset: str, split: dict[str, Any], repo_dir: str | Path,
               arithmetic_paths: list[dict[str, Any]] | None = None) -> dict[str, Any]:
    """What produced a dataset: the resolved scene, the solver preset and its settings, the
    split, package versions, the git commit, and the floating-point paths its shards were solved
    on (`shard_arithmetic`)."""
    return {
        "scene": scene,
        "solver": {"preset": preset, "settings": asdict(get_preset(preset))},
        "split": split,
        "versions": package_versions(),
        "git": git_commit(repo_dir),
        "arithmetic": arithmetic_paths,
    }


def with_provenance(table: pa.Table, info: dict[str, Any]) -> pa.Table:
    meta = dict(table.schema.metadata or {})
    meta[METADATA_KEY] = json.dumps(info, sort_keys=True, default=str).encode()
    return table.replace_schema_metadata(meta)


def read_provenance(path: str | Path) -> dict[str, Any]:
    meta = pq.read_schema(path).metadata or {}
    return json.loads(meta[METADATA_KEY])


def read_dataset(path: str | Path) -> pd.DataFrame:
    """A merged dataset as a DataFrame (profiles as arrays)."""
    return pq.read_table(path, schema=SCHEMA).to_pandas()
