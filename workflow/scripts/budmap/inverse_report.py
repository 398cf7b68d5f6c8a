"""The answer of `budmap infer`: fit.json (the consistent set's intervals and why each ends, the best
shape and its branch, the far field, or why nothing fits, with the noise the data would need; both
searches where there were two), the console's lines (from fit.json alone, so that the two never
disagree), the set as Parquet, the truth check and the figure.

Plain data in: budmap.inverse builds an InverseResult of the records below (numbers, arrays and
strings; no solver object) and this module solves nothing and imports nothing of the search.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

PLAUSIBLE_NOISE_FRACTION = 0.1
"""A noise level above this fraction of the profile's height is no noise a trace has: a best fit
that needs more fits nothing, and no set is reported at that noise."""
UNDETERMINED_FRACTION = 0.9
"""An interval over this fraction of its parameter's range: the profile does not determine it."""
EDGE_FRACTION = 1e-3
"""A best value within this fraction of the range from either end sits at the range's edge (the
least squares stops on a face of the box; 1% called a radius of 28.7 nm "at the range's edge"
of 25-500 nm)."""
END_WORDS = {
    "region": "the noise",
    "range": "the range",
    "no_shape": "its branch ends",
    "budget": "the budget",
}
"""Why a consistent set's interval ends where it does (budmap.inverse_explore.WalkEnd.reason), as
the console says it: the noise bounds it; the scene's range; no solver shape on its branch
beyond (a fold, or the neck closing: the set may go on along another branch); the walk's solves
ran out inside the noise (the set may extend beyond)."""


@dataclass(frozen=True)
class Member:
    """A checked solver shape as the answer needs it: its free parameters, its misfit, the shape."""

    values: dict[str, float]
    chi2: float
    rms_nm: float
    label: str
    seed: int  # the index of the seed whose trace its warm starts descend from
    seed_branch: int  # the branch of that trace
    offset_nm: float
    source: str
    r_nm: np.ndarray  # the contour, pole to the clamped edge (nm)
    z_nm: np.ndarray
    distance_sigma: np.ndarray  # each observed point's signed distance to it, over sigma


@dataclass(frozen=True)
class SearchRecord:
    """What one search found at one noise level."""

    sigma_nm: float
    why: str  # "given", "auto" (a first search at 1 nm for --sigma-nm auto), "needed" (the Birge noise)
    threshold: float
    members: list[Member]  # the consistent set
    best: Member | None
    best_chi2_per_seed: dict[str, float]
    n_solved: int  # checked shapes scored (traces, least squares, walks, samples)
    n_solves: int  # warm-started solves (least squares, walks, samples)
    n_failed: int
    n_traces: int
    solves: dict[str, dict[str, int]]  # phase -> solver status -> count (every solve, traces' grid points too)
    phase_seconds: dict[str, float]
    phase_cpu_seconds: dict[str, float]
    seconds: float
    reused: int = 0  # shapes solved by an earlier search, scored again at this noise
    interval_ends: dict[str, list[str]] | None = None  # parameter -> [low, high] end reasons (END_WORDS)


@dataclass(frozen=True)
class SceneBox:
    """A scene's free parameters with their ranges, and the fixed ones: what a result reports."""

    name: str
    names: tuple[str, ...]
    low: np.ndarray
    high: np.ndarray
    fixed: dict[str, float]

    def ranges(self) -> dict[str, list[float]]:
        return {n: [float(lo), float(hi)] for n, lo, hi in zip(self.names, self.low, self.high)}


@dataclass(frozen=True)
class Observed:
    r_nm: np.ndarray
    z_nm: np.ndarray
    dof: int
    fit_offset: bool
    height_nm: float
    flatness: str  # why it is too flat ("" when it is not)
    resampled_polyline: str  # the warning ("" when none)

    @property
    def n(self) -> int:
        return int(self.r_nm.size)


