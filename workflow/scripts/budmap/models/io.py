"""Trained models in safe formats, each with a JSON sidecar holding what prediction needs.

XGBoost models are saved as UBJSON (or JSON, by suffix); torch models as a state_dict loaded with
weights_only=True. The sidecar (<model stem>.meta.json) holds the kind, the feature names, the
scaler (= training ranges), the hyperparameters that rebuild the network, the target transform,
the preset and the fit report. Nothing is unpickled.

    clf = load_classifier("results/pressure/models/xgb.ubj")
    p = clf.predict_proba(frame)          # omega probability, frame in physical units
    clf.classes                           # outcome names (budmap.outcomes), in column order
    P = clf.predict_outcome_proba(frame)  # (n, len(classes)) outcome probabilities
    outcome_probabilities(clf, frame)     # the same as a DataFrame; (1 - p, p) for a binary model
    reg = load_regressor("results/pressure/models/regressor_paper.pt")
    r_nm, z_nm = reg.predict_profiles(frame)   # (n, 50) each
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pandas as pd
import torch
import xgboost as xgb

from budmap.models.features import N_PROFILE_POINTS, FeatureScaler
from budmap.models.nets import TargetTransform, build_mlp, predict
from budmap.outcomes import SHAPE_OUTCOMES

SIDECAR_SUFFIX = ".meta.json"
FORMAT_VERSION = 1


def sidecar_path(model_path: str | Path) -> Path:
    path = Path(model_path)
    return path.with_name(path.stem + SIDECAR_SUFFIX)


class _ScaledModel:
    """Shared by every loaded model: named physical features scaled with the stored train ranges."""

    kind = ""

    def __init__(self, name: str, scaler: FeatureScaler, meta: Mapping):
        self.name = name
        self.scaler = scaler
        self.meta = dict(meta)

    @property
    def features(self) -> list[str]:
        return list(self.scaler.features)

    @property
    def training_ranges(self) -> dict[str, tuple[float, float]]:
        return {f: (lo, hi) for f, lo, hi in zip(self.scaler.features, self.scaler.minimum, self.scaler.maximum)}

    def _sidecar(self) -> dict:
        return {
            "format_version": FORMAT_VERSION,
            "kind": self.kind,
            "name": self.name,
            "features": self.features,
            "scaler": self.scaler.to_json(),
            "training_ranges": {f: list(v) for f, v in self.training_ranges.items()},
            **self.meta,
        }

    def _write_sidecar(self, path: Path, extra: Mapping | None = None) -> None:
        sidecar_path(path).write_text(json.dumps(self._sidecar() | dict(extra or {}), indent=2) + "\n")


BINARY_CLASSES = ("hill", "omega")
"""The classes of a model trained before outcomes existed (sidecar without `classes`)."""


class _OutcomeClassifier(_ScaledModel):
    """Outcome probabilities over `classes` (meta["classes"]); P(omega) for the binary interface."""

    @property
    def classes(self) -> tuple[str, ...]:
        return tuple(self.meta.get("classes", BINARY_CLASSES))

    @property
    def multiclass(self) -> bool:
        return "classes" in self.meta

    def predict_outcome_scaled(self, x: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def predict_scaled(self, x: np.ndarray) -> np.ndarray:
        """P(omega) of each scaled row (0 where the model never saw an omega)."""
        if "omega" not in self.classes:
            return np.zeros(len(x))
        return self.predict_outcome_scaled(x)[:, self.classes.index("omega")]

    def predict_outcome_proba(self, frame: pd.DataFrame) -> np.ndarray:
        """(n, len(classes)) outcome probabilities of each row (physical-unit columns)."""
        return self.predict_outcome_scaled(self.scaler.transform(frame))

    def predict_proba(self, frame: pd.DataFrame) -> np.ndarray:
        """Omega probability of each row (physical-unit columns; warns outside the training ranges)."""
        return self.predict_scaled(self.scaler.transform(frame))


class XGBoostClassifier(_OutcomeClassifier):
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


class TorchClassifier(_OutcomeClassifier):
    kind = "nn_classifier"

    def __init__(self, name: str, scaler: FeatureScaler, net: torch.nn.Module, meta: Mapping):
        super().__init__(name, scaler, meta)
        self.net = net

    def predict_outcome_scaled(self, x: np.ndarray) -> np.ndarray:
        logits = torch.as_tensor(predict(self.net, x))
        if not self.multiclass:  # one logit: the binary omega classifier
            p = torch.sigmoid(logits[:, 0]).numpy().astype(float)
            return np.column_stack([1.0 - p, p])
        return torch.softmax(logits, dim=1).numpy().astype(float)

    def save(self, path: str | Path) -> None:
        path = Path(path)
        torch.save({k: v.cpu() for k, v in self.net.state_dict().items()}, path)
        self._write_sidecar(path)


class TorchRegressor(_ScaledModel):
    kind = "regressor"

    def __init__(self, name: str, scaler: FeatureScaler, net: torch.nn.Module, transform: TargetTransform, meta: Mapping):
        super().__init__(name, scaler, meta)
        self.net = net
        self.transform = transform

    def _radius(self, frame: pd.DataFrame) -> np.ndarray:
        if self.transform.target == "nm":
            return np.ones(len(frame))
        if "radius_nm" not in frame.columns:
            raise ValueError("this regressor scales shapes by radius_nm; the frame lacks that column")
        return frame["radius_nm"].to_numpy(dtype=float)

    def predict_flat(self, x_scaled: np.ndarray, radius_nm: np.ndarray) -> np.ndarray:
        """(n, 100) coordinates in nm: 50 r then 50 z."""
        out = self.transform.inverse(predict(self.net, x_scaled), radius_nm)
        if self.meta.get("settings", {}).get("clamp_r_nonnegative", False):
            out[:, :N_PROFILE_POINTS] = np.maximum(out[:, :N_PROFILE_POINTS], 0.0)
        return out

    def predict_profiles(self, frame: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
        """(r_nm, z_nm), each (n, 50), for rows of physical-unit columns."""
        out = self.predict_flat(self.scaler.transform(frame), self._radius(frame))
        return out[:, :N_PROFILE_POINTS], out[:, N_PROFILE_POINTS:]

    def save(self, path: str | Path) -> None:
        path = Path(path)
        torch.save({k: v.cpu() for k, v in self.net.state_dict().items()}, path)
        self._write_sidecar(path, {"target_transform": self.transform.to_json()})


def _read_sidecar(path: str | Path, kinds: tuple[str, ...]) -> dict:
    side = sidecar_path(path)
    if not Path(path).exists():
        raise FileNotFoundError(f"no model at {path}")
    if not side.exists():
        raise FileNotFoundError(f"model {path} has no sidecar {side}")
    meta = json.loads(side.read_text())
    if meta.get("kind") not in kinds:
        raise ValueError(f"{path} holds a {meta.get('kind')!r} model; expected one of {list(kinds)}")
    return meta


def _net(meta: Mapping, n_out: int, path: str | Path) -> torch.nn.Module:
    settings = meta["settings"]
    net = build_mlp(len(meta["features"]), settings["layers"], n_out, settings.get("activation", "relu"))
    net.load_state_dict(torch.load(path, map_location="cpu", weights_only=True))
    return net.eval()


def _meta_rest(meta: Mapping) -> dict:
    skip = {"format_version", "kind", "name", "features", "scaler", "training_ranges", "target_transform"}
    return {k: v for k, v in meta.items() if k not in skip}


def load_classifier(path: str | Path) -> XGBoostClassifier | TorchClassifier:
    """An XGBoost (.ubj/.json) or torch (.pt) omega classifier with its sidecar."""
    meta = _read_sidecar(path, ("xgb", "nn_classifier"))
    scaler = FeatureScaler.from_json(meta["scaler"])
    if meta["kind"] == "xgb":
        model = xgb.XGBClassifier()
        model.load_model(path)
        return XGBoostClassifier(meta["name"], scaler, model, _meta_rest(meta))
    n_out = len(meta["classes"]) if "classes" in meta else 1
    return TorchClassifier(meta["name"], scaler, _net(meta, n_out, path), _meta_rest(meta))


def load_regressor(path: str | Path) -> TorchRegressor:
    """A torch shape regressor (.pt) with its sidecar."""
    meta = _read_sidecar(path, ("regressor",))
    scaler = FeatureScaler.from_json(meta["scaler"])
    transform = TargetTransform.from_json(meta["target_transform"])
    return TorchRegressor(meta["name"], scaler, _net(meta, 2 * N_PROFILE_POINTS, path), transform, _meta_rest(meta))


BINARY_CLASSES = SHAPE_OUTCOMES
"""The outcomes of a binary (omega or not) classifier, in column order: the two with a shape."""


def outcome_probabilities(model, frame: pd.DataFrame) -> pd.DataFrame:
    """Each row's probability of each outcome, one column per outcome name (frame's index).

    The one adapter between classifiers and their consumers (predict, the onset map): a model
    with `.classes` and `.predict_outcome_proba` gives its own columns; a binary one (only
    `.predict_proba`, P(omega)) gives ("hill", "omega") = (1 - p, p).
    """
    classes = getattr(model, "classes", None)
    if classes is not None and hasattr(model, "predict_outcome_proba"):
        proba = np.asarray(model.predict_outcome_proba(frame), dtype=float)
        if proba.shape != (len(frame), len(classes)):
            raise ValueError(f"{model.name}: predict_outcome_proba gave shape {proba.shape}, expected {(len(frame), len(classes))}")
        return pd.DataFrame(proba, columns=list(classes), index=frame.index)
    p = np.asarray(model.predict_proba(frame), dtype=float)
    return pd.DataFrame(dict(zip(BINARY_CLASSES, (1.0 - p, p))), index=frame.index)
