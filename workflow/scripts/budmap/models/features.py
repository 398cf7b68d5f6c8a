"""Model inputs and targets taken from a dataset frame, and the scaler fitted on the train split.

A model reads frames of physical-unit columns (its `inputs`) and learns on its `features`,
computed from them (FEATURES): either the scene's varied parameters as they are (`raw`: c0_per_nm
followed by them, budmap.config.Scene.features) or the dimensionless groups they enter the
shape equations through (`groups`, budmap.groups): config `training.features`, scene_features.
Features are scaled to [0, 1] with the train split's minimum and maximum; the same minimum and
maximum are the model's training ranges, stored beside it and checked at prediction.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from budmap import groups
from budmap.groups import (  # noqa: F401 (the groups' names live in budmap.groups; re-exported for models)
    C0_FEATURES,
    GROUP_FEATURES,
    PRESSURE_FEATURE,
    Feature,
    feature_inputs,
    feature_values,
    varied_groups,
)

SPLITS = ("train", "validation", "test")
N_PROFILE_POINTS = 50


class OutsideTrainingRange(UserWarning):
    """A prediction was asked for a point outside the ranges the model was trained on."""


FEATURE_KINDS = ("groups", "raw")
"""config training.features: the dimensionless groups (default) or the physical parameters."""

def scene_features(vary: Sequence[str], fixed: Mapping[str, float], kind: str = "groups") -> tuple[str, ...]:
    """A scene's model features. raw: c0_per_nm followed by its varied parameters, in config order
    (budmap.config.Scene.features). groups: the groups its varied parameters move, and only those
    (budmap.groups.varied_groups)."""
    if kind == "raw":
        return ("c0_per_nm", *vary)
    if kind != "groups":
        raise ValueError(f"training.features must be one of {list(FEATURE_KINDS)}, got {kind!r}")
    return varied_groups(vary, fixed)


LAPLACE_INPUTS = ("pressure_pN_per_nm2", "tension_pN_per_nm", "radius_nm", "kappa_pN_nm", "rigidity_ratio",
                  "gaussian_modulus_step")
"""The columns the no-equilibrium rule reads (budmap.groups.past_laplace_bound)."""


def laplace_rule(train_rows: pd.DataFrame) -> dict | None:
    """The no-equilibrium rule a classifier trained on these rows applies before its own answer
    (sidecar entry `laplace_rule`): the measured bound's fit and margin, and the rule's inputs
    that the rows hold constant (filled where a frame leaves them out); None where no row has a
    pressure, so that the rule can never fire."""
    if "pressure_pN_per_nm2" not in train_rows.columns or not (train_rows["pressure_pN_per_nm2"] > 0).any():
        return None
    fixed = {}
    for column in LAPLACE_INPUTS:
        values = train_rows[column].to_numpy(dtype=float)
        if values.size and np.all(values == values[0]):
            fixed[column] = float(values[0])
    return {"bound_fit": list(groups.BOUND_FIT), "margin": float(groups.BOUND_MARGIN), "fixed": fixed}


def past_bound(frame: pd.DataFrame, rule: Mapping | None) -> np.ndarray:
    """Rows where `rule` (laplace_rule) says no equilibrium exists: all False without a rule."""
    if rule is None:
        return np.zeros(len(frame), dtype=bool)
    fixed = rule.get("fixed", {})
    missing = [c for c in LAPLACE_INPUTS if c not in frame.columns and c not in fixed]
    if missing:
        raise ValueError(f"frame lacks the column(s) {missing} the no-equilibrium rule reads")
    col = {c: frame[c].to_numpy(dtype=float) if c in frame.columns else np.full(len(frame), fixed[c])
           for c in LAPLACE_INPUTS}
    return groups.past_laplace_bound(*(col[c] for c in LAPLACE_INPUTS), bound_fit=tuple(rule["bound_fit"]),
                                     margin=rule["margin"])


def with_rule(learned: np.ndarray, fired: np.ndarray, learned_classes: Sequence[str],
              classes: Sequence[str]) -> np.ndarray:
    """(n, len(classes)) probabilities: the learned ones (n, len(learned_classes)) in their columns,
    and certainty of no_equilibrium on the rows where the rule fired."""
    out = np.zeros((len(fired), len(classes)))
    if len(learned_classes):
        cols = [list(classes).index(c) for c in learned_classes]
        out[np.ix_(~fired, cols)] = learned
    out[fired, list(classes).index("no_equilibrium")] = 1.0
    return out


def feature_text(name: str) -> str:
    """A feature as people read it: a group's formula, a physical column's name."""
    return f"{name} ({GROUP_FEATURES[name].text})" if name in GROUP_FEATURES else name


def converged_rows(
    frame: pd.DataFrame, features: Sequence[str], need_profiles: bool = False, primary_only: bool = True
) -> pd.DataFrame:
    """The converged rows, after checking that every column the models read is present.

    primary_only keeps one row per combination x c0 point (the primary branch): extra traced
    branches repeat the same features with another shape, which no function of the features fits.
    """
    required = [*feature_inputs(features), "converged", "omega", "label", "split", "combo_id"]
    if need_profiles:
        required += ["r_nm", "z_nm"]
    _require_columns(frame, required)
    keep = frame["converged"].astype(bool)
    if primary_only and "primary" in frame.columns:
        keep &= frame["primary"].astype(bool)
    return _checked_rows(frame[keep], features, "converged rows", "converged")


def _require_columns(frame: pd.DataFrame, required: Sequence[str]) -> None:
    missing = [name for name in required if name not in frame.columns]
    if missing:
        raise ValueError(f"dataset lacks the column(s) {missing}; it has {list(frame.columns)}")


def _checked_rows(rows: pd.DataFrame, features: Sequence[str], what: str, kind: str) -> pd.DataFrame:
    """The selected rows, re-indexed, once they have train rows, known splits and finite features.
    what: the rows in the messages ("converged rows"); kind: their adjective ("converged")."""
    rows = rows.reset_index(drop=True)
    if rows.empty:
        raise ValueError(f"dataset has no {what} to train on")
    bad_split = sorted(set(rows["split"].astype(str)) - set(SPLITS))
    if bad_split:
        raise ValueError(f"split column holds {bad_split}; expected only {list(SPLITS)}")
    if (rows["split"] == "train").sum() == 0:
        raise ValueError(f"dataset has no {kind} train rows")
    values = feature_values(rows, features)
    if not np.isfinite(values).all():
        bad = [f for j, f in enumerate(features) if not np.isfinite(values[:, j]).all()]
        raise ValueError(f"feature(s) {bad} hold non-finite values in {kind} rows")
    return rows


def outcome_rows(frame: pd.DataFrame, features: Sequence[str]) -> pd.DataFrame:
    """Every labelled grid point: the primary row of each (combination, c0 step) whose outcome is
    physical (budmap.outcomes.PHYSICAL_OUTCOMES; unresolved points are never trained on)."""
    from budmap.outcomes import PHYSICAL_OUTCOMES

    _require_columns(frame, [*feature_inputs(features), "outcome", "split", "combo_id"])
    keep = frame["outcome"].isin(PHYSICAL_OUTCOMES)
    if "primary" in frame.columns:
        keep &= frame["primary"].astype(bool)
    return _checked_rows(frame[keep], features, "grid points with a physical outcome", "labelled")


def outcome_codes(rows: pd.DataFrame, classes: Sequence[str]) -> np.ndarray:
    """Each row's outcome as its index in `classes`."""
    index = {c: i for i, c in enumerate(classes)}
    return rows["outcome"].map(index).to_numpy(dtype=np.int64)


