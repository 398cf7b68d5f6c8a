"""Trained models in safe formats, each with a JSON sidecar holding what prediction needs.

XGBoost models are saved as UBJSON (or JSON, by suffix); torch models as a state_dict loaded with
weights_only=True. The sidecar (<model stem>.meta.json) holds the kind, the feature names, the
scaler (= training ranges), the hyperparameters that rebuild the network, the target transform,
the preset and the fit report. Every save also writes the portable copy (<model stem>.npz) that
budmap.models.portable evaluates with numpy alone. Nothing is unpickled.

torch and XGBoost are imported by the functions that need them, not here: loading an XGBoost
model does not import torch (about 4 s here, in every evaluation job that reads one).

    clf = load_classifier("results/pressure/models/xgb.ubj")
    p = clf.predict_proba(frame)          # omega probability, frame in physical units
    clf.classes                           # outcome names (budmap.outcomes), in column order
    P = clf.predict_outcome_proba(frame)  # (n, len(classes)) outcome probabilities
    portable.outcome_probabilities(clf, frame)  # the same as a DataFrame; (1 - p, p) for a binary model
    reg = load_regressor("results/pressure/models/regressor_paper.pt")
    r_nm, z_nm = reg.predict_profiles(frame)   # (n, 50) each
    model = load_for_evaluation(path)     # what the workflow's maps, slices and sensitivity use
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from budmap.models import portable
from budmap.models.features import N_PROFILE_POINTS, FeatureScaler, TargetTransform
from budmap.models.portable import OutcomeClassifier

if TYPE_CHECKING:
    import torch
    import xgboost as xgb


def _linear_layers(net: torch.nn.Module) -> list[tuple[np.ndarray, np.ndarray]]:
    import torch

    return [(m.weight.detach().cpu().numpy(), m.bias.detach().cpu().numpy())
            for m in net.modules() if isinstance(m, torch.nn.Linear)]


class XGBoostClassifier(OutcomeClassifier):
    kind = "xgb"

    def __init__(self, name: str, scaler: FeatureScaler, model: xgb.XGBClassifier, meta: Mapping):
        super().__init__(name, scaler, meta)
        self.model = model

    def predict_outcome_scaled(self, x: np.ndarray) -> np.ndarray:
        proba = self.model.predict_proba(x).astype(float)
        return proba if proba.ndim == 2 else np.column_stack([1.0 - proba, proba])

    def save(self, path: str | Path) -> None:
        path = Path(path)
        if path.suffix not in (".ubj", ".json"):
            raise ValueError(f"XGBoost models are saved as .ubj or .json, got {path}")
        self.model.save_model(path)
        self._write_sidecar(path)
        portable.save_trees(portable.portable_path(path), json.loads(bytes(self.model.get_booster().save_raw("json"))))


class TorchClassifier(OutcomeClassifier):
    kind = "nn_classifier"

    def __init__(self, name: str, scaler: FeatureScaler, net: torch.nn.Module, meta: Mapping):
        super().__init__(name, scaler, meta)
        self.net = net

    def predict_outcome_scaled(self, x: np.ndarray) -> np.ndarray:
        from budmap.models.nets import predict

        return portable.probabilities(predict(self.net, x), self.multiclass)

    def save(self, path: str | Path) -> None:
        import torch

        path = Path(path)
        torch.save({k: v.cpu() for k, v in self.net.state_dict().items()}, path)
        self._write_sidecar(path)
        portable.save_mlp(portable.portable_path(path), _linear_layers(self.net))


class TorchRegressor(portable.ShapeRegressor):
    def __init__(self, name: str, scaler: FeatureScaler, net: torch.nn.Module, transform: TargetTransform, meta: Mapping):
        super().__init__(name, scaler, transform, meta)
        self.net = net

    def raw(self, x_scaled: np.ndarray) -> np.ndarray:
        from budmap.models.nets import predict

        return predict(self.net, x_scaled)

    def save(self, path: str | Path) -> None:
        import torch

        path = Path(path)
        torch.save({k: v.cpu() for k, v in self.net.state_dict().items()}, path)
        self._write_sidecar(path, {"target_transform": self.transform.to_json()})
        portable.save_mlp(portable.portable_path(path), _linear_layers(self.net))


def _net(meta: Mapping, n_out: int, path: str | Path) -> torch.nn.Module:
    import torch

    from budmap.models.nets import build_mlp

    settings = meta["settings"]
    net = build_mlp(len(meta["features"]), settings["layers"], n_out, settings.get("activation", "relu"))
    net.load_state_dict(torch.load(path, map_location="cpu", weights_only=True))
    return net.eval()


def load_classifier(path: str | Path) -> XGBoostClassifier | TorchClassifier:
    """An XGBoost (.ubj/.json) or torch (.pt) omega classifier with its sidecar."""
    meta = portable.read_sidecar(path, ("xgb", "nn_classifier"))
    scaler = FeatureScaler.from_json(meta["scaler"])
    if meta["kind"] == "xgb":
        import xgboost as xgb

        model = xgb.XGBClassifier()
        model.load_model(path)
        return XGBoostClassifier(meta["name"], scaler, model, portable.meta_rest(meta))
    n_out = len(meta["classes"]) if "classes" in meta else 1
    return TorchClassifier(meta["name"], scaler, _net(meta, n_out, path), portable.meta_rest(meta))


def load_regressor(path: str | Path) -> TorchRegressor:
    """A torch shape regressor (.pt) with its sidecar."""
    meta = portable.read_sidecar(path, ("regressor",))
    scaler = FeatureScaler.from_json(meta["scaler"])
    transform = TargetTransform.from_json(meta["target_transform"])
    return TorchRegressor(meta["name"], scaler, _net(meta, 2 * N_PROFILE_POINTS, path), transform, portable.meta_rest(meta))


def load_for_evaluation(path: str | Path):
    """A saved classifier or regressor as the workflow's evaluation jobs (maps, truth slices,
    sensitivity, error plots, adaptive picks) use it: a network as its portable numpy copy (the
    same forward pass to float32 rounding, tests/test_models.py), so that those jobs never import
    torch (3-4 s each here); an XGBoost model through XGBoost, which predicts the maps' and the
    sensitivity's hundreds of thousands of rows far faster than the numpy copy of its trees."""
    meta = portable.read_sidecar(path, ("xgb", "nn_classifier", "regressor"))
    return load_classifier(path) if meta["kind"] == "xgb" else portable.load_portable(path)