@dataclass
class InverseResult:
    """Every search of one `budmap infer`; the last is the one answered (its set and intervals)."""

    scene: SceneBox
    observed: Observed
    searches: list[SearchRecord]
    confidence: float
    branch_info: dict | None = None  # budmap.inverse.Search.locate_branch's, for the best shape
    far_field: dict | None = None  # budmap.inverse.far_field's, for the best shape
    note: str = ""  # how the noise answered at was chosen, where it is not the one given
    plausible_noise: bool = True  # False: the best fit would need an implausible noise; no set then
    seconds: float = 0.0  # the searches' (the CLI replaces it by the whole command's)
    extra: dict = field(default_factory=dict)

    @property
    def reported(self) -> SearchRecord:
        return self.searches[-1]

    @property
    def members(self) -> list[Member]:
        return self.reported.members if self.plausible_noise and not self.observed.flatness else []

    def to_json(self) -> dict:
        rec, sc, ob = self.reported, self.scene, self.observed
        best = rec.best
        members = self.members
        out = {
            "scene": sc.name,
            "statistic": (f"chi2 = sum of squared distances from the {ob.n} observed points to the solver contour "
                          f"over sigma^2; consistent when chi2 <= the {self.confidence:.0%} quantile of chi-square "
                          f"with {ob.dof} degrees of freedom"),
            "sigma_nm": rec.sigma_nm,
            "sigma_given_nm": self.searches[0].sigma_nm if self.searches[0].why == "given" else None,
            "n_points": ob.n,
            "resampled_polyline": ob.resampled_polyline or None,  # a warning, or None
            "fit_offset": ob.fit_offset,
            "chi2_threshold": rec.threshold,
            "ranges": sc.ranges(),
            "fixed": sc.fixed,
            "consistent": bool(members),
            "n_consistent": len(members),
            "n_solved": rec.n_solved,
            "n_solves": rec.n_solves,
            "n_failed_solves": rec.n_failed,
            "n_traces": rec.n_traces,
            "solves": rec.solves,
            "phase_seconds": dict(rec.phase_seconds),
            "phase_cpu_seconds": dict(rec.phase_cpu_seconds),
            "searches": [_search_summary(s, ob.dof) for s in self.searches],
            "seconds": self.seconds,
        }
        if self.note:
            out["sigma_note"] = self.note
        if best is None:
            out |= {"best": None, "intervals": None, "range_fraction": None, "rms_nm": None, "verified": False,
                    "message": "no shape was solved for any proposal: no parameter set in the scene reproduces "
                               "this profile as far as the solver can tell"}
            return out
        where = dict(best.values)
        out["best_chi2_per_seed"] = rec.best_chi2_per_seed
        out |= self.noise_needed(best, rec.sigma_nm)
        info = self.branch_info or {"branch": None, "located": False}
        summary = {"rms_nm": best.rms_nm, "chi2": best.chi2, "label": best.label, "outcome": best.label,
                   "branch": info["branch"], "branch_located": bool(info.get("located")),
                   "stable_branch": None if info["branch"] is None else info["branch"] % 2 == 0,
                   "branch_trace": info, "offset_nm": best.offset_nm, "far_field": self.far_field,
                   "verified": True}
        if ob.flatness:
            return out | {"best": None, "intervals": None, "range_fraction": None, "closest": where,
                          "consistent": False, "n_consistent": 0, "flat_profile": True, "rms_nm": best.rms_nm,
                          "chi2": best.chi2,
                          "message": f"{ob.flatness}: it determines no parameter, and no consistent set is claimed"}
        if not members:
            seeds = ", ".join(f"{c:.1f}" for c in rec.best_chi2_per_seed.values())
            if not self.plausible_noise:
                message = (f"no fit at a plausible noise: the best fit found would need sigma "
                           f"{out['birge_ratio'] * rec.sigma_nm:.3g} nm, over {PLAUSIBLE_NOISE_FRACTION:.0%} of the "
                           f"profile's height ({ob.height_nm:.4g} nm): as far as the search found, no parameter set of "
                           "the scene makes this shape (a particle outside the scene's ranges, or a shape the scene's "
                           f"physics does not hold); the smallest misfit found is rms {best.rms_nm:.3g} nm")
            else:
                message = (f"no parameter set in the scene reproduces this profile at sigma {rec.sigma_nm:.3g} nm: "
                           f"the smallest misfit found is rms {best.rms_nm:.3g} nm (chi2 {best.chi2:.1f} against the "
                           f"bound {rec.threshold:.1f}; best per seed {seeds}; {rec.n_solves} solves) at "
                           + ", ".join(f"{k} = {v:.4g}" for k, v in where.items())
                           + f". The best fit becomes consistent at sigma {out['sigma_consistent_nm']:.3g} nm")
            return out | {"best": None, "intervals": None, "range_fraction": None, "closest": where, **summary,
                          "message": message}
        vals = np.array([[m.values[n] for n in sc.names] for m in members])
        lo, hi = vals.min(axis=0), vals.max(axis=0)
        fraction = {n: float((b - a) / (h - l)) for n, a, b, l, h in zip(sc.names, lo, hi, sc.low, sc.high)}
        ends = rec.interval_ends or {}
        out |= {"best": where,
                "intervals": {n: [float(a), float(b)] for n, a, b in zip(sc.names, lo, hi)},
                "range_fraction": fraction,
                "not_determined": [n for n in sc.names if fraction[n] >= UNDETERMINED_FRACTION],
                "best_at_range_edge": [n for n, l, h in zip(sc.names, sc.low, sc.high)
                                       if min(where[n] - l, h - where[n]) <= EDGE_FRACTION * (h - l)],
                "interval_ends": ends,
                "may_extend": [n for n in sc.names if "budget" in ends.get(n, ())],
                **summary,
                "labels_in_set": sorted({m.label for m in members}),
                "message": f"{len(members)} solved parameter sets lie within the noise at sigma {rec.sigma_nm:.3g} nm"}
        return out

    def noise_needed(self, best: Member, sigma_nm: float) -> dict:
        """The noise at which the best fit becomes consistent (chi2 scales as 1 / sigma^2, the bound
        does not): sigma x sqrt(chi2 / bound); and the Birge ratio sqrt(chi2 / dof), the factor that
        brings the best fit's reduced chi2 to 1."""
        rec, ob = self.reported, self.observed
        birge = math.sqrt(max(best.chi2, 0.0) / ob.dof)
        return {"sigma_consistent_nm": float(sigma_nm * math.sqrt(max(best.chi2, 0.0) / rec.threshold)),
                "birge_ratio": float(birge), "profile_height_nm": ob.height_nm,
                "noise_plausible": bool(sigma_nm * birge <= PLAUSIBLE_NOISE_FRACTION * ob.height_nm)}

    def set_frame(self) -> pd.DataFrame:
        """The consistent set: one row per solved, checked parameter set."""
        names, ob = self.scene.names, self.observed
        rows = []
        for m in self.members:
            keep = m.r_nm <= ob.r_nm.max() * 1.2 + 5 * self.reported.sigma_nm
            last = int(np.flatnonzero(keep)[-1]) if keep.any() else len(m.r_nm) - 1
            r, z = _resampled(m.r_nm[: last + 1], m.z_nm[: last + 1] + m.offset_nm, 200)
            rows.append({**{n: m.values[n] for n in names}, "chi2": m.chi2, "rms_nm": m.rms_nm, "label": m.label,
                         "seed_branch": m.seed_branch, "offset_nm": m.offset_nm,
                         "source": m.source, "r_nm": r.tolist(), "z_nm": z.tolist()})
        cols = list(names) + ["chi2", "rms_nm", "label", "seed_branch", "offset_nm", "source", "r_nm", "z_nm"]
        return pd.DataFrame(rows, columns=cols)


