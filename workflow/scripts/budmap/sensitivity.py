"""Which parameters drive the omega boundary: Sobol' indices on the trained classifiers.

Two quantities per classifier, each with first-order and total Sobol' indices (the estimators
of scipy.stats.sobol_indices, Saltelli 2010 first order and Jansen total, on scrambled Sobol'
base samples from scipy.stats.qmc; written out here so that the 95% percentile bootstrap over
the same evaluations is one vectorised resampling instead of scipy's, 14 s per table):

- `omega_probability`: P(omega) over c0 and the varied parameters, each uniform on its range;
- `onset_c0_per_nm`: the lowest c0 of the scene's grid at which P(omega) reaches the threshold,
  over the varied parameters; a line that never reaches it counts as onset at the grid's top
  c0 (censored: the table gives the share of such lines).

First order: the share of the output's variance that the parameter explains alone; total: with
all its interactions. A parameter whose total index is near 0 can be fixed in a new scene. The
indices describe the surrogate, not the solver: they are as good as the classifier.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd
from scipy.stats import qmc

from budmap.adaptive import line_frame, omega_probability
from budmap.config import Scene

N_PROBABILITY = 2**12
"""Base samples for P(omega): 4096 x (d + 2) classifier evaluations."""

N_ONSET = 2**10
"""Base samples for the onset: 1024 x (d + 2) c0 lines of the scene's grid."""

COLUMNS = (
    "quantity", "model", "parameter", "first_order", "first_order_low", "first_order_high",
    "total", "total_low", "total_high", "n_base", "censored_fraction",
)


ONSET_CHUNK = 8
"""Grid points per pass of the onset scan."""


def onset(scene: Scene, varied: pd.DataFrame, model, threshold: float) -> tuple[np.ndarray, np.ndarray]:
    """Lowest c0 of the grid where P(omega) >= threshold, per combination (the grid's top if
    none), and whether none reached it.

    The lines are scanned up the grid ONSET_CHUNK points at a time, and a line leaves the scan
    with the first pass in which it reaches the threshold: the onsets of evaluating every grid
    point (tests/test_adaptive.py), from about half the model calls, which are nearly all of the
    cost (XGBoost took 40 of the pressure scene's 43 s on every point)."""
    c0 = scene.c0_per_nm.grid()
    first = np.full(len(varied), -1)
    scanning = np.arange(len(varied))
    for start in range(0, len(c0), ONSET_CHUNK):
        if not scanning.size:
            break
        steps = c0[start : start + ONSET_CHUNK]
        frame = line_frame(scene, varied.iloc[scanning], steps)
        above = omega_probability(model, frame).reshape(len(scanning), len(steps)) >= threshold
        reached = above.any(axis=1)
        first[scanning[reached]] = start + above[reached].argmax(axis=1)
        scanning = scanning[~reached]
    none = first < 0
    return np.where(none, c0[-1], c0[np.maximum(first, 0)]), none


def _estimate(f_a: np.ndarray, f_b: np.ndarray, f_ab: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """First-order (Saltelli 2010) and total (Jansen) indices over the last axis (the samples):
    f_a, f_b (..., n), f_ab (d, ..., n) -> (d, ...) each."""
    var = np.var(np.concatenate([f_a, f_b], axis=-1), axis=-1)
    first = np.mean(f_b * (f_ab - f_a), axis=-1) / var
    total = 0.5 * np.mean((f_a - f_ab) ** 2, axis=-1) / var
    return first, total


def sobol_table(func, names: Sequence[str], bounds: Sequence[tuple[float, float]], n: int, seed: int,
                n_boot: int = 200) -> pd.DataFrame:
    """First-order and total indices of a scalar func(x: (d, n)) -> (n,) over independent
    uniform inputs on `bounds`, with 95% percentile-bootstrap intervals (resampled base rows).
    n: base samples, a power of 2; func is evaluated at n (d + 2) points."""
    d = len(names)
    if n < 2 or n & (n - 1):
        raise ValueError(f"n must be a power of 2, got {n}")
    rng = np.random.default_rng(seed)
    lo, hi = np.array(bounds, dtype=float).T
    u = qmc.Sobol(d=2 * d, scramble=True, rng=rng).random(n)
    a, b = lo + u[:, :d] * (hi - lo), lo + u[:, d:] * (hi - lo)
    ab = np.repeat(a[None], d, axis=0)
    for i in range(d):
        ab[i, :, i] = b[:, i]
    values = np.asarray(func(np.vstack([a, b, ab.reshape(d * n, d)]).T), dtype=float)
    if not np.isfinite(values).all():
        raise ValueError("the function returned non-finite values")
    # Centred: the indices do not change when a constant is added, but the first-order
    # estimator's variance grows with the output's mean squared (a probability near 0.3 over
    # most of the space gave 95% intervals of -1.3 to 1.6 on the smoke run's classifier).
    values = values - values[: 2 * n].mean()
    f_a, f_b, f_ab = values[:n], values[n : 2 * n], values[2 * n :].reshape(d, n)
    with np.errstate(invalid="ignore", divide="ignore"):  # a constant output has no variance: NaN indices
        first, total = _estimate(f_a, f_b, f_ab)
        rows = rng.integers(0, n, size=(n_boot, n))
        boot_first, boot_total = _estimate(f_a[rows], f_b[rows], f_ab[:, rows])
    low_f, high_f = np.percentile(boot_first, [2.5, 97.5], axis=1)
    low_t, high_t = np.percentile(boot_total, [2.5, 97.5], axis=1)
    return pd.DataFrame(
        {
            "parameter": list(names),
            "first_order": first,
            "first_order_low": low_f,
            "first_order_high": high_f,
            "total": total,
            "total_low": low_t,
            "total_high": high_t,
            "n_base": n,
        }
    )


def scene_sensitivity(scene: Scene, models: Sequence, threshold: float = 0.5, seed: int = 0,
                      n_probability: int = N_PROBABILITY, n_onset: int = N_ONSET) -> pd.DataFrame:
    """The sensitivity table of a scene's classifiers (columns COLUMNS, one row per quantity x
    model x parameter)."""
    features = list(scene.features)
    ranges = {"c0_per_nm": scene.c0_per_nm, **scene.vary}
    tables = []
    for model in models:
        def probability(x, model=model):
            return omega_probability(model, pd.DataFrame(dict(zip(features, x))))

        t = sobol_table(probability, features, [(ranges[f].min, ranges[f].max) for f in features], n_probability, seed)
        tables.append(t.assign(quantity="omega_probability", model=model.name, censored_fraction=np.nan))
        censored = []

        def onset_c0(x, model=model):
            values, none = onset(scene, pd.DataFrame(dict(zip(scene.vary, x))), model, threshold)
            censored.append(none)
            return values

        varied = list(scene.vary)
        t = sobol_table(onset_c0, varied, [(r.min, r.max) for r in scene.vary.values()], n_onset, seed)
        tables.append(t.assign(quantity="onset_c0_per_nm", model=model.name,
                               censored_fraction=float(np.concatenate(censored).mean())))
    return pd.concat(tables, ignore_index=True)[list(COLUMNS)]
