"""The onset law: a closed form for the omega onset c0 r at rigidity ratio 1 and no pressure,
fitted on the solver's located onsets, and its one-parameter extensions in P / 2L and the
rigidity ratio (budmap.groups.onset_law_c0r; docs/boundary.md).

    OMP_NUM_THREADS=1 PYTHONPATH=workflow/scripts python benchmarks/onset_law.py --results results
    OMP_NUM_THREADS=1 PYTHONPATH=workflow/scripts python benchmarks/onset_law.py --limits --jobs 2

Reads results/{pressure,rigidity}/events.parquet (budmap.events.boundaries). The law is fitted on
the combinations at rigidity ratio 1 and no pressure whose onset is smooth (the pressure scene's
p = 0 combinations), by least squares on the relative error, in three forms with the known
large-L limit c0 r -> 2 sqrt(L) (c0 -> 2 sqrt(tension / kappa), where bending and tension
balance): sqrt(a + 4 L) (one parameter), 2 sqrt(L) - a - b / sqrt(L) and sqrt(4 L + a) - b (two).
Then the extensions, each one parameter on top of the law's, where the law holds (L, or L / delta^q,
from LAW_FROM up): several in P / 2L on the pressure scene's smooth onsets (PRESSURE_FORMS),
law(L / delta^q) on the rigidity scene's. Prints each form's
parameters, median and largest error in percent, and the L range; --limits sweeps the solver at
rigidity ratio 1 and no pressure over L from 0.01 to 2,000 (r = 200 and 500 nm, the onset located
on the traced branches to 1e-4 in c0 r) and prints it beside the law's, which is how the law's
limits at small and large L are checked.
"""

from __future__ import annotations

import argparse
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.optimize import least_squares

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "workflow" / "scripts"))

from budmap import groups  # noqa: E402
from budmap.events import boundaries  # noqa: E402

LAW_FROM = 1.0
"""The extensions are fitted where the law holds: L (over delta^q) from 1 up, the smooth onsets."""

FORMS = {
    "sqrt(a + 4 L)": (lambda p, L: np.sqrt(p[0] + 4.0 * L), [0.5]),
    "2 sqrt(L) - a - b / sqrt(L)": (lambda p, L: 2.0 * np.sqrt(L) - p[0] - p[1] / np.sqrt(L), [0.1, 0.05]),
    "sqrt(4 L + a) - b": (lambda p, L: np.sqrt(4.0 * L + p[0]) - p[1], [0.0, 0.1]),
}


def table(results: Path, scene: str) -> pd.DataFrame:
    b = boundaries(pd.read_parquet(results / scene / "events.parquet"))
    b["L"] = groups.tension_group(b["tension_pN_per_nm"], b["radius_nm"], b["kappa_pN_nm"])
    b["f"] = groups.laplace_fraction(b["pressure_pN_per_nm2"], b["tension_pN_per_nm"], b["radius_nm"])
    return b


def errors(model, y) -> np.ndarray:
    return 100.0 * np.abs(model / y - 1.0)


def describe(name: str, p, e: np.ndarray, L: np.ndarray) -> str:
    return (f"{name:<34} parameters {np.round(p, 4).tolist()}: median {np.median(e):.2f}%, largest {e.max():.2f}% "
            f"over {len(e)} combinations, L {L.min():.3g} to {L.max():.3g}")


def fit_law(results: Path) -> tuple[str, np.ndarray]:
    b = table(results, "pressure")
    bare = b[(b["pressure_pN_per_nm2"] == 0) & (b["rigidity_ratio"] == 1.0)]
    print(f"rigidity ratio 1, no pressure: {len(bare)} combinations, onsets {bare['onset_how'].value_counts().to_dict()}")
    smooth = bare[bare["onset_how"] == "smooth"]
    L, y = smooth["L"].to_numpy(), smooth["onset_c0_r"].to_numpy()
    best = None
    for name, (f, p0) in FORMS.items():
        p = least_squares(lambda p: f(p, L) / y - 1.0, p0).x
        e = errors(f(p, L), y)
        print(describe(name, p, e, L))
        if best is None or np.median(e) < best[2]:
            best = (name, p, np.median(e))
    name, p, _ = best
    coded = groups.onset_law_c0r(L)
    print(describe("budmap.groups.onset_law_c0r", list(groups.ONSET_LAW), errors(coded, y), L))
    none = bare[bare["onset_how"] != "smooth"]
    if len(none):
        print(f"  not smooth ({len(none)}): " + ", ".join(f"L = {l:.3g}: {h}" for l, h in zip(none["L"], none["onset_how"])))
    return name, p


