"""The answer of `budmap infer`: fit.json (the consistent set's intervals, the best shape and its
branch, or why nothing fits, with the noise the data would need), the set as Parquet, the truth
check and the figure. Reads a finished budmap.inverse.Search; solves nothing."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

if TYPE_CHECKING:
    from .inverse import Search, Solved

PLAUSIBLE_NOISE_FRACTION = 0.1
"""A noise level above this fraction of the profile's height is no noise a trace has: a best fit
that needs more fits nothing, and no set is reported at that noise."""
UNDETERMINED_FRACTION = 0.9
"""An interval over this fraction of its parameter's range: the profile does not determine it."""
EDGE_FRACTION = 0.01
"""A best value within this fraction of the range from either end sits at the range's edge."""


@dataclass
class InverseResult:
    search: Search
    seconds: float
    extra: dict = field(default_factory=dict)

    @property
    def members(self) -> list[Solved]:
        return self.search.consistent

    def to_json(self) -> dict:
        s, sp = self.search, self.search.space
        best = s.best()
        members = self.members
        out = {
            "scene": sp.scene,
            "statistic": (f"chi2 = sum of squared distances from the {s.obs.n} observed points to the solver contour "
                          f"over sigma^2; consistent when chi2 <= the {s.confidence:.0%} quantile of chi-square with "
                          f"{s.dof} degrees of freedom"),
            "sigma_nm": s.obs.sigma_nm,
            "n_points": s.obs.n,
            "resampled_polyline": s.obs.resampled_polyline() or None,  # a warning, or None
            "fit_offset": s.fit_offset,
            "chi2_threshold": s.threshold,
            "ranges": sp.ranges(),
            "fixed": sp.fixed,
            "consistent": bool(members),
            "n_consistent": len(members),
            "n_solved": len(s.solved),
            "n_failed_solves": s.n_failed,
            "n_traces": s.n_traces,
            "phase_seconds": dict(s.phase_seconds),
            "seconds": self.seconds,
        }
        if best is None:
            out |= {"best": None, "intervals": None, "range_fraction": None, "rms_nm": None, "verified": False,
                    "message": "no shape was solved for any proposal: no parameter set in the scene reproduces "
                               "this profile as far as the solver can tell"}
            return out
        where = {n: best.params.as_dict()[n] for n in sp.names}
        out["best_chi2_per_seed"] = self.best_chi2_per_seed()
        out["n_solves"] = s.n_solves
        out |= self.noise_needed(best)
        flat = s.obs.flatness()
        if flat:
            out |= {"best": None, "intervals": None, "range_fraction": None, "closest": where, "consistent": False,
                    "n_consistent": 0, "flat_profile": True, "rms_nm": best.rms_nm, "chi2": best.chi2,
                    "message": f"{flat}: it determines no parameter, and no consistent set is claimed"}
            return out
        info = s.branch_info or {"branch": None}
        branch = info["branch"]
        summary = {"rms_nm": best.rms_nm, "chi2": best.chi2, "label": best.label, "outcome": best.label,
                   "branch": branch, "stable_branch": None if branch is None else branch % 2 == 0,
                   "branch_trace": info, "offset_nm": best.offset_nm,
                   "verified": bool(best.result.converged)}
        if not members:
            seeds = ", ".join(f"{c:.1f}" for c in out["best_chi2_per_seed"].values())
            out |= {"best": None, "intervals": None, "range_fraction": None, "closest": where, **summary,
                    "message": (f"no parameter set in the scene reproduces this profile at sigma {s.obs.sigma_nm:g} nm: "
                                f"the smallest misfit found is rms {best.rms_nm:.3g} nm (chi2 {best.chi2:.1f} against the "
                                f"bound {s.threshold:.1f}; best per seed {seeds}; {s.n_solves} solves) at "
                                + ", ".join(f"{k} = {v:.4g}" for k, v in where.items())
                                + f". The best fit becomes consistent at sigma {out['sigma_consistent_nm']:.3g} nm")}
            return out
        vals = np.array([[m.params.as_dict()[n] for n in sp.names] for m in members])
        lo, hi = vals.min(axis=0), vals.max(axis=0)
        fraction = {n: float((b - a) / (h - l)) for n, a, b, l, h in zip(sp.names, lo, hi, sp.low, sp.high)}
        out |= {"best": where,
                "intervals": {n: [float(a), float(b)] for n, a, b in zip(sp.names, lo, hi)},
                "range_fraction": fraction,
                "not_determined": [n for n in sp.names if fraction[n] >= UNDETERMINED_FRACTION],
                "best_at_range_edge": [n for n, l, h in zip(sp.names, sp.low, sp.high)
                                       if min(where[n] - l, h - where[n]) <= EDGE_FRACTION * (h - l)],
                **summary,
                "labels_in_set": sorted({m.label for m in members}),
                "message": f"{len(members)} solved parameter sets lie within the noise"}
        return out

    def best_chi2_per_seed(self) -> dict[str, float]:
        """The smallest chi2 reached from each seed of the search (Solved.family // 100): a user
        tells "nothing fits" (every seed far off) from "nothing found" (one seed close)."""
        out: dict[int, float] = {}
        for m in self.search.solved:
            seed = m.family // 100
            out[seed] = min(out.get(seed, math.inf), m.chi2)
        return {str(k): float(v) for k, v in sorted(out.items())}

    def noise_needed(self, best: Solved) -> dict:
        """The noise at which the best fit becomes consistent (chi2 scales as 1 / sigma^2, the bound
        does not): sigma x sqrt(chi2 / bound); and the Birge ratio sqrt(chi2 / dof), the factor that
        brings the best fit's reduced chi2 to 1."""
        s = self.search
        birge = math.sqrt(max(best.chi2, 0.0) / s.dof)
        return {"sigma_consistent_nm": float(s.obs.sigma_nm * math.sqrt(max(best.chi2, 0.0) / s.threshold)),
                "birge_ratio": float(birge), "profile_height_nm": s.obs.height_nm,
                "noise_plausible": bool(s.obs.sigma_nm * birge <= PLAUSIBLE_NOISE_FRACTION * s.obs.height_nm)}

    def set_frame(self) -> pd.DataFrame:
        """The consistent set: one row per solved, checked parameter set."""
        s, sp = self.search, self.search.space
        rows = []
        for m in self.members:
            d = m.params.as_dict()
            keep = (m.r_nm <= s.obs.r_nm.max() * 1.2 + 5 * s.obs.sigma_nm)
            last = int(np.flatnonzero(keep)[-1]) if keep.any() else len(m.r_nm) - 1
            r, z = _resampled(m.r_nm[: last + 1], m.z_nm[: last + 1] + m.offset_nm, 200)
            rows.append({**{n: d[n] for n in sp.names}, "chi2": m.chi2, "rms_nm": m.rms_nm, "label": m.label,
                         "seed_branch": m.branch, "offset_nm": m.offset_nm,
                         "source": m.source, "r_nm": r.tolist(), "z_nm": z.tolist()})
        cols = list(sp.names) + ["chi2", "rms_nm", "label", "seed_branch", "offset_nm", "source", "r_nm", "z_nm"]
        return pd.DataFrame(rows, columns=cols)