def labels(rows: pd.DataFrame) -> np.ndarray:
    """1 for omega, 0 for anything else (converged rows only)."""
    return rows["omega"].astype(bool).to_numpy().astype(np.int64)


def profiles(rows: pd.DataFrame) -> np.ndarray:
    """(n, 100) targets: the 50 r coordinates then the 50 z coordinates (nm)."""
    r = np.stack([np.asarray(v, dtype=float) for v in rows["r_nm"]])
    z = np.stack([np.asarray(v, dtype=float) for v in rows["z_nm"]])
    if r.shape[1:] != (N_PROFILE_POINTS,) or z.shape[1:] != (N_PROFILE_POINTS,):
        raise ValueError(f"profiles must have {N_PROFILE_POINTS} points, got r {r.shape} z {z.shape}")
    return np.hstack([r, z])


@dataclass(frozen=True)
class FeatureScaler:
    """Min-max scaling of named features (physical columns or groups, FEATURES); the fitted range is
    the training range. `fixed`: the inputs the features are computed from that are constant in
    the train split and not features themselves (the scene's fixed parameters, kappa_pN_nm for
    the groups), used where a frame lacks them."""

    features: tuple[str, ...]
    minimum: tuple[float, ...]
    maximum: tuple[float, ...]
    fixed: Mapping[str, float] = field(default_factory=dict)

    @classmethod
    def fit(cls, train_rows: pd.DataFrame, features: Sequence[str]) -> "FeatureScaler":
        from sklearn.preprocessing import MinMaxScaler

        sk = MinMaxScaler().fit(feature_values(train_rows, features))
        fixed = {}
        for column in feature_inputs(features):
            values = train_rows[column].to_numpy(dtype=float)
            if column not in features and values.size and np.all(values == values[0]):
                fixed[column] = float(values[0])
        return cls(tuple(features), tuple(map(float, sk.data_min_)), tuple(map(float, sk.data_max_)), fixed)

    @property
    def inputs(self) -> tuple[str, ...]:
        """The physical columns the features are computed from."""
        return feature_inputs(self.features)

    def _scale_and_offset(self) -> tuple[np.ndarray, np.ndarray]:
        """MinMaxScaler's scale_ and min_ for this range (a zero span scales by 1), written out so
        that prediction does not import scikit-learn (3 s here); tests check it against sklearn."""
        low, high = np.asarray(self.minimum, dtype=float), np.asarray(self.maximum, dtype=float)
        span = high - low
        span[span < 10 * np.finfo(float).eps] = 1.0
        scale = 1.0 / span
        return scale, -low * scale

    def values(self, frame: pd.DataFrame) -> np.ndarray:
        """(n, n_features) unscaled feature values of a physical-unit frame (ValueError naming a
        missing column or a non-finite feature)."""
        try:
            values = feature_values(frame, self.features, self.fixed)
        except ValueError as err:
            raise ValueError(f"prediction frame: {err}") from None
        if not np.isfinite(values).all():
            bad = [f for j, f in enumerate(self.features) if not np.isfinite(values[:, j]).all()]
            raise ValueError(f"prediction frame holds non-finite values of the feature(s) {bad}")
        return values

    def transform(self, frame: pd.DataFrame, warn: bool = True) -> np.ndarray:
        """Scaled (n, n_features) float32 matrix; warns when a row lies outside the training ranges."""
        values = self.values(frame)
        if warn:
            self.warn_outside(values)
        scale, offset = self._scale_and_offset()
        return (values * scale + offset).astype(np.float32)

    def warn_outside(self, values: np.ndarray) -> None:
        low, high = np.asarray(self.minimum), np.asarray(self.maximum)
        outside = (values < low) | (values > high)
        if outside.any():
            names = [self.features[j] for j in np.flatnonzero(outside.any(axis=0))]
            warnings.warn(
                f"{int(outside.any(axis=1).sum())} of {len(values)} row(s) lie outside the training "
                f"ranges in {names} (ranges: "
                + ", ".join(f"{n} [{low[j]:g}, {high[j]:g}]" for j, n in enumerate(self.features))
                + "); the model extrapolates there",
                OutsideTrainingRange,
                stacklevel=3,
            )

    def to_json(self) -> dict:
        return {"features": list(self.features), "minimum": list(self.minimum), "maximum": list(self.maximum),
                "fixed": dict(self.fixed)}

    @classmethod
    def from_json(cls, data: Mapping) -> "FeatureScaler":
        return cls(tuple(data["features"]), tuple(map(float, data["minimum"])), tuple(map(float, data["maximum"])),
                   {k: float(v) for k, v in (data.get("fixed") or {}).items()})


