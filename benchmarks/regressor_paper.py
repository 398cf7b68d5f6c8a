"""Why the default preset's `regressor_paper` collapses to a near-constant shape, and the fix.

    OMP_NUM_THREADS=1 PYTHONPATH=workflow/scripts python benchmarks/regressor_paper.py \
        --shards 'results/pressure/shards/*.parquet' [--max-epochs 400] [--out benchmarks/out/regressor_paper.csv]
    # or solve the first N of a scene's paper combinations here (default preset, fold passing):
    OMP_NUM_THREADS=1 PYTHONPATH=workflow/scripts python benchmarks/regressor_paper.py --scene rigidity --solve 80

Trains the paper's architecture (config.yaml training.presets.default.regressors.paper) on the
shards given (merged as budmap.dataset.merge_shards splits them: by combination, the config's
split) twice, changing one setting: the target, `nm` (raw coordinates, the setting the issue saw
collapse) and `radius_standardised` (r and z over the radius, z-scored per coordinate, as
regressors.scaled does). Prints, for the test split: the paper's normalised error (mean and
median), MAE (nm), the kNN reference's normalised error, and how much the predicted pole height
varies against the true one (std over the test rows, nm): a collapsed model predicts nearly the
same height everywhere.
"""

from __future__ import annotations

import argparse
import copy
import glob
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import yaml

from budmap.config import validate_config
from budmap.continuation import sweep
from budmap.dataset import PHYSICAL_COLUMNS, assign_splits
from budmap.params import MembraneParams
from budmap.sampling import sample
from budmap.models.features import converged_rows
from budmap.models.train import train_regressor

ROOT = Path(__file__).resolve().parents[1]


def solve(scene, config, n: int) -> pd.DataFrame:
    """n of the scene's combinations (a seeded draw) swept as the workflow's solve rule does."""
    samples = sample(scene, 20)
    samples = samples.sample(n=min(n, len(samples)), random_state=0)
    rows = []
    for k, (_, combo) in enumerate(samples.iterrows()):
        physical = {c: float(combo[c]) for c in PHYSICAL_COLUMNS}
        for rec in sweep(MembraneParams(**physical), scene.c0_per_nm.grid(), config["solver"]["preset"]):
            rows.append(rec | {"combo_id": int(combo["combo_id"])})
        print(f"solved {k + 1}/{len(samples)}", flush=True)
    return pd.DataFrame(rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--shards", default=None, help="glob of shard Parquet files (one scene)")
    parser.add_argument("--scene", default="pressure", help="the config scene (features; with --solve, its combinations)")
    parser.add_argument("--solve", type=int, default=0, help="solve the scene's first N paper combinations instead of --shards")
    parser.add_argument("--max-epochs", type=int, default=None, help="override max_epochs (default: the config's)")
    parser.add_argument("--targets", default="nm,radius_standardised")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    config = yaml.safe_load((ROOT / "config" / "config.yaml").read_text())
    scene = validate_config(config, base_dir=ROOT)[args.scene]
    if args.solve:
        frame, paths = solve(scene, config, args.solve), [f"{args.solve} solved combinations"]
        frame = frame.drop(columns=[c for c in ("split",) if c in frame.columns])
    else:
        paths = sorted(p for p in glob.glob(args.shards) if not p.endswith(".folds.parquet"))
        frame = pa.concat_tables([pq.read_table(p) for p in paths]).to_pandas()
    splits = assign_splits(sorted(frame["combo_id"].unique()), config["split"], config["split"]["seed"])
    frame["split"] = frame["combo_id"].map(splits)
    features = list(scene.features)
    training = copy.deepcopy(config["training"])
    rows = []
    for target in args.targets.split(","):
        settings = training["presets"]["default"]["regressors"]["paper"]
        settings["target"] = target
        if args.max_epochs:
            settings["max_epochs"] = args.max_epochs
        model, scores = train_regressor(frame, features, "paper", training, threads=1)
        test = converged_rows(frame, features, need_profiles=True)
        test = test[test["split"] == "test"]
        _, z = model.predict_profiles(test)
        pole_true = np.stack(test["z_nm"].to_numpy())[:, 0]
        t, knn = scores["test"]["all"], scores["reference"]["knn_5"]["test"]["all"]
        rows.append({
            "target": target, "shards": len(paths), "train_rows": scores["rows"]["train"], "test_rows": scores["rows"]["test"],
            "epochs": scores["fit"]["epochs"], "train_seconds": round(scores["train_seconds"], 1),
            "normalised_error": t["normalised_error"], "normalised_error_median": t["normalised_error_median"],
            "mae_nm": t["mae_nm"], "knn_normalised_error": knn["normalised_error"],
            "pole_height_std_true_nm": float(pole_true.std()), "pole_height_std_pred_nm": float(z[:, 0].std()),
        })
        print(pd.DataFrame(rows[-1:]).to_string(index=False), flush=True)
    table = pd.DataFrame(rows)
    print(table.to_string(index=False))
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        table.to_csv(args.out, index=False)


if __name__ == "__main__":
    main()