def _search_summary(rec: SearchRecord, dof: int) -> dict:
    """One search's line in fit.json's `searches`: its noise, the Birge ratio of its best fit
    there, the set's size, its solves and seconds."""
    best = rec.best
    return {"sigma_nm": rec.sigma_nm, "why": rec.why, "chi2_threshold": rec.threshold,
            "best_chi2": None if best is None else best.chi2,
            "birge_ratio": None if best is None else math.sqrt(max(best.chi2, 0.0) / dof),
            "n_consistent": len(rec.members), "n_solved": rec.n_solved, "reused": rec.reused,
            "n_solves": rec.n_solves, "n_failed_solves": rec.n_failed, "n_traces": rec.n_traces,
            "solves": rec.solves, "phase_cpu_seconds": rec.phase_cpu_seconds, "seconds": rec.seconds}


def _resampled(r, z, n):
    from .shapes import arc_length_profile

    return arc_length_profile(np.asarray(r), np.asarray(z), n)


def truth_check(fit: dict, truth: dict | None) -> dict | None:
    """Per free parameter: whether the truth lies inside the reported interval."""
    if truth is None or not fit.get("intervals"):
        return None
    return {n: bool(lo <= truth[n] <= hi) for n, (lo, hi) in fit["intervals"].items() if n in truth}