@dataclass(frozen=True)
class TargetTransform:
    """Regressor targets in network units: optional division by the radius, then standardisation.

    target == "nm": the paper's raw coordinates in nm. target == "radius_standardised": r and z
    divided by the row's radius_nm (shapes scale with the patch), then z-scored per coordinate
    with the train split's mean and standard deviation.
    """

    target: str
    mean: tuple[float, ...] = ()
    std: tuple[float, ...] = ()

    @classmethod
    def fit(cls, target: str, y_nm: np.ndarray, radius_nm: np.ndarray) -> "TargetTransform":
        if target == "nm":
            return cls("nm")
        if target != "radius_standardised":
            raise ValueError(f"regressor target {target!r} not in ['nm', 'radius_standardised']")
        scaled = y_nm / radius_nm[:, None]
        std = scaled.std(axis=0)
        std[std < 1e-12] = 1.0  # pole r is 0 in every row: leave it unscaled instead of dividing by zero
        return cls(target, tuple(map(float, scaled.mean(axis=0))), tuple(map(float, std)))

    def forward(self, y_nm: np.ndarray, radius_nm: np.ndarray) -> np.ndarray:
        if self.target == "nm":
            return y_nm.astype(np.float32)
        return ((y_nm / radius_nm[:, None] - np.asarray(self.mean)) / np.asarray(self.std)).astype(np.float32)

    def inverse(self, out: np.ndarray, radius_nm: np.ndarray) -> np.ndarray:
        if self.target == "nm":
            return out.astype(float)
        return (out * np.asarray(self.std) + np.asarray(self.mean)) * radius_nm[:, None]

    def to_json(self) -> dict:
        return {"target": self.target, "mean": list(self.mean), "std": list(self.std)}

    @classmethod
    def from_json(cls, data: Mapping) -> "TargetTransform":
        return cls(data["target"], tuple(data.get("mean", ())), tuple(data.get("std", ())))
