"""Trained models evaluated with numpy alone: what `budmap predict` loads, so that it answers in
about a second instead of the seven that importing torch, XGBoost and scikit-learn take here.

Every model budmap.models.io saves gets, beside its training artifact (.ubj or .pt) and its JSON
sidecar, a portable copy `<stem>.npz` (numpy arrays, loaded with allow_pickle=False):

- a network: its Linear layers' weights and biases, in order (the activation is in the sidecar);
- an XGBoost classifier: its trees flattened into node arrays (children, split feature, split
  value, leaf value), each tree's class, the trees its best iteration uses, and the base margin.

The portable forward passes are the same functions as the originals (tests/test_models.py
checks them against torch and XGBoost to float32 rounding). This module imports neither; the
model interface (features, training ranges, classes, outcome probabilities, profiles) lives here
and budmap.models.io subclasses it.

    model = load_portable("results/pressure/models/xgb.ubj")  # reads xgb.meta.json and xgb.npz
    outcome_probabilities(model, frame)                        # DataFrame, one column per outcome
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from budmap.models.features import N_PROFILE_POINTS, FeatureScaler, TargetTransform, past_bound, with_rule
from budmap.outcomes import OUTCOMES, SHAPE_OUTCOMES

SIDECAR_SUFFIX = ".meta.json"
PORTABLE_SUFFIX = ".npz"
FORMAT_VERSION = 1

BINARY_CLASSES = SHAPE_OUTCOMES
"""The outcomes of a binary (omega or not) classifier, in column order: the two with a shape; also
the classes of a model trained before outcomes existed (sidecar without `classes`)."""


def sidecar_path(model_path: str | Path) -> Path:
    path = Path(model_path)
    return path.with_name(path.stem + SIDECAR_SUFFIX)


def portable_path(model_path: str | Path) -> Path:
    path = Path(model_path)
    return path.with_name(path.stem + PORTABLE_SUFFIX)


def read_sidecar(path: str | Path, kinds: tuple[str, ...]) -> dict:
    side = sidecar_path(path)
    if not Path(path).exists():
        raise FileNotFoundError(f"no model at {path}")
    if not side.exists():
        raise FileNotFoundError(f"model {path} has no sidecar {side}")
    meta = json.loads(side.read_text())
    if meta.get("kind") not in kinds:
        raise ValueError(f"{path} holds a {meta.get('kind')!r} model; expected one of {list(kinds)}")
    return meta


def meta_rest(meta: Mapping) -> dict:
    """A sidecar's entries other than those the loaders turn into the model's own attributes."""
    skip = {"format_version", "kind", "name", "features", "scaler", "training_ranges", "target_transform"}
    return {k: v for k, v in meta.items() if k not in skip}


class ScaledModel:
    """Shared by every loaded model: named physical features scaled with the stored train ranges."""

    kind = ""

    def __init__(self, name: str, scaler: FeatureScaler, meta: Mapping):
        self.name = name
        self.scaler = scaler
        self.meta = dict(meta)

    @property
    def features(self) -> list[str]:
        """What the model learnt on: physical columns or groups (budmap.models.features)."""
        return list(self.scaler.features)

    @property
    def inputs(self) -> list[str]:
        """The physical columns a frame gives it (a scene's fixed ones may be left out)."""
        return list(self.scaler.inputs)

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


def probabilities(logits: np.ndarray, multiclass: bool) -> np.ndarray:
    """(n, k) outcome probabilities from a network's logits: softmax, or (1 - p, p) with p the
    sigmoid of a binary network's single logit."""
    logits = np.asarray(logits, dtype=np.float64)
    if not multiclass:
        with np.errstate(over="ignore"):  # a logit far below 0: p = 0
            p = 1.0 / (1.0 + np.exp(-logits[:, 0]))
        return np.column_stack([1.0 - p, p])
    z = np.exp(logits - logits.max(axis=1, keepdims=True))
    return z / z.sum(axis=1, keepdims=True)


class OutcomeClassifier(ScaledModel):
    """Outcome probabilities over `classes`; P(omega) for the binary interface.

    The network or trees answer over `learned_classes` (meta["classes"]). A sidecar with a
    `laplace_rule` (budmap.models.features.laplace_rule) decides the rows past the Laplace bound
    first: they are no_equilibrium with certainty, and the model is not asked there (it never
    learnt them); `classes` then holds no_equilibrium too, in budmap.outcomes order."""

    @property
    def learned_classes(self) -> tuple[str, ...]:
        return tuple(self.meta.get("classes", BINARY_CLASSES))

    @property
    def rule(self) -> dict | None:
        return self.meta.get("laplace_rule")

    @property
    def classes(self) -> tuple[str, ...]:
        learned = self.learned_classes
        if self.rule is None or "no_equilibrium" in learned:
            return learned
        return tuple(o for o in OUTCOMES if o in learned or o == "no_equilibrium")

    @property
    def multiclass(self) -> bool:
        return "classes" in self.meta

    def predict_outcome_scaled(self, x: np.ndarray) -> np.ndarray:
        """(n, len(learned_classes)) probabilities of scaled feature rows: the model alone."""
        raise NotImplementedError

    def predict_outcome_proba(self, frame: pd.DataFrame) -> np.ndarray:
        """(n, len(classes)) outcome probabilities of each row (physical-unit columns; warns
        outside the training ranges)."""
        fired = past_bound(frame, self.rule)
        rest = frame[~fired] if fired.any() else frame
        learned = (self.predict_outcome_scaled(self.scaler.transform(rest)) if len(rest)
                   else np.zeros((0, len(self.learned_classes))))
        if self.rule is None:
            return learned
        return with_rule(learned, fired, self.learned_classes, self.classes)

    def predict_proba(self, frame: pd.DataFrame) -> np.ndarray:
        """Omega probability of each row (0 where the model never saw an omega)."""
        if "omega" not in self.classes:
            return np.zeros(len(frame))
        return self.predict_outcome_proba(frame)[:, self.classes.index("omega")]


class ShapeRegressor(ScaledModel):
    """Profiles (r, z in nm) from a network's outputs in target units (TargetTransform)."""

    kind = "regressor"

    def __init__(self, name: str, scaler: FeatureScaler, transform: TargetTransform, meta: Mapping):
        super().__init__(name, scaler, meta)
        self.transform = transform

    def raw(self, x_scaled: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def _radius(self, frame: pd.DataFrame) -> np.ndarray:
        if self.transform.target == "nm":
            return np.ones(len(frame))
        if "radius_nm" not in frame.columns:
            raise ValueError("this regressor scales shapes by radius_nm; the frame lacks that column")
        return frame["radius_nm"].to_numpy(dtype=float)

    def predict_flat(self, x_scaled: np.ndarray, radius_nm: np.ndarray) -> np.ndarray:
        """(n, 100) coordinates in nm: 50 r then 50 z."""
        out = self.transform.inverse(self.raw(x_scaled), radius_nm)
        if self.meta.get("settings", {}).get("clamp_r_nonnegative", False):
            out[:, :N_PROFILE_POINTS] = np.maximum(out[:, :N_PROFILE_POINTS], 0.0)
        return out

    def predict_profiles(self, frame: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
        """(r_nm, z_nm), each (n, 50), for rows of physical-unit columns."""
        out = self.predict_flat(self.scaler.transform(frame), self._radius(frame))
        return out[:, :N_PROFILE_POINTS], out[:, N_PROFILE_POINTS:]


# ---- networks -------------------------------------------------------------------------------------

_ACTIVATIONS = {
    "relu": lambda v: np.maximum(v, np.float32(0.0)),
    "tanh": np.tanh,
    "silu": lambda v: v / (np.float32(1.0) + np.exp(-v)),
    # torch's default GELU is the exact one, x Phi(x); math.erf is not a ufunc, so it goes
    # through np.vectorize (slow, but fine for a CLI's few hundred rows)
    "gelu": lambda v: (np.float32(0.5) * v * (np.float32(1.0) + _erf(v / np.float32(np.sqrt(2.0))))).astype(np.float32),
}


def _erf(v: np.ndarray) -> np.ndarray:
    import math

    return np.vectorize(math.erf, otypes=[np.float64])(v)


def save_mlp(path: str | Path, layers: Sequence[tuple[np.ndarray, np.ndarray]]) -> None:
    """The Linear layers' (weight (out, in), bias (out,)) of a network, in order."""
    arrays = {}
    for i, (w, b) in enumerate(layers):
        arrays[f"w{i}"] = np.asarray(w, dtype=np.float32)
        arrays[f"b{i}"] = np.asarray(b, dtype=np.float32)
    np.savez(path, kind=np.array("mlp"), **arrays)


def mlp_forward(layers: Sequence[tuple[np.ndarray, np.ndarray]], activation: str, x: np.ndarray) -> np.ndarray:
    """The network of budmap.models.nets.build_mlp in eval mode (dropout is the identity there):
    the activation after every Linear layer but the last."""
    act = _ACTIVATIONS[activation]
    h = np.asarray(x, dtype=np.float32)
    with np.errstate(over="ignore"):  # silu's exp(-v) for v << 0: v / inf = -0, torch's value too
        for i, (w, b) in enumerate(layers):
            h = h @ w.T + b
            if i < len(layers) - 1:
                h = act(h)
    return h


def _mlp_layers(data: Mapping[str, np.ndarray]) -> list[tuple[np.ndarray, np.ndarray]]:
    n = sum(1 for k in data if k.startswith("w"))
    return [(data[f"w{i}"], data[f"b{i}"]) for i in range(n)]


class PortableClassifier(OutcomeClassifier):
    """A network or XGBoost classifier from its portable copy."""

    def __init__(self, name, scaler, meta, kind: str, forward):
        super().__init__(name, scaler, meta)
        self.kind = kind
        self._forward = forward

    def predict_outcome_scaled(self, x: np.ndarray) -> np.ndarray:
        return self._forward(x)


class PortableRegressor(ShapeRegressor):
    def __init__(self, name, scaler, transform, meta, layers, activation: str):
        super().__init__(name, scaler, transform, meta)
        self._layers, self._activation = layers, activation

    def raw(self, x_scaled: np.ndarray) -> np.ndarray:
        return mlp_forward(self._layers, self._activation, x_scaled)


# ---- XGBoost tree ensembles -------------------------------------------------------------------------


def save_trees(path: str | Path, model_json: Mapping) -> None:
    """An XGBoost model (the dict of its JSON format, Booster.save_raw("json")) as node arrays.

    Only the trees its best iteration uses are kept (XGBoost predicts with those after early
    stopping). The base score is stored as a margin: XGBoost keeps it as a probability for
    binary:logistic and as a per-class margin for multi:softprob.
    """
    learner = model_json["learner"]
    objective = learner["objective"]["name"]
    if objective not in ("binary:logistic", "multi:softprob", "multi:softmax"):
        raise ValueError(f"no portable form for XGBoost objective {objective!r}")
    booster = learner["gradient_booster"]["model"]
    base = np.atleast_1d(np.asarray(json.loads(learner["learner_model_param"]["base_score"]), dtype=np.float64))
    if objective == "binary:logistic":
        base = np.log(base / (1.0 - base))
    best = learner.get("attributes", {}).get("best_iteration")
    indptr = booster.get("iteration_indptr")
    n_trees = int(indptr[int(best) + 1]) if best is not None and indptr else len(booster["trees"])
    trees = booster["trees"][:n_trees]
    sizes = np.array([len(t["left_children"]) for t in trees], dtype=np.int64)
    offsets = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)

    def flat(key, dtype):
        return np.concatenate([np.asarray(t[key], dtype=dtype) for t in trees]) if trees else np.zeros(0, dtype)

    for t in trees:
        if any(int(s) != 0 for s in t.get("split_type", [])):
            raise ValueError("no portable form for categorical splits")
    np.savez(path, kind=np.array("trees"), objective=np.array(objective), base_margin=base,
             offsets=offsets, tree_class=np.asarray(booster["tree_info"][:n_trees], dtype=np.int64),
             left=flat("left_children", np.int64), right=flat("right_children", np.int64),
             feature=flat("split_indices", np.int64), value=flat("split_conditions", np.float32),
             default_left=flat("default_left", bool))


def tree_margins(data: Mapping, x: np.ndarray) -> np.ndarray:
    """(n, n_margins) raw scores: the base margin plus, per class, the sum of its trees' leaves.

    A row goes left where its feature value is below the split value (XGBoost compares in float32)
    or missing with the default going left. All trees descend together, one level per pass."""
    x = np.asarray(x, dtype=np.float32)
    base = np.asarray(data["base_margin"], dtype=np.float64)
    left, right, feature, value = data["left"], data["right"], data["feature"], data["value"]
    default_left, offsets = data["default_left"], data["offsets"]
    node = np.broadcast_to(offsets, (len(x), offsets.size)).copy()  # (rows, trees): global node index
    rows = np.arange(len(x))[:, None]
    while True:
        child_left = left[node]
        inner = child_left != -1
        if not inner.any():
            break
        v = x[rows, feature[node]]
        go_left = np.where(np.isnan(v), default_left[node], v < value[node])
        node = np.where(inner, offsets + np.where(go_left, child_left, right[node]), node)
    n_margins = base.size
    per_class = np.zeros((offsets.size, n_margins))
    per_class[np.arange(offsets.size), data["tree_class"] if n_margins > 1 else 0] = 1.0
    return base + value[node].astype(np.float64) @ per_class


def tree_probabilities(data: Mapping, x: np.ndarray) -> np.ndarray:
    margins = tree_margins(data, x)
    return probabilities(margins, multiclass=str(data["objective"]) != "binary:logistic")


# ---- loading ----------------------------------------------------------------------------------------


def load_portable(path: str | Path) -> PortableClassifier | PortableRegressor:
    """The model saved at `path` (.ubj or .pt: its sidecar and portable copy are read, not it)."""
    meta = read_sidecar(path, ("xgb", "nn_classifier", "regressor"))
    copy = portable_path(path)
    if not copy.exists():
        raise FileNotFoundError(f"model {path} has no portable copy {copy}")
    with np.load(copy, allow_pickle=False) as npz:
        data = {k: npz[k] for k in npz.files}
    scaler = FeatureScaler.from_json(meta["scaler"])
    rest = meta_rest(meta)
    kind = meta["kind"]
    if kind == "xgb":
        return PortableClassifier(meta["name"], scaler, rest, kind, lambda x: tree_probabilities(data, x))
    layers = _mlp_layers(data)
    activation = meta["settings"].get("activation", "relu")
    if kind == "regressor":
        return PortableRegressor(meta["name"], scaler, TargetTransform.from_json(meta["target_transform"]), rest,
                                 layers, activation)
    multiclass = "classes" in meta
    return PortableClassifier(meta["name"], scaler, rest, kind,
                              lambda x: probabilities(mlp_forward(layers, activation, x), multiclass))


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