def console_lines(fit: dict, truth: dict | None = None, truth_path: str = "") -> list[str]:
    """What `budmap infer` prints, from fit.json alone: every number it states is fit.json's, in
    the same words wherever it appears (tests/test_inverse.py checks each against the file)."""
    lines = []
    if fit.get("resampled_polyline"):
        lines.append(f"warning: {fit['resampled_polyline']} (docs/inverse.md)")
    searches = fit["searches"]
    first = searches[0]
    if len(searches) > 1 or not fit.get("noise_plausible", True):
        if first["why"] == "given" and first["n_consistent"] == 0 and first["best_chi2"] is not None:
            lines.append(f"at the given sigma {first['sigma_nm']:.3g} nm: no consistent parameter set (best chi2 "
                         f"{first['best_chi2']:.1f} against the bound {first['chi2_threshold']:.1f}; the Birge ratio "
                         f"{first['birge_ratio']:.3g}); {first['seconds']:.1f} s")
    if fit.get("sigma_note"):
        lines.append(fit["sigma_note"] + ":")
    if fit["consistent"]:
        lines.append(f"{fit['n_consistent']} consistent parameter set(s) at sigma {fit['sigma_nm']:.3g} nm; best rms "
                     f"{fit['rms_nm']:.3g} nm ({fit['label']}, {branch_words(fit)})")
        ends = fit.get("interval_ends") or {}
        for name, (lo, hi) in fit["intervals"].items():
            edge = " (at the range's edge)" if name in fit["best_at_range_edge"] else ""
            if name in fit["not_determined"]:
                lines.append(f"  {name}: not determined by this profile (the set spans [{lo:.5g}, {hi:.5g}], "
                             f"{fit['range_fraction'][name]:.0%} of the range); best {fit['best'][name]:.5g}{edge}")
            else:
                lines.append(f"  {name}: best {fit['best'][name]:.5g}{edge}, [{lo:.5g}, {hi:.5g}] "
                             f"({fit['range_fraction'][name]:.2f} of the range)"
                             + (f"; ends: {' / '.join(END_WORDS[e] for e in ends[name])}" if name in ends else ""))
            beyond = [side for side, why in zip(("below", "above"), ends.get(name, ())) if why == "budget"]
            if beyond:
                lines.append(f"    the set may extend beyond: {' and '.join(beyond)} this interval (its walks' "
                             "solves ran out inside the noise)")
        if any("no_shape" in e for e in ends.values()):
            lines.append("  (an end where 'its branch ends': no solver shape on that branch beyond, at a fold or where "
                         "the neck closes; the set may go on along another branch)")
    else:
        lines.append(fit["message"])
    far = fit.get("far_field")
    if far and far.get("message"):
        lines.append(far["message"])
    if fit.get("truth_inside") is not None:
        inside = fit["truth_inside"]
        lines.append(f"truth ({truth_path}): inside the intervals for {sum(inside.values())} of {len(inside)} "
                     "parameter(s)" + "".join(f"; {n} = {truth[n]:.5g} {'inside' if ok else 'OUTSIDE'}"
                                              for n, ok in inside.items()))
    elif truth is not None:
        lines.append(f"truth ({truth_path}): no intervals to check it against")
    lines.append(f"{fit['seconds']:.1f} s in all")
    return lines


def branch_words(fit: dict) -> str:
    """The best shape's branch, always stated: the one a trace at its own parameters found it on
    (branch_trace), else the branch of the seed trace its warm starts came from, saying so."""
    if fit.get("branch_located"):
        return f"branch {fit['branch']}"
    return (f"branch {fit['branch']} of the trace it was reached from; a trace at its own parameters did not "
            "find it again")


def write_outputs(result: InverseResult, out: str | Path, set_out=None, figure=None, truth: dict | None = None,
                  profile_name: str = "", seconds: float | None = None) -> dict:
    """The figure and the set's Parquet when asked, then fit.json (last: `seconds`, when given, is
    the whole command's, figure included); returns the fit dictionary."""
    fit = result.to_json()
    if truth is not None:
        fit["truth"] = truth
        fit["truth_inside"] = truth_check(fit, truth)
    if figure is not None:
        from .plots.inverse import plot_fit

        plot_fit(result, fit, figure, truth, profile_name)
    if set_out is not None:
        Path(set_out).parent.mkdir(parents=True, exist_ok=True)
        result.set_frame().to_parquet(set_out, index=False)
    if seconds is not None:
        fit["seconds"] = seconds() if callable(seconds) else seconds
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(fit, indent=2, allow_nan=False, default=float) + "\n")
    return fit
