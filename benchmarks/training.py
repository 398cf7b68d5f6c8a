"""Training presets side by side: wall time and scores per model, preset and torch thread count.

    OMP_NUM_THREADS=1 python benchmarks/training.py results/pressure/dataset.parquet
    python benchmarks/training.py DATASET --presets default paper --threads 1 2 --max-epochs 20

Features are those the workflow's rules pass for the dataset's scene in --config (training.features:
the groups it varies, or c0 and its varied parameters); --feature-kinds groups raw trains once with
each, side by side, and --features names them outright. --max-epochs caps every network's epochs (to time the paper preset's epochs
without its hour-long runs): capped rows say so, and their s/epoch is the figure to extrapolate.
Scores are on the test split; with --truth-slice (the scene's results/{scene}/truth_slice.parquet)
the classifiers are also scored on it as the workflow scores them (every physical outcome, and
hill/omega overall and in the band). --monitor sets the network classifier's early stopping
(none: the whole schedule, its last epoch; loss or auprc with --patience), for example:

    OMP_NUM_THREADS=1 python benchmarks/training.py results/pressure/dataset.parquet --presets default \
        --models nn_classifier --threads 1 --monitor loss none --truth-slice results/pressure/truth_slice.parquet

Output: a table on stdout, and --out CSV if given.
"""

from __future__ import annotations

import argparse
import copy
import sys
import time
from pathlib import Path

import pandas as pd
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "workflow" / "scripts"))

from budmap.config import ConfigError, validate_config  # noqa: E402
from budmap.dataset import read_dataset  # noqa: E402
from budmap.models.features import FEATURE_KINDS, scene_features  # noqa: E402
from budmap.models.portable import outcome_probabilities  # noqa: E402
from budmap.models.train import preset_settings, train_classifier, train_regressor  # noqa: E402
from budmap.truth import read_slice, slice_scores  # noqa: E402


def _features(config: dict, frame: pd.DataFrame, override: list[str] | None, kind: str) -> list[str]:
    if override:
        return override
    try:
        scenes = validate_config(config, base_dir=ROOT)
    except ConfigError as err:
        raise SystemExit(str(err)) from None
    names = frame["scene"].unique().tolist()
    if len(names) != 1 or names[0] not in scenes:
        raise SystemExit(f"dataset scene(s) {names} not among the config's scenes {sorted(scenes)}; pass --features")
    scene = scenes[names[0]]
    return list(scene_features(scene.vary, scene.fixed, kind))


def _capped(training: dict, preset: str, max_epochs: int | None) -> dict:
    training = copy.deepcopy(training)
    if max_epochs is not None:
        p = training["presets"][preset]
        for net in [p["nn_classifier"], *p["regressors"].values()]:
            net["max_epochs"] = min(net["max_epochs"], max_epochs)
    return training


def _monitored(training: dict, preset: str, monitor: str | None, patience: int) -> dict:
    training = copy.deepcopy(training)
    if monitor is not None:
        net = training["presets"][preset]["nn_classifier"]
        net["monitor"] = monitor
        if monitor != "none":
            net.setdefault("patience", patience)
    return training


def _slice_scores(model, frame: pd.DataFrame) -> dict:
    """The truth slice's agreement, as the workflow's truth_slice_agreement rule computes it."""
    s = slice_scores(frame, outcome_probabilities(model, frame), 0.5, 2)
    return {"slice_outcome": s["overall_outcome"], "slice_hill_omega": s["overall"], "slice_band": s["band"]}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("dataset", type=Path)
    parser.add_argument("--config", type=Path, default=ROOT / "config" / "config.yaml")
    parser.add_argument("--presets", nargs="+", default=["default", "paper"])
    parser.add_argument("--models", nargs="+", default=None, help="xgb nn_classifier regressor_<name> ... (default: all of each preset)")
    parser.add_argument("--threads", nargs="+", type=int, default=[1, 2])
    parser.add_argument("--max-epochs", type=int, default=None)
    parser.add_argument("--features", nargs="+", default=None, help="feature names (default: the scene's, by --feature-kinds)")
    parser.add_argument("--feature-kinds", nargs="+", default=None, choices=FEATURE_KINDS,
                        help="train once per kind (training.features: groups, raw; default: the config's)")
    parser.add_argument("--monitor", nargs="+", default=[None], choices=[None, "none", "loss", "auprc"],
                        help="the network classifier's early-stopping monitor(s) (default: the preset's)")
    parser.add_argument("--patience", type=int, default=60, help="with --monitor loss or auprc, if the preset has none")
    parser.add_argument("--truth-slice", type=Path, default=None)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args(argv)
    if not args.dataset.exists():
        raise SystemExit(f"no dataset at {args.dataset}")
    config = yaml.safe_load(args.config.read_text())
    frame = read_dataset(args.dataset)
    training = config["training"]
    kinds = args.feature_kinds or [training.get("features", "groups")]
    feature_sets = {kind: _features(config, frame, args.features, kind) for kind in kinds}
    truth = read_slice(args.truth_slice) if args.truth_slice else None
    for kind, features in feature_sets.items():
        print(f"features ({kind}): {features}")
    rows = []
    for preset in args.presets:
        settings = preset_settings(training, preset)
        models = args.models or ["xgb", "nn_classifier", *(f"regressor_{v}" for v in settings["regressors"])]
        runs = [(k, m, o, t) for k in kinds for m in models for o in (args.monitor if m == "nn_classifier" else [None])
                for t in args.threads]
        for kind, model, monitor, threads in runs:
            features = feature_sets[kind]
            cfg = _monitored(_capped(training, preset, args.max_epochs), preset, monitor, args.patience)
            started = time.perf_counter()
            if model.startswith("regressor_"):
                _, s = train_regressor(frame, features, model.removeprefix("regressor_"), cfg, threads, preset)
                test = s["test"]["all"]
                score = {"test_mae_nm": test["mae_nm"], "test_normalised_error": test["normalised_error"]}
                score |= {"test_normalised_omega": s["test"]["omega"]["normalised_error"]}
            else:
                fitted, s = train_classifier(frame, features, model, cfg, threads, preset)
                binary = (s["test"] or {}).get("binary_hill_omega") or {}
                per_class = (s["test"] or {}).get("per_class", {})
                score = {"test_auprc": binary.get("auprc"), "test_ap": binary.get("average_precision"),
                         "test_accuracy": (s["test"] or {}).get("accuracy"),
                         "test_min_recall": min((c["recall"] for c in per_class.values() if c["n"]), default=None)}
                for name, c in per_class.items():
                    if c["n"]:
                        score |= {f"auprc_{name}": c.get("auprc"), f"recall_{name}": c["recall"]}
                if truth is not None:
                    score |= _slice_scores(fitted, truth)
            fit = s["fit"]
            epochs = fit.get("epochs")
            rows.append(
                {
                    "features": kind,
                    "preset": preset,
                    "model": model,
                    "monitor": monitor or cfg["presets"][preset].get(model, {}).get("monitor"),
                    "threads": threads,
                    "seconds": round(time.perf_counter() - started, 2),
                    "epochs": epochs,
                    "capped": bool(args.max_epochs is not None and epochs == args.max_epochs),
                    "s_per_epoch": round(fit["seconds"] / epochs, 4) if epochs else None,
                    **score,
                }
            )
            print(pd.DataFrame(rows[-1:]).to_string(index=False, header=len(rows) == 1), flush=True)
    table = pd.DataFrame(rows)
    print()
    print(table.to_string(index=False))
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        table.to_csv(args.out, index=False)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