def _resampled(r, z, n):
    from .shapes import arc_length_profile

    return arc_length_profile(np.asarray(r), np.asarray(z), n)


def truth_check(fit: dict, truth: dict | None) -> dict | None:
    """Per free parameter: whether the truth lies inside the reported interval."""
    if truth is None or not fit.get("intervals"):
        return None
    return {n: bool(lo <= truth[n] <= hi) for n, (lo, hi) in fit["intervals"].items() if n in truth}


def write_outputs(result: InverseResult, out: str | Path, set_out=None, figure=None, truth: dict | None = None,
                  profile_name: str = "", note: str = "") -> dict:
    """fit.json (and the set's Parquet and the figure when asked); returns the fit dictionary.
    note: how the sigma searched at was chosen, where it is not the one given (fit["sigma_note"])."""
    fit = result.to_json()
    if note:
        fit["sigma_note"] = note
    if truth is not None:
        fit["truth"] = truth
        fit["truth_inside"] = truth_check(fit, truth)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(fit, indent=2, allow_nan=False, default=float) + "\n")
    if set_out is not None:
        Path(set_out).parent.mkdir(parents=True, exist_ok=True)
        result.set_frame().to_parquet(set_out, index=False)
    if figure is not None:
        from .plots.inverse import plot_fit

        plot_fit(result, fit, figure, truth, profile_name)
    return fit
