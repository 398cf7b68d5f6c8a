"""Models for benchmarks/inverse.py while a default run is still solving: a scene's dataset from the
shards it has finished (and, where it has too few, the first combinations of its sample solved
here with the workflow's solver settings), split exactly as the finished run will split it
(budmap.dataset.assign_splits over the whole sample), and the scaled shape regressor trained on its
train split with the config's training preset.

    OMP_NUM_THREADS=1 PYTHONPATH=workflow/scripts python benchmarks/inverse_models.py \
        --run /work/defaultrun/results --out benchmarks/out/inverse_models --min-combos 60

Writes {out}/{scene}/dataset.parquet and {out}/{scene}/models/regressor_scaled.pt (+ sidecar, which
names the scene). Once the default run has finished, point benchmarks/inverse.py at its results
instead: its models were trained on every combination.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import pandas as pd

from budmap.config import load_config, validate_config
from budmap.continuation import sweep_branches
from budmap.dataset import PHYSICAL_COLUMNS, assign_splits, read_samples
from budmap.models.train import train_regressor
from budmap.params import MembraneParams

COLUMNS = ["combo_id", "step", "branch_id", "primary", "converged", "label", "omega", "c0_per_nm", "height_nm", "r_nm", "z_nm",
           *PHYSICAL_COLUMNS]


def scene_frame(run: Path, scene, config: dict, min_combos: int) -> tuple[pd.DataFrame, str]:
    samples = read_samples(run / scene.name / "samples.parquet")
    shards = sorted(p for p in (run / scene.name / "shards").glob("*.parquet") if not p.name.endswith(".folds.parquet"))
    parts = [pd.read_parquet(p)[COLUMNS] for p in shards]
    frame = pd.concat(parts, ignore_index=True) if parts else pd.DataFrame(columns=COLUMNS)
    how = f"{frame['combo_id'].nunique()} combinations from {len(shards)} finished shards of {run / scene.name}"
    if frame["combo_id"].nunique() < min_combos:
        solver = config["solver"]
        grid = scene.c0_per_nm.grid()
        todo = samples[~samples["combo_id"].isin(frame["combo_id"])].head(min_combos - frame["combo_id"].nunique())
        rows = []
        for combo in todo.itertuples(index=False):
            params = MembraneParams(**{n: getattr(combo, n) for n in PHYSICAL_COLUMNS})
            records = sweep_branches(params, grid, solver["preset"], solver["follow_folds"], solver["label_policy"],
                                     solver["fold_work_budget"])[0]
            rows += [{**r, "combo_id": int(combo.combo_id)} for r in records]
        frame = pd.concat([frame, pd.DataFrame(rows)[COLUMNS]], ignore_index=True)
        how += f" and {len(todo)} solved here (the first of its sample, the workflow's solver settings)"
    splits = assign_splits(samples["combo_id"], config["split"], config["split"]["seed"])
    frame["split"] = frame["combo_id"].map(splits)
    return frame, how


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--run", type=Path, required=True, help="a default run's results dir (samples and shards)")
    ap.add_argument("--config", type=Path, default=Path("config/config.yaml"))
    ap.add_argument("--out", type=Path, default=Path("benchmarks/out/inverse_models"))
    ap.add_argument("--min-combos", type=int, default=60, help="solve combinations here up to this many per scene")
    ap.add_argument("--scenes", nargs="*", default=None)
    args = ap.parse_args(argv)
    config = load_config(args.config)
    scenes = validate_config(config)
    training = dict(config["training"])
    training["presets"] = {training["preset"]: training["presets"][training["preset"]]}
    for name in args.scenes or sorted(scenes):
        scene = scenes[name]
        t0 = time.perf_counter()
        frame, how = scene_frame(args.run, scene, config, args.min_combos)
        out = args.out / name
        (out / "models").mkdir(parents=True, exist_ok=True)
        frame.to_parquet(out / "dataset.parquet", index=False)
        model, scores = train_regressor(frame, list(scene.features), "scaled", training, threads=1)
        model.meta["scene"] = scene.as_dict()
        model.meta["trained_on"] = how
        model.save(out / "models" / "regressor_scaled.pt")
        summary = {"scene": name, "trained_on": how, "seconds": time.perf_counter() - t0,
                   "test_mae_nm": scores["test"]["all"]["mae_nm"] if scores.get("test") else None}
        (out / "models" / "summary.json").write_text(json.dumps(summary, indent=2, default=str) + "\n")
        print(json.dumps(summary, default=str))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
