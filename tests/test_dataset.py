"""The dataset schema, atomic writes, the merge's checks and the split by combination."""

from __future__ import annotations

import json
import math
import platform

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from workflow_helpers import ROOT, comparable

from budmap import dataset
from budmap.dataset import (
    FOLD_SCHEMA,
    PHYSICAL_COLUMNS,
    PROFILE_POINTS,
    SCHEMA,
    SHARD_SCHEMA,
    above_snap_through,
    assign_splits,
    merge_fold_shards,
    merge_shards,
    records_to_table,
    shard_arithmetic,
    with_provenance,
    write_parquet_atomic,
)
from budmap.sampling import shard_of

SPLIT = {"train": 0.8, "validation": 0.1, "test": 0.1, "seed": 23}
N_STEPS = 4


def _samples(n: int, combos_per_shard: int) -> pd.DataFrame:
    frame = pd.DataFrame({"combo_id": np.arange(n), "paper_index": pd.array([None] * n, dtype="Int64")})
    frame["shard"] = shard_of(n, combos_per_shard)
    for i, name in enumerate(PHYSICAL_COLUMNS):
        frame[name] = 1.0 + i + 0.01 * np.arange(n)
    return frame


def _row(combo: pd.Series, step: int, branch_id: int = 0) -> dict:
    converged = step < 3
    row = {name: float(combo[name]) for name in PHYSICAL_COLUMNS}
    row.update(
        scene="s", combo_id=int(combo.combo_id), paper_index=None, shard=int(combo.shard), step=step,
        branch_id=branch_id, primary=branch_id == 0, bvp_converged=converged, c0_per_nm=0.01 * step,
        status="converged" if converged else "max_nodes", message="", converged=converged,
        label=("omega" if step == 2 else "hill") if converged else None,
        omega=(step == 2) if converged else None,
        outcome=("omega" if step == 2 else "hill") if converged else "unresolved", max_psi_deg=30.0 * step, neck_radius_nm=math.nan,
        height_nm=float(step), energy_pN_nm=1.0, r_nm=list(np.linspace(0, 3, PROFILE_POINTS)),
        z_nm=list(np.zeros(PROFILE_POINTS)), n_nodes=100, residual=1e-4, seconds=0.1,
    )
    return row


def _write_shards(tmp_path, samples: pd.DataFrame, extra_branch: bool = False) -> list:
    paths = []
    for shard, combos in samples.groupby("shard"):
        rows = [_row(c, step) for _, c in combos.iterrows() for step in range(N_STEPS)]
        if extra_branch:
            rows.append(_row(combos.iloc[0], 1, branch_id=1))
        path = tmp_path / f"{shard}.parquet"
        write_parquet_atomic(records_to_table(rows), path)
        paths.append(path)
    return paths


def test_shard_schema_is_schema_without_merge_columns():
    assert SHARD_SCHEMA.names == [n for n in SCHEMA.names if n not in ("n_solutions", "split")]
    assert SCHEMA.field("r_nm").type.list_size == PROFILE_POINTS


def test_schema_matches_the_solver_records():
    from budmap.records import RECORD_COLUMNS

    assert set(SHARD_SCHEMA.names) - set(RECORD_COLUMNS) == set(dataset.RUN_KEYS) == {"scene", "combo_id", "paper_index", "shard"}
    assert set(RECORD_COLUMNS) <= set(SHARD_SCHEMA.names)


def test_records_must_match_the_schema():
    row = _row(_samples(1, 1).iloc[0], 0)
    del row["energy_pN_nm"]
    with pytest.raises(ValueError, match="energy_pN_nm"):
        records_to_table([row])


def test_merge_sorts_checks_and_splits(tmp_path):
    samples = _samples(10, 3)
    paths = _write_shards(tmp_path, samples, extra_branch=True)
    merged = merge_shards(paths, samples, N_STEPS, SPLIT)
    assert merged.schema.equals(SCHEMA)
    assert merged.num_rows == 10 * N_STEPS + len(paths)
    again = merge_shards(paths[::-1], samples, N_STEPS, SPLIT)  # job order must not matter
    pd.testing.assert_frame_equal(comparable(merged.to_pandas()), comparable(again.to_pandas()))
    frame = merged.to_pandas()
    assert frame[["combo_id", "step", "branch_id"]].equals(
        frame[["combo_id", "step", "branch_id"]].sort_values(["combo_id", "step", "branch_id"]).reset_index(drop=True)
    )
    assert (frame.groupby("combo_id")["split"].nunique() == 1).all()
    # the extra branch-1 row (step 1, converged) makes step 1 of the first combination of each
    # shard a grid point with two solutions; every other converged grid point has one
    first = set(samples.groupby("shard")["combo_id"].min())
    two = frame["combo_id"].isin(first) & (frame["step"] == 1)
    assert (frame.loc[two, "n_solutions"] == 2).all()
    assert (frame.loc[~two, "n_solutions"] == frame.loc[~two, "converged"].astype(int)).all()