PRESSURE_FORMS = {
    "law(L) (1 - (P / 2L) / f*)": lambda p, L, f: groups.onset_law_c0r(L) * (1.0 - f / p[0]),
    "law(L) (1 - (P / 2L) / f*)^(1/2)": lambda p, L, f: groups.onset_law_c0r(L) * np.sqrt(np.clip(1.0 - f / p[0], 0, None)),
    "law(L (1 - (P / 2L) / f*))": lambda p, L, f: groups.onset_law_c0r(L * np.clip(1.0 - f / p[0], 1e-9, None)),
    "law(L) - c P": lambda p, L, f: groups.onset_law_c0r(L) - p[0] * 2.0 * L * f,
}
"""One-parameter extensions in P / 2L tried (f* or c); none is adopted unless its median is within
the law's target (docs/boundary.md)."""


def fit_extensions(results: Path) -> None:
    b = table(results, "pressure")
    s = b[(b["onset_how"] == "smooth") & (b["rigidity_ratio"] == 1.0) & (b["L"] >= LAW_FROM)]
    L, f, y = s["L"].to_numpy(), s["f"].to_numpy(), s["onset_c0_r"].to_numpy()
    for name, form in PRESSURE_FORMS.items():
        p = least_squares(lambda p: form(p, L, f) / y - 1.0, [0.75]).x
        e = errors(form(p, L, f), y)
        inner = f <= 0.5
        print(describe(name, p, e, L) + f"; P / 2L <= 0.5: median {np.median(e[inner]):.2f}% ({inner.sum()})")
    path = results / "rigidity" / "events.parquet"
    if not path.exists():
        return
    r = table(results, "rigidity")
    r = r[(r["onset_how"] == "smooth") & (r["L"] / r["rigidity_ratio"] ** groups.ONSET_LAW_RIGIDITY >= LAW_FROM)]
    L, d, y = r["L"].to_numpy(), r["rigidity_ratio"].to_numpy(), r["onset_c0_r"].to_numpy()
    q = least_squares(lambda p: groups.onset_law_c0r(L / d ** p[0]) / y - 1.0, [1.0]).x
    e = errors(groups.onset_law_c0r(L / d ** q[0]), y)
    print(describe("law(L / delta^q)", q, e, L) + f", delta {d.min():.3g} to {d.max():.3g}")
    coded = groups.onset_law_c0r(L, rigidity_ratio=d)
    print(describe("  with budmap.groups.ONSET_LAW_RIGIDITY", [groups.ONSET_LAW_RIGIDITY], errors(coded, y), L))


def solver_onset(args) -> dict:
    """The solver's onset c0 r at one L (rigidity ratio 1, no pressure), located on the traced
    branches (budmap.folds.trace_branches, to 1e-4 in c0 r) over c0 r 0 to 2.6 sqrt(L) + 2.5."""
    L, radius = args
    from threadpoolctl import threadpool_limits

    from budmap.folds import trace_branches
    from budmap.params import MembraneParams

    params = MembraneParams(radius_nm=radius, tension_pN_per_nm=L * 320.0 / radius**2)
    top = (2.6 * np.sqrt(L) + 2.5) / radius
    with threadpool_limits(1):
        events = trace_branches(params, np.array([0.0, top]), "balanced", resolve=False).events
    onset = next((e for e in events if e["kind"] == "onset"), None)
    return {"L": L, "radius_nm": radius, "onset_c0_r": np.nan if onset is None else onset["c0_r"],
            "how": "none" if onset is None else onset["how"],
            "tolerance_c0_r": np.nan if onset is None else onset["tolerance_c0_r"]}


def limits(jobs: int) -> None:
    Ls = np.logspace(-2, np.log10(2000.0), 24)
    with ProcessPoolExecutor(jobs) as pool:
        rows = list(pool.map(solver_onset, [(L, r) for r in (200.0, 500.0) for L in Ls]))
    t = pd.DataFrame(rows)
    t["law"] = groups.onset_law_c0r(t["L"])
    t["law_error_percent"] = 100.0 * (t["law"] / t["onset_c0_r"] - 1.0)
    t["onset_over_2_sqrt_L"] = t["onset_c0_r"] / (2.0 * np.sqrt(t["L"]))
    with pd.option_context("display.width", 200, "display.max_rows", 100):
        print(t.round(4).to_string(index=False))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--results", type=Path, default=Path("results"))
    parser.add_argument("--limits", action="store_true", help="sweep the solver over L from 0.01 to 2,000 instead")
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    if args.limits:
        limits(args.jobs)
        return
    fit_law(args.results)
    fit_extensions(args.results)


if __name__ == "__main__":
    main()
