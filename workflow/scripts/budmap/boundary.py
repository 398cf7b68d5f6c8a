"""Boundary models: where a scene's omega buds start, where its open shapes end and where an omega
window closes, as surfaces over the scene's groups, fitted on the solver's located events
(results/{scene}/events.parquet, pivoted by budmap.events.boundaries) by budmap.boundary_fit.

    models = load_boundaries("results/rigidity/models/boundary.meta.json")
    answers = models.answer(point)          # point: physical inputs (radius, tension, ...)
    answers["onset"].describe()             # 'c0 = 0.00512 1/nm ± 2.1e-05 (c0 r = 5.121 ± 0.021) ...'

Each boundary is answered in two steps, as its events are kinds of transition (their `how`):

1. which kind holds at the point (onset: smooth, snap_through, at_start, none; end:
   closed_neck, no_equilibrium; close: closes, open), from a multinomial logistic regression on
   polynomials of the groups (KindModel), with its probability;
2. where, for a kind with a value: a Gaussian-process surface (Surface: scikit-learn's fit of a
   constant x RBF kernel with one length scale per group, plus white noise), one per kind
   ("pieces", joined where the kind changes) or one for every valued kind ("pooled"), as the
   fit's settings say. at_start and no_equilibrium sit at c0 r = 0; none and open have no value.

The surfaces are the boundaries at r -> infinity, where the groups decide alone; at a finite
radius the patch edge, whose width is fixed in area, shifts them by a factor 1 + s u, u = the
edge's width over the bending length (EdgeShift, measured by benchmarks/edge_shift.py). They
learn a transform of c0 r (TRANSFORMS): log c0 r, or c0 r over sqrt(1/2 + 4 L), its
leading dependence on L (about 0.7 without tension, 2 sqrt(L) where tension dominates:
docs/boundary.md), which leaves a surface of order one. A surface answers with the Gaussian
process's standard deviation times its calibration: the factor that holds 95% of the
cross-validated errors (metrics/boundary.json), so the stated uncertainty is a 95% interval as
measured on held-out combinations.

This module imports numpy only (predict's start-up stays light): what a Gaussian process needs to
predict is stored as arrays (<stem>.npz: the training inputs over their length scales, K^-1 y and
the inverse Cholesky factor of K) beside a JSON sidecar (<stem>.meta.json).
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from itertools import product
from pathlib import Path

import numpy as np

from budmap.groups import C0_FEATURES, feature_values, past_laplace_bound, varied_groups

FORMAT_VERSION = 1
BOUNDARIES = ("onset", "end", "close")
"""The boundaries a scene's models answer: the omega onset, the end of the open shapes, the close
of an omega window (budmap.events.boundaries: onset_c0_r, end_c0_r, close_c0_r)."""

KINDS = {
    "onset": ("smooth", "snap_through", "at_start", "none"),
    "end": ("at_fold", "at_later_fold", "neck_contact", "no_equilibrium"),
    "close": ("closes", "open"),
}
"""Each boundary's kinds of transition, as its events name them: the onset's `how`; the end's
`how` and where on the traced family it lies (a neck that closes past the first upper fold, past
an upper fold of a later branch, or where the branch itself ends as its contour touches, with no
fold: budmap.boundary_fit.end_kinds); close: whether the window closes before the open shapes end."""

VALUED = {"onset": ("smooth", "snap_through"), "end": ("at_fold", "at_later_fold", "neck_contact"),
          "close": ("closes",)}
"""The kinds whose c0 r a surface learns."""

AT_ZERO = ("at_start", "no_equilibrium")
"""Kinds at c0 r = 0: an omega already at c0 = 0; no shape at any c0 (past the Laplace bound)."""

SURE = 0.9
"""A kind less probable than this at a point is near a seam: the answer names the runner-up too,
and where both have a value its interval spans both."""

TRANSFORMS = ("log", "scaled")
"""The surfaces' transforms of c0 r (the edge shift's slope surface learns its slope as it is: "identity")."""

EDGE = "edge_over_bending_length"
"""The one term that breaks the collapse (docs/groups.md): the patch edge's width R0^2 / (2 g r)
over the bending length sqrt(kappa / tension) (budmap.groups.edge_over_bending_length). Solved at
fixed groups, the onset in c0 r rises in proportion to it (by about 0.7 times it: 3.5% at r =
25 nm and L = 10, 12% at L = 100; docs/boundary.md): the surfaces are the boundaries at
r -> infinity, and an EdgeShift moves them to the radius asked."""


def onset_scale(tension_group):
    """sqrt(1/2 + 4 L): the leading dependence of the onset c0 r on L (docs/boundary.md)."""
    return np.sqrt(0.5 + 4.0 * np.asarray(tension_group, dtype=float))


def boundary_inputs(vary: Sequence[str], fixed: Mapping[str, float]) -> tuple[str, ...]:
    """The coordinates of a scene's boundary models: the groups its varied parameters move
    (budmap.groups.varied_groups) without the curvature ones, which the boundaries are values of."""
    return tuple(g for g in varied_groups(vary, fixed) if g not in C0_FEATURES)


KERNELS = ("rbf", "matern52", "matern32")
"""The surfaces' correlations: squared exponential (infinitely smooth) or Matern with nu = 5/2
or 3/2 (twice / once differentiable: a rougher surface), scikit-learn's RBF and Matern."""