def _fold(combo: pd.Series, index: int) -> dict:
    row = {name: float(combo[name]) for name in PHYSICAL_COLUMNS}
    row.update(scene="s", combo_id=int(combo.combo_id), paper_index=None, shard=int(combo.shard), fold_index=index,
               kind="upper", c0_per_nm=0.02, height_nm=100.0, label_before="hill", label_after="omega",
               branch_before=index, branch_after=index + 1, c0_before_per_nm=0.019, c0_after_per_nm=0.0195)
    return row


def test_merge_fold_shards_sorts_and_checks_the_shard(tmp_path):
    samples = _samples(4, 2)
    for shard, combos in samples.groupby("shard"):
        rows = [_fold(c, i) for _, c in combos.iloc[::-1].iterrows() for i in (1, 0)]
        write_parquet_atomic(records_to_table(rows, FOLD_SCHEMA), tmp_path / f"{shard}.folds.parquet")
    paths = [tmp_path / "1.folds.parquet", tmp_path / "0.folds.parquet"]
    folds = merge_fold_shards(paths, samples).to_pandas()
    assert folds[["combo_id", "fold_index"]].values.tolist() == [[c, i] for c in range(4) for i in (0, 1)]
    # a shard's file holding another shard's combination is refused, naming it
    wrong = [_fold(samples.iloc[3], 0) | {"shard": 0}]
    write_parquet_atomic(records_to_table(wrong, FOLD_SCHEMA), tmp_path / "0.folds.parquet")
    with pytest.raises(ValueError, match=r"outside them: \[3\]"):
        merge_fold_shards(paths, samples)


def test_primary_mask_policies():
    """Grid point 0: a hill on branch 0 (energy 5) and an omega on branch 2 (energy 3); 1: a failed
    branch-0 row and a checked branch-1 row; 2: nothing converged; 3: branch 0 (energy 5), the
    saddle of branch 1 (energy 2, as it can look when the energy leaves out the pressure's work)
    and branch 2 (energy 4): the lowest stable shape is branch 2's."""
    frame = pd.DataFrame({
        "combo_id": [0] * 9,
        "step": [0, 0, 1, 1, 2, 2, 3, 3, 3],
        "branch_id": [0, 2, 0, 1, 0, 1, 0, 1, 2],
        "converged": [True, True, False, True, False, False, True, True, True],
        "energy_pN_nm": [5.0, 3.0, np.nan, 4.0, np.nan, np.nan, 5.0, 2.0, 4.0],
    })
    assert dataset.primary_mask(frame, "first").tolist() == [True, False, False, True, True, False, True, False, False]
    assert dataset.primary_mask(frame, "lowest_energy").tolist() == [False, True, False, True, True, False, False, False, True]
    with pytest.raises(ValueError, match="cheapest"):
        dataset.primary_mask(frame, "cheapest")


def test_above_snap_through_marks_only_failures_above_a_topping_fold():
    """Combination 0: shapes up to c0 = 0.03 (a gap at 0.01), its upper fold at 0.0305 is the top,
    so the failures at 0.04 and 0.05 lie above the snap-through and the gap does not. Combination
    1: same failures, but its omega branch (after the fold at 0.02) rises to 0.03: no grid point is
    above its snap-through. Combination 2: no fold, nothing marked. Combination 3: the fold at 0.03
    sits on the last shape (0.03 up to round-off): topped, and 0.04 above it is marked."""
    c0 = [0.0, 0.01, 0.02, 0.03, 0.04, 0.05]
    ok = [True, False, True, True, False, False]
    frame = pd.DataFrame({"combo_id": np.repeat([0, 1, 2, 3], len(c0)), "c0_per_nm": c0 * 4, "converged": ok * 4})
    folds = pd.DataFrame({"combo_id": [0, 0, 1, 1, 3], "kind": ["upper", "lower", "upper", "lower", "upper"],
                          "c0_per_nm": [0.0305, 0.015, 0.02, 0.012, 0.03 * (1 - 1e-15)]})
    marked = above_snap_through(frame, folds)
    assert frame.loc[marked, ["combo_id", "c0_per_nm"]].values.tolist() == [
        [0, 0.04], [0, 0.05], [3, 0.04], [3, 0.05]]
    assert not above_snap_through(frame, folds.iloc[:0]).any()


