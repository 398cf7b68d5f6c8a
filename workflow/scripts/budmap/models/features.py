"""Model inputs and targets taken from a dataset frame, and the scaler fitted on the train split.

A scene's features are c0_per_nm followed by its varied parameters (budmap.config.Scene.features).
Features are scaled to [0, 1] with the train split's minimum and maximum; the same minimum and
maximum are the model's training ranges, stored beside it and checked at prediction.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

SPLITS = ("train", "validation", "test")
N_PROFILE_POINTS = 50


class OutsideTrainingRange(UserWarning):
    """A prediction was asked for a point outside the ranges the model was trained on."""


def converged_rows(
    frame: pd.DataFrame, features: Sequence[str], need_profiles: bool = False, primary_only: bool = True
) -> pd.DataFrame:
    """The converged rows, after checking that every column the models read is present.

    primary_only keeps one row per combination x c0 point (the primary branch): extra traced
    branches repeat the same features with another shape, which no function of the features fits.
    """
    required = [*features, "converged", "omega", "label", "split", "combo_id"]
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
    values = rows[list(features)].to_numpy(dtype=float)
    if not np.isfinite(values).all():
        bad = [f for f in features if not np.isfinite(rows[f].to_numpy(dtype=float)).all()]
        raise ValueError(f"feature column(s) {bad} hold non-finite values in {kind} rows")
    return rows


def outcome_rows(frame: pd.DataFrame, features: Sequence[str]) -> pd.DataFrame:
    """Every labelled grid point: the primary row of each (combination, c0 step) whose outcome is
    physical (budmap.outcomes.PHYSICAL_OUTCOMES; unresolved points are never trained on)."""
    from budmap.outcomes import PHYSICAL_OUTCOMES

    _require_columns(frame, [*features, "outcome", "split", "combo_id"])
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
    """Min-max scaling of named physical features; the fitted range is the training range."""

    features: tuple[str, ...]
    minimum: tuple[float, ...]
    maximum: tuple[float, ...]

    @classmethod
    def fit(cls, train_rows: pd.DataFrame, features: Sequence[str]) -> "FeatureScaler":
        from sklearn.preprocessing import MinMaxScaler

        sk = MinMaxScaler().fit(train_rows[list(features)].to_numpy(dtype=float))
        return cls(tuple(features), tuple(map(float, sk.data_min_)), tuple(map(float, sk.data_max_)))

    def _scale_and_offset(self) -> tuple[np.ndarray, np.ndarray]:
        """MinMaxScaler's scale_ and min_ for this range (a zero span scales by 1), written out so
        that prediction does not import scikit-learn (3 s here); tests check it against sklearn."""
        low, high = np.asarray(self.minimum, dtype=float), np.asarray(self.maximum, dtype=float)
        span = high - low
        span[span < 10 * np.finfo(float).eps] = 1.0
        scale = 1.0 / span
        return scale, -low * scale

    def transform(self, frame: pd.DataFrame, warn: bool = True) -> np.ndarray:
        """Scaled (n, n_features) float32 matrix; warns when a row lies outside the training ranges."""
        missing = [name for name in self.features if name not in frame.columns]
        if missing:
            raise ValueError(f"prediction frame lacks the feature column(s) {missing}")
        values = frame[list(self.features)].to_numpy(dtype=float)
        if not np.isfinite(values).all():
            raise ValueError("prediction frame holds non-finite feature values")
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
        return {"features": list(self.features), "minimum": list(self.minimum), "maximum": list(self.maximum)}

    @classmethod
    def from_json(cls, data: Mapping) -> "FeatureScaler":
        return cls(tuple(data["features"]), tuple(map(float, data["minimum"])), tuple(map(float, data["maximum"])))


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
