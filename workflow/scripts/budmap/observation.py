"""The observed profile of `budmap infer`: reading a traced profile, the checks that refuse a bad
one before any solve (the error names the bad value as the file has it), and synthetic traces of a
solver contour as a micrograph gives them (cropped, noisy in r and z)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

REQUIRED_COLUMNS = ("r_nm", "z_nm")
MIN_POINTS = 10


class ProfileError(ValueError):
    """The observed profile cannot be used; the message names the problem."""


FLAT_SIGMAS = 3.0
"""A profile less tall than this many sigma (its z range) is indistinguishable from the flat
membrane: it determines no parameter, and no consistent set is claimed from it."""


RESAMPLED_FRACTION = 0.5
"""A profile more than this share of whose points lie on one straight line with two of their four
nearest neighbours (to COLLINEAR_SINE) was resampled along a polyline: its chords are not noise."""
COLLINEAR_SINE = 1e-4
"""|sin| of the angle at a point between two neighbours below which the three are one straight
line: far below noise (sigma / spacing); three points of a smooth contour h apart are off a line
by about h / R, below it only where the radius of curvature R exceeds 10,000 spacings; a CSV rounded
to 1e-4 nm moves it by less than 1e-4 nm / spacing. Coarser rounding hides a resampled line (150
points resampled from 35 clicks and rounded to 1e-3 nm: 78 of them found), so the warning may stay
silent; it does not fire on noise."""


@dataclass(frozen=True)
class Observation:
    r_nm: np.ndarray
    z_nm: np.ndarray
    sigma_nm: float

    @property
    def n(self) -> int:
        return int(self.r_nm.size)

    @property
    def height_nm(self) -> float:
        return float(np.ptp(self.z_nm))

    def flatness(self) -> str:
        """Why this profile is too flat to say anything ("" when it is not)."""
        if self.height_nm >= FLAT_SIGMAS * self.sigma_nm:
            return ""
        text = (f"the profile is {self.height_nm:.3g} nm tall, less than {FLAT_SIGMAS:g} sigma "
                f"({FLAT_SIGMAS * self.sigma_nm:.3g} nm): a flat membrane fits it within the noise")
        if np.ptp(self.r_nm) > 100.0 * max(self.height_nm, 1e-12):
            text += (f" (its r spans {np.ptp(self.r_nm):.4g} nm, over 100 times its height: is z in micrometres? "
                     "give nanometres)")
        return text

    def resampled_polyline(self) -> str:
        """Why this profile looks resampled along a polyline ("" when it does not): most of its
        points lie exactly on one straight line with two of their nearest neighbours, as points
        interpolated between clicked vertices do (three or more to a chord). The chords bias the
        fit (docs/inverse.md: of 38 benchmark polylines, interpolated and then noised, 5 had the
        truth outside the intervals; given as the clicked points, none)."""
        from itertools import combinations

        from scipy.spatial import cKDTree

        pts = np.column_stack([self.r_nm, self.z_nm])
        _, idx = cKDTree(pts).query(pts, k=min(5, self.n))
        straight = np.zeros(self.n, bool)
        for j, k in combinations(range(1, idx.shape[1]), 2):
            a, b = pts[idx[:, j]] - pts, pts[idx[:, k]] - pts
            na, nb = np.hypot(a[:, 0], a[:, 1]), np.hypot(b[:, 0], b[:, 1])
            cross = np.abs(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])
            straight |= (na > 0) & (nb > 0) & (cross <= COLLINEAR_SINE * na * nb)
        count = int(straight.sum())
        if count <= RESAMPLED_FRACTION * self.n:
            return ""
        return (f"{count} of {self.n} points lie on one straight line with two of their nearest neighbours: the "
                "profile looks resampled along a polyline, whose chords bias the fit as no noise does; give the "
                "clicked points themselves")


def read_profile(path: str | Path) -> pd.DataFrame:
    path = Path(path)
    if not path.is_file():
        raise ProfileError(f"profile {path}: file not found")
    try:
        # read as text: a bad cell is then named as the file has it ('nan', '', '1,5')
        return pd.read_csv(path, comment="#", dtype=str, keep_default_na=False)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise ProfileError(f"profile {path}: not a readable CSV ({exc})") from None


def check_profile(frame: pd.DataFrame, sigma_nm: float, where: str = "profile", sigma_given: bool = True) -> Observation:
    """The observed points, or ProfileError naming what is wrong (before any solve): bad cells,
    too few points, negative r, a profile in micrometres or larger than any membrane
    (params.PLAUSIBLE's radius bound), and, where sigma was given (not estimated), one less than 3
    sigma tall or wide, which a flat membrane fits within the noise."""
    if not (isinstance(sigma_nm, (int, float)) and math.isfinite(sigma_nm) and sigma_nm > 0):
        raise ProfileError(f"--sigma-nm must be a finite number > 0, got {sigma_nm!r}")
    missing = [c for c in REQUIRED_COLUMNS if c not in frame.columns]
    if missing:
        raise ProfileError(f"{where}: missing column(s) {missing}; needs r_nm, z_nm (has {list(frame.columns)})")
    values = {}
    for c in REQUIRED_COLUMNS:
        v = pd.to_numeric(frame[c], errors="coerce").to_numpy(dtype=float)
        bad = np.flatnonzero(~np.isfinite(v))
        if bad.size:
            raise ProfileError(f"{where}: column {c} has {bad.size} NaN, inf, empty or non-numeric value(s) "
                               f"(first at row {bad[0]}: {str(frame[c].iloc[bad[0]])!r})")
        values[c] = v
    r, z = values["r_nm"], values["z_nm"]
    if r.size < MIN_POINTS:
        raise ProfileError(f"{where}: {r.size} point(s); at least {MIN_POINTS} are needed")
    neg = np.flatnonzero(r < 0)
    if neg.size:
        raise ProfileError(f"{where}: r_nm must be >= 0 (distance from the axis); {neg.size} negative value(s), "
                           f"first at row {neg[0]}: {frame['r_nm'].iloc[neg[0]]}")
    if np.max(r) < 1.0:
        raise ProfileError(f"{where}: every r_nm is below 1 (max {np.max(r):.3g}): is it in micrometres? "
                           "give nanometres")
    from .params import PLAUSIBLE

    largest = PLAUSIBLE["radius_nm"][1]
    for c, v in (("r_nm", r), ("z_nm", z)):
        if np.max(np.abs(v)) > largest:
            raise ProfileError(f"{where}: {c} reaches {np.max(np.abs(v)):.4g} nm, larger than any membrane patch "
                               f"(up to {largest:g} nm = 100 µm): is it in Ångström or picometres? give nanometres")
    height, width = float(np.ptp(z)), float(np.ptp(r))
    if sigma_given and height < FLAT_SIGMAS * sigma_nm:
        hint = (f"; its r spans {width:.4g} nm, over 100 times its height: is z in micrometres? "
                f"({height:.3g} µm = {1000 * height:.3g} nm)" if width > 100.0 * max(height, 1e-12) else "")
        raise ProfileError(f"{where}: the profile is {height:.3g} nm tall, under {FLAT_SIGMAS:g} sigma "
                           f"({FLAT_SIGMAS * sigma_nm:.3g} nm at --sigma-nm {sigma_nm:g}): a flat membrane fits it "
                           f"within the noise, and it determines no parameter{hint}")
    if sigma_given and width < FLAT_SIGMAS * sigma_nm:
        raise ProfileError(f"{where}: the profile is {width:.3g} nm wide (its r spans that), under {FLAT_SIGMAS:g} "
                           f"sigma ({FLAT_SIGMAS * sigma_nm:.3g} nm at --sigma-nm {sigma_nm:g}): no shape can be told "
                           "from it; is r in micrometres?")
    # any order: the misfit is each point's distance to the solver's contour, as a traced
    # micrograph gives its points (unordered, or clicked from the rim inwards)
    return Observation(r, z, float(sigma_nm))


def synthetic_profile(r_nm: np.ndarray, z_nm: np.ndarray, sigma_nm: float, n_points: int, rng: np.random.Generator,
                      crop_fraction: float = 0.1, skirt_fraction: float = 0.25) -> pd.DataFrame:
    """An observation of a solver contour as a micrograph trace would give it: cropped to where z
    exceeds crop_fraction of the bud height, plus a skirt of skirt_fraction of that arc length,
    n_points equally spaced in arc length, independent N(0, sigma^2) noise on r and z (r
    reflected at the axis, as a trace measures distance from it)."""
    r, z = np.asarray(r_nm, float), np.asarray(z_nm, float)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(r), np.diff(z)))])
    above = np.flatnonzero(z > crop_fraction * z[0])
    end = s[above[-1]] if above.size else s[-1]
    end = min(s[-1], end * (1.0 + skirt_fraction))
    si = np.linspace(0.0, end, n_points)
    ri, zi = np.interp(si, s, r), np.interp(si, s, z)
    ri = np.abs(ri + rng.normal(0.0, sigma_nm, n_points))
    zi = zi + rng.normal(0.0, sigma_nm, n_points)
    return pd.DataFrame({"r_nm": ri, "z_nm": zi})