def test_merge_finds_a_missing_combination(tmp_path):
    samples = _samples(6, 3)
    paths = _write_shards(tmp_path, samples)
    with pytest.raises(ValueError, match="missing"):
        merge_shards(paths[:1], samples, N_STEPS, SPLIT)


def test_merge_finds_a_missing_step(tmp_path):
    samples = _samples(2, 2)
    rows = [_row(c, step) for _, c in samples.iterrows() for step in range(N_STEPS) if (c.combo_id, step) != (1, 2)]
    write_parquet_atomic(records_to_table(rows), tmp_path / "0.parquet")
    with pytest.raises(ValueError, match=r"step 0\.\.3: \[1\]"):
        merge_shards([tmp_path / "0.parquet"], samples, N_STEPS, SPLIT)


def test_merge_finds_a_combination_in_the_wrong_shard(tmp_path):
    samples = _samples(4, 2)
    paths = _write_shards(tmp_path, samples)
    moved = samples.assign(shard=[0, 1, 1, 1])
    with pytest.raises(ValueError, match="the sample assigns"):
        merge_shards(paths, moved, N_STEPS, SPLIT)


def test_merge_checks_the_schema(tmp_path):
    samples = _samples(2, 2)
    paths = _write_shards(tmp_path, samples)
    table = pq.read_table(paths[0])
    pq.write_table(table.drop_columns(["residual"]), paths[0])
    with pytest.raises(ValueError, match="residual"):
        merge_shards(paths, samples, N_STEPS, SPLIT)


def test_atomic_write_leaves_nothing_on_failure(tmp_path, monkeypatch):
    table = records_to_table([_row(_samples(1, 1).iloc[0], 0)])

    def half_then_fail(table, where):
        open(where, "wb").write(b"PAR1 half a file")
        raise OSError("disk full")

    monkeypatch.setattr(dataset.pq, "write_table", half_then_fail)
    with pytest.raises(OSError):
        write_parquet_atomic(table, tmp_path / "0.parquet")
    assert list(tmp_path.iterdir()) == []


def test_split_is_by_combination_seeded_and_follows_fractions():
    ids = range(445)
    first, again = assign_splits(ids, SPLIT, 23), assign_splits(ids, SPLIT, 23)
    assert first == again and set(first) == set(ids)
    counts = pd.Series(first).value_counts()
    assert counts["train"] == 356 and {counts["validation"], counts["test"]} == {44, 45}
    assert assign_splits(ids, SPLIT, 24) != first
    assert sorted(pd.Series(assign_splits(range(3), SPLIT, 23)).value_counts()) == [1, 1, 1]
    no_test = assign_splits(range(10), {"train": 0.9, "validation": 0.1, "test": 0.0}, 1)
    assert "test" not in no_test.values()


def test_arithmetic_names_this_machines_floating_point_path():
    """The CPU architecture, numpy's SIMD dispatch targets in use (a subset of those numpy was
    built for) and the BLAS numpy links (OpenBLAS in these wheels, with its kernel), as JSON."""
    from numpy._core._multiarray_umath import __cpu_dispatch__

    info = dataset.arithmetic()
    assert info["machine"] == platform.machine()
    assert set(info["numpy_simd"]) <= set(__cpu_dispatch__)
    assert any(blas.startswith("openblas ") for blas in info["blas"])
    assert json.loads(json.dumps(info)) == info


def test_merge_groups_the_shards_by_floating_point_path(tmp_path):
    """Shards solved on two paths, and one that recorded none, give three groups with their
    shard ids; shards on one path give one group."""
    samples = _samples(12, 3)  # shards 0-3
    paths = _write_shards(tmp_path, samples)
    a, b = {"machine": "x86_64", "numpy_simd": ["X86_V3"]}, {"machine": "x86_64", "numpy_simd": []}
    for path, recorded in zip(paths, [a, b, a, None]):
        if recorded is not None:
            write_parquet_atomic(with_provenance(pq.read_table(path), {"arithmetic": recorded}), path)
    assert shard_arithmetic(paths) == [
        {"arithmetic": a, "shards": [0, 2]}, {"arithmetic": b, "shards": [1]}, {"arithmetic": None, "shards": [3]},
    ]
    assert shard_arithmetic([paths[0], paths[2]]) == [{"arithmetic": a, "shards": [0, 2]}]
    merge_shards(paths, samples, N_STEPS, SPLIT)  # the metadata does not trouble the merge


def test_provenance_holds_the_preset_settings_and_versions():
    info = dataset.provenance({"name": "s"}, "fast", SPLIT, ROOT)
    assert info["solver"]["preset"] == "fast" and info["solver"]["settings"]["name"] == "fast"
    assert info["versions"]["pyarrow"] and set(info["git"]) == {"commit", "dirty"}