def correlation(kernel: str, d2: np.ndarray) -> np.ndarray:
    """The kernel's correlation at squared distances d2 (in length scales)."""
    if kernel == "rbf":
        return np.exp(-0.5 * d2)
    d = np.sqrt(np.clip(d2, 0.0, None))
    if kernel == "matern52":
        a = np.sqrt(5.0) * d
        return (1.0 + a + a * a / 3.0) * np.exp(-a)
    if kernel == "matern32":
        a = np.sqrt(3.0) * d
        return (1.0 + a) * np.exp(-a)
    raise ValueError(f"kernel must be one of {list(KERNELS)}, got {kernel!r}")


def _to_target(c0_r, tension_group, transform: str):
    c0_r = np.asarray(c0_r, dtype=float)
    if transform == "log":
        return np.log(c0_r)
    if transform == "identity":
        return c0_r
    return c0_r / onset_scale(tension_group)


def _from_target(t, sd, tension_group, transform: str):
    """(c0 r, its standard deviation) from the transform's mean and standard deviation (the
    log's by the delta method, at the mean)."""
    if transform == "log":
        value = np.exp(t)
        return value, value * sd
    if transform == "identity":
        return t, sd
    scale = onset_scale(tension_group)
    return t * scale, sd * scale


@dataclass(frozen=True)
class Surface:
    """One Gaussian-process surface over the inputs, in a transform of c0 r: arrays from
    scikit-learn's GaussianProcessRegressor (normalize_y) with kernel C x RBF(length_scales) +
    White, evaluated here with numpy. calibration: the factor on the standard deviation that
    held 95% of the cross-validated errors."""

    transform: str
    length_scales: np.ndarray  # (d,)
    constant: float  # C, the kernel's variance (normalised units)
    x: np.ndarray  # (n, d) training inputs over the length scales
    alpha: np.ndarray  # (n,) K^-1 y, y normalised
    l_inv: np.ndarray  # (n, n) inverse of the Cholesky factor of K (noise on its diagonal)
    y_mean: float
    y_std: float
    tension_index: int | None  # which input is log10 L (the scaled transform reads it)
    calibration: float = 1.96
    white: float = 0.0  # the fitted white noise (normalised units): scatter about the surface, kept in its deviation
    kernel: str = "rbf"  # the correlation in distance d (over the length scales): KERNELS

    def predict(self, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(c0 r, its standard deviation) at (n, d) input values. The deviation is a new event's:
        the surface's own plus the fitted white noise (what the groups leave unexplained, e.g. the
        patch edge's 1 / r^2 term: docs/groups.md), without the events' own tolerances."""
        values = np.atleast_2d(np.asarray(values, dtype=float))
        z = values / self.length_scales
        d2 = np.sum((z[:, None, :] - self.x[None, :, :]) ** 2, axis=-1)
        k = self.constant * correlation(self.kernel, d2)
        mean = k @ self.alpha
        v = k @ self.l_inv.T
        var = np.clip(self.constant + self.white - np.sum(v * v, axis=1), 0.0, None)
        t, sd = mean * self.y_std + self.y_mean, np.sqrt(var) * self.y_std
        L = None if self.tension_index is None else 10.0 ** values[:, self.tension_index]
        return _from_target(t, sd, L, self.transform)

    def arrays(self, prefix: str) -> dict[str, np.ndarray]:
        return {f"{prefix}.x": self.x, f"{prefix}.alpha": self.alpha, f"{prefix}.l_inv": self.l_inv,
                f"{prefix}.length_scales": self.length_scales}

    def meta(self) -> dict:
        return {"transform": self.transform, "constant": self.constant, "y_mean": self.y_mean, "y_std": self.y_std,
                "tension_index": self.tension_index, "calibration": self.calibration, "white": self.white,
                "kernel": self.kernel}

    @classmethod
    def load(cls, meta: Mapping, arrays: Mapping[str, np.ndarray], prefix: str) -> "Surface":
        return cls(meta["transform"], np.asarray(arrays[f"{prefix}.length_scales"], dtype=float), float(meta["constant"]),
                   np.asarray(arrays[f"{prefix}.x"], dtype=float), np.asarray(arrays[f"{prefix}.alpha"], dtype=float),
                   np.asarray(arrays[f"{prefix}.l_inv"], dtype=float), float(meta["y_mean"]), float(meta["y_std"]),
                   meta.get("tension_index"), float(meta.get("calibration", 1.96)), float(meta.get("white", 0.0)),
                   meta.get("kernel", "rbf"))


EDGE_COORDINATES = ("log10_tension_group", "laplace_fraction", "rigidity_ratio", EDGE)
"""What the edge shift's slope is a function of: L, P / 2L and delta (what both scenes vary) and
u itself (the shift is first order in u, with a little curvature)."""


@dataclass(frozen=True)
class EdgeShift:
    """The patch edge's shift of one boundary: c0 r at radius r is c0 r at r -> infinity times
    1 + s u, u the edge's width over the bending length (EDGE) and s a surface over
    EDGE_COORDINATES fitted on benchmarks/edge_shift.py's solves (resources/edge_shift.csv), so
    that the boundary models answer at radii whose edge the events never had (the default run's
    events reach u = 0.005; r = 15 nm at L = 100 has u = 0.44 and an onset 34% higher)."""

    slope: Surface

    def factor(self, coordinates: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(1 + s u, its standard deviation u sd(s)) at (n, 4) EDGE_COORDINATES values."""
        coordinates = np.atleast_2d(np.asarray(coordinates, dtype=float))
        s, sd = self.slope.predict(coordinates)
        u = coordinates[:, -1]
        return 1.0 + s * u, np.abs(u) * sd


def polynomial_exponents(dimensions: int, degree: int) -> np.ndarray:
    """(p, d) exponents of every monomial of total degree 1..degree in d variables."""
    rows = [e for e in product(range(degree + 1), repeat=dimensions) if 0 < sum(e) <= degree]
    return np.array(sorted(rows, key=lambda e: (sum(e), tuple(-v for v in e))), dtype=int).reshape(-1, dimensions)


def polynomial_features(values: np.ndarray, mean: np.ndarray, scale: np.ndarray, exponents: np.ndarray) -> np.ndarray:
    z = (np.atleast_2d(np.asarray(values, dtype=float)) - mean) / scale
    return np.prod(z[:, None, :] ** exponents[None, :, :], axis=-1)


@dataclass(frozen=True)
class KindModel:
    """Which kind of transition holds at a point: softmax(poly(z) coef^T + intercept) over the
    kinds, z the inputs standardised (mean, scale), poly every monomial up to `degree`. A boundary
    whose events hold one kind answers it with certainty."""

    kinds: tuple[str, ...]
    mean: np.ndarray
    scale: np.ndarray
    exponents: np.ndarray  # (p, d)
    coef: np.ndarray  # (k, p)
    intercept: np.ndarray  # (k,)

    def probabilities(self, values: np.ndarray) -> np.ndarray:
        """(n, len(kinds)) probabilities."""
        n = np.atleast_2d(values).shape[0]
        if len(self.kinds) == 1:
            return np.ones((n, 1))
        logits = polynomial_features(values, self.mean, self.scale, self.exponents) @ self.coef.T + self.intercept
        logits -= logits.max(axis=1, keepdims=True)
        e = np.exp(logits)
        return e / e.sum(axis=1, keepdims=True)

    def arrays(self, prefix: str) -> dict[str, np.ndarray]:
        return {f"{prefix}.mean": self.mean, f"{prefix}.scale": self.scale, f"{prefix}.exponents": self.exponents,
                f"{prefix}.coef": self.coef, f"{prefix}.intercept": self.intercept}

    @classmethod
    def load(cls, kinds: Sequence[str], arrays: Mapping[str, np.ndarray], prefix: str) -> "KindModel":
        return cls(tuple(kinds), *(np.asarray(arrays[f"{prefix}.{k}"]) for k in
                                   ("mean", "scale", "exponents", "coef", "intercept")))


HOW_WORDS = {
    "smooth": "a smooth onset (the branch from the flat membrane turns past vertical)",
    "snap_through": "past a snap-through (the branch folds back as a hill; an omega branch lies above the fold)",
    "at_start": "an omega already at c0 = 0",
    "none": "no omega before the open shapes end (or none at all)",
    "closed_neck": "the neck closes past the snap-through",
    "at_fold": "the branch folds back there (a snap-through) and the neck closes past it",
    "at_later_fold": "at a later branch's fold, past which the neck closes",
    "neck_contact": "the neck closes on the branch itself (its walls touch), with no fold",
    "no_equilibrium": "past the Laplace bound: no shape at any c0",
    "closes": "the omega gives way to a hill again",
    "open": "the window stays open until the open shapes end",
}


@dataclass(frozen=True)
class Answer:
    """One boundary at one point: the kind, its probability, and where (c0 r with its 95%
    half-width, None for a kind without a value), at the point's radius."""

    what: str
    kind: str
    probability: float
    c0_r: float | None
    uncertainty_c0_r: float | None
    radius_nm: float
    runner_up: str = ""  # the next kind where the point is near a seam (probability < SURE)
    runner_up_probability: float = 0.0

    @property
    def c0_per_nm(self) -> float | None:
        return None if self.c0_r is None else self.c0_r / self.radius_nm

    @property
    def uncertainty_per_nm(self) -> float | None:
        return None if self.uncertainty_c0_r is None else self.uncertainty_c0_r / self.radius_nm

    def interval_per_nm(self) -> tuple[float, float] | None:
        if self.c0_r is None:
            return None
        u = self.uncertainty_per_nm or 0.0
        return max(self.c0_per_nm - u, 0.0), self.c0_per_nm + u

    def describe(self) -> str:
        if self.c0_r is None:
            text = HOW_WORDS.get(self.kind, self.kind)
        elif self.kind in AT_ZERO:
            text = f"c0 = 0 ({HOW_WORDS.get(self.kind, self.kind)})"
        else:
            text = (f"c0 = {self.c0_per_nm:.5g} ± {self.uncertainty_per_nm:.2g} 1/nm (c0 r = {self.c0_r:.4g} ± "
                    f"{self.uncertainty_c0_r:.2g}), {HOW_WORDS.get(self.kind, self.kind)}")
        if self.runner_up:
            text += (f" [near a seam: {self.kind} P = {self.probability:.2f}, {self.runner_up} "
                     f"P = {self.runner_up_probability:.2f}]")
        return text


@dataclass(frozen=True)
class BoundaryModel:
    """One boundary of a scene: its kinds, the kind model, the surfaces (by kind; pooled surfaces
    appear under each valued kind they answer for) and its cross-validated summary."""

    what: str
    kinds: KindModel
    surfaces: Mapping[str, Surface]
    cv: Mapping

    def answer(self, values: np.ndarray, radius_nm: np.ndarray, shift=None) -> list[Answer]:
        """Answers at (n, d) input values and radii; shift: the patch edge's factor on c0 r and its
        standard deviation at each (EdgeShift.factor), None for the surfaces at r -> infinity."""
        values = np.atleast_2d(np.asarray(values, dtype=float))
        radius = np.broadcast_to(np.asarray(radius_nm, dtype=float), (len(values),))
        proba = self.kinds.probabilities(values)
        order = np.argsort(-proba, axis=1)
        factor, factor_sd = (np.ones(len(values)), np.zeros(len(values))) if shift is None else shift
        means, sds = {}, {}
        for kind, surface in self.surfaces.items():
            mean, sd = surface.predict(values)
            means[kind] = mean * factor
            sds[kind] = np.hypot(sd * surface.calibration * factor, 1.96 * mean * factor_sd)
        out = []
        for i in range(len(values)):
            best, second = self.kinds.kinds[order[i, 0]], (self.kinds.kinds[order[i, 1]] if proba.shape[1] > 1 else "")
            p = float(proba[i, order[i, 0]])
            near = second if p < SURE and second else ""
            value, u = self._value(best, means, sds, i)
            if value is not None and value <= 0.0 and best not in AT_ZERO and "at_start" in self.kinds.kinds:
                best, value, u = "at_start", 0.0, 0.0  # a surface reaching c0 r = 0: the omega is there at c0 = 0
            elif value is not None and value < 0.0:
                value = 0.0
            if near:
                other, u2 = self._value(second, means, sds, i)
                if value is not None and other is not None:  # the interval spans both pieces
                    lo, hi = min(value - u, other - u2), max(value + u, other + u2)
                    value, u = value, max(hi - value, value - lo)
            out.append(Answer(self.what, best, p, value, u, float(radius[i]), near,
                              float(proba[i, order[i, 1]]) if near else 0.0))
        return out

    @staticmethod
    def _value(kind: str, means, sds, i: int) -> tuple[float | None, float | None]:
        if kind in AT_ZERO:
            return 0.0, 0.0
        if kind in means:
            return float(means[kind][i]), float(sds[kind][i])
        return None, None


@dataclass(frozen=True)
class BoundaryModels:
    """A scene's boundary models: the inputs (groups), their training ranges, the scene's fixed
    parameters (filled where a point leaves them out) and one BoundaryModel per fitted boundary;
    `not_fitted`: boundary -> why (too few events)."""

    inputs: tuple[str, ...]
    training_ranges: Mapping[str, tuple[float, float]]
    fixed: Mapping[str, float]
    models: Mapping[str, BoundaryModel]
    not_fitted: Mapping[str, str]
    meta: Mapping
    shifts: Mapping[str, EdgeShift] = field(default_factory=dict)  # boundary -> the patch edge's shift

    def values(self, frame) -> np.ndarray:
        """(n, d) input values of a frame of physical inputs (budmap.groups.feature_values)."""
        return feature_values(frame, self.inputs, self.fixed)

    def outside(self, values: np.ndarray, slack: float = 0.025) -> list[str]:
        """The inputs whose value lies outside its training range (by more than `slack` of the
        span, as budmap.scan.RANGE_SLACK), at the first row."""
        row = np.atleast_2d(values)[0]
        out = []
        for j, name in enumerate(self.inputs):
            lo, hi = self.training_ranges[name]
            pad = slack * (hi - lo) + 1e-12
            if not lo - pad <= row[j] <= hi + pad:
                out.append(name)
        return out

    def shift(self, what: str, frame) -> tuple[np.ndarray, np.ndarray] | None:
        """The patch edge's factor on a boundary's c0 r and its standard deviation at each row of a
        frame (EdgeShift), None without a shift for it."""
        shift = self.shifts.get(what)
        if shift is None:
            return None
        return shift.factor(feature_values(frame, EDGE_COORDINATES, {"pressure_pN_per_nm2": 0.0, "rigidity_ratio": 1.0,
                                                                    **self.fixed}))

    def past_bound(self, frame) -> np.ndarray:
        """Rows past the measured Laplace bound (budmap.groups.past_laplace_bound): no shape at
        any c0, whatever a kind model says (the rule the classifiers apply first too)."""
        columns = ("pressure_pN_per_nm2", "tension_pN_per_nm", "radius_nm", "kappa_pN_nm", "rigidity_ratio",
                   "gaussian_modulus_step")
        defaults = {"pressure_pN_per_nm2": 0.0, "kappa_pN_nm": 320.0, "rigidity_ratio": 1.0, "gaussian_modulus_step": 0.0}
        n = len(frame)
        get = {c: (frame[c].to_numpy(dtype=float) if c in frame else np.full(n, float(self.fixed.get(c, defaults.get(c,
               np.nan))))) for c in columns}
        return np.asarray(past_laplace_bound(*(get[c] for c in columns)), dtype=bool).reshape(n)

    def answer(self, frame) -> dict[str, list[Answer]]:
        """Every fitted boundary's answers at each row of a frame of physical inputs, at its radius
        (the patch edge's shift included); past the Laplace bound, no omega and no shape at any c0."""
        values = self.values(frame)
        radius = frame["radius_nm"].to_numpy(dtype=float) if "radius_nm" in frame else float(self.fixed["radius_nm"])
        out = {what: model.answer(values, radius, self.shift(what, frame)) for what, model in self.models.items()}
        past = self.past_bound(frame)
        for what, answers in out.items():
            for i in np.flatnonzero(past):
                r = answers[i].radius_nm
                answers[i] = (Answer(what, "no_equilibrium", 1.0, 0.0, 0.0, r) if what == "end"
                              else Answer(what, "none" if what == "onset" else "open", 1.0, None, None, r))
        return out

    def save(self, path: str | Path, arrays: Mapping[str, np.ndarray]) -> None:
        """Write the sidecar (path, <stem>.meta.json) and the arrays (<stem>.npz)."""
        path = Path(path)
        np.savez_compressed(array_path(path), **arrays)
        path.write_text(json.dumps(dict(self.meta), indent=2) + "\n")


def array_path(path: str | Path) -> Path:
    """<stem>.npz beside <stem>.meta.json."""
    path = Path(path)
    return path.with_name(path.name.removesuffix(".meta.json") + ".npz")


def model_arrays(models: Mapping[str, BoundaryModel], shifts: Mapping[str, EdgeShift] | None = None) -> dict[str, np.ndarray]:
    arrays = {}
    for what, shift in (shifts or {}).items():
        arrays |= shift.slope.arrays(f"{what}.edge_shift")
    for what, model in models.items():
        arrays |= model.kinds.arrays(f"{what}.kinds")
        for prefix, surface in _unique_surfaces(what, model.surfaces).items():
            arrays |= surface.arrays(prefix)
    return arrays


def _unique_surfaces(what: str, surfaces: Mapping[str, Surface]) -> dict[str, Surface]:
    """One array prefix per distinct surface (a pooled surface serves several kinds)."""
    out, seen = {}, {}
    for kind, surface in surfaces.items():
        if id(surface) in seen:
            continue
        seen[id(surface)] = f"{what}.surface.{kind}"
        out[seen[id(surface)]] = surface
    return out


def surfaces_meta(what: str, surfaces: Mapping[str, Surface]) -> dict:
    """{kind: {prefix, meta}}: which stored surface answers each valued kind."""
    prefixes, out = {}, {}
    for kind, surface in surfaces.items():
        prefixes.setdefault(id(surface), f"{what}.surface.{kind}")
        out[kind] = {"arrays": prefixes[id(surface)], **surface.meta()}
    return out


def load_boundaries(path: str | Path) -> BoundaryModels:
    """The scene's boundary models from their sidecar (<stem>.meta.json) and arrays (<stem>.npz)."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no boundary models at {path}")
    meta = json.loads(path.read_text())
    if meta.get("kind") != "boundary":
        raise ValueError(f"{path} holds a {meta.get('kind')!r} model; expected 'boundary'")
    with np.load(array_path(path), allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    models = {}
    for what, entry in meta["boundaries"].items():
        kinds = KindModel.load(entry["kinds"], arrays, f"{what}.kinds")
        loaded: dict[str, Surface] = {}
        surfaces = {}
        for kind, s in entry["surfaces"].items():
            if s["arrays"] not in loaded:
                loaded[s["arrays"]] = Surface.load(s, arrays, s["arrays"])
            surfaces[kind] = loaded[s["arrays"]]
        models[what] = BoundaryModel(what, kinds, surfaces, entry.get("cv", {}))
    ranges = {k: (float(v[0]), float(v[1])) for k, v in meta["training_ranges"].items()}
    shifts = {what: EdgeShift(Surface.load(m, arrays, f"{what}.edge_shift"))
              for what, m in meta.get("edge_shifts", {}).items()}
    return BoundaryModels(tuple(meta["inputs"]), ranges, dict(meta.get("fixed", {})), models,
                          dict(meta.get("not_fitted", {})), meta, shifts)
