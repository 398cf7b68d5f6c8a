"""`budmap predict`: omega probabilities and predicted profiles for one parameter point.

    budmap predict --models-dir results/pressure/models --c0-per-nm 0.03 --radius-nm 100 \
        --tension-pN-per-nm 0.01 --pressure-pN-per-nm2 1e-4 --out profile.csv

Prints each classifier's omega probability and writes each regressor's profile (columns model,
point, r_nm, z_nm) to --out. Flags are physical units; the models scale them.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

import pandas as pd

from budmap.models.features import OutsideTrainingRange
from budmap.models.io import load_classifier, load_regressor
from budmap.params import MembraneParams

FLAGS = {
    "radius_nm": ("--radius-nm", "patch radius (nm)"),
    "tension_pN_per_nm": ("--tension-pN-per-nm", "membrane tension at the clamped edge (pN/nm)"),
    "pressure_pN_per_nm2": ("--pressure-pN-per-nm2", "outward pressure on the patch (pN/nm^2)"),
    "rigidity_ratio": ("--rigidity-ratio", "patch over membrane bending rigidity (-)"),
    "c0_per_nm": ("--c0-per-nm", "preferred curvature of the patch (1/nm)"),
}
CLASSIFIER_FILES = ("xgb.ubj", "xgb.json", "nn_classifier.pt")


def add_predict_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register `budmap predict` on the CLI's subparsers."""
    parser = subparsers.add_parser("predict", help="omega probability and profile from trained models")
    for column, (flag, text) in FLAGS.items():
        parser.add_argument(flag, dest=column, type=float, default=None, help=text)
    parser.add_argument("--models-dir", type=Path, required=True, help="results/{scene}/models")
    parser.add_argument("--out", type=Path, default=None, help="CSV for the predicted profile(s)")
    parser.set_defaults(handler=run_predict)
    return parser


def _point(args: argparse.Namespace) -> pd.DataFrame:
    given = {c: getattr(args, c) for c in FLAGS if getattr(args, c) is not None}
    if "radius_nm" not in given or "tension_pN_per_nm" not in given:
        raise ValueError("--radius-nm and --tension-pN-per-nm are required")
    try:
        MembraneParams(**given)  # the library's checks (finite, positive), which name the column
    except ValueError as err:
        flag = next((f for c, (f, _) in FLAGS.items() if str(err).startswith(c)), None)
        raise ValueError(f"{flag}: {err}" if flag else str(err)) from None
    return pd.DataFrame([given])


def _require(frame: pd.DataFrame, features: list[str], path: Path) -> None:
    missing = [FLAGS[f][0] if f in FLAGS else f for f in features if f not in frame.columns]
    if missing:
        raise ValueError(f"the model {path} needs {missing}")


def run_predict(args: argparse.Namespace) -> int:
    frame = _point(args)
    models_dir: Path = args.models_dir
    if not models_dir.is_dir():
        raise ValueError(f"--models-dir {models_dir} is not a directory")
    classifiers = [models_dir / n for n in CLASSIFIER_FILES if (models_dir / n).exists()]
    regressors = sorted(p for p in models_dir.glob("regressor_*.pt"))
    if not classifiers and not regressors:
        raise ValueError(f"--models-dir {models_dir} holds no models ({', '.join(CLASSIFIER_FILES)}, regressor_*.pt)")
    models = [(p, load_classifier(p)) for p in classifiers] + [(p, load_regressor(p)) for p in regressors]
    for path, model in models:
        _require(frame, model.features, path)
    profiles = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", OutsideTrainingRange)
        for path, model in models:
            if hasattr(model, "predict_proba"):
                print(f"{model.name}: omega probability {model.predict_proba(frame)[0]:.4f}")
            else:
                r, z = model.predict_profiles(frame)
                profiles.append(pd.DataFrame({"model": model.name, "point": range(r.shape[1]), "r_nm": r[0], "z_nm": z[0]}))
    for w in {str(w.message) for w in caught if issubclass(w.category, OutsideTrainingRange)}:
        print(f"warning: {w}", file=sys.stderr)
    if profiles:
        table = pd.concat(profiles, ignore_index=True)
        if args.out is not None:
            args.out.parent.mkdir(parents=True, exist_ok=True)
            table.to_csv(args.out, index=False)
            print(f"profile(s) of {', '.join(table['model'].unique())} written to {args.out}")
        else:
            print(table.to_string(index=False))
    return 0
