"""Whole-run tiers, speed against accuracy: each tier's wall time on a fresh clone, and what its
models answer, scored against a reference run's solver truth (never against the tier's own).

    python benchmarks/tiers.py --run draft=config/draft.yaml default= --reference default \
        --jobs 2 --workdir /tmp/tiers --out resources/tier_benchmark.csv

--run NAME=CONFIG clones this repository's HEAD into WORKDIR/NAME, runs
`snakemake -j JOBS [--configfile CONFIG]` there (CONFIG empty: config/config.yaml alone) with this
interpreter's environment, and times it; --results NAME=DIR scores a run made earlier (its wall
time unknown). Tiers run one after another, so their times are side by side on one machine.
Each tier's models are scored on --reference's run, per scene:

- agreement: the classifier `budmap predict` puts first (budmap.scan.best_classifier), on the
  reference's truth slices: its most probable outcome against the solver's over every point with
  a physical outcome, and hill/omega in the omega boundary's band (budmap.truth.slice_scores);
- shape error: the served regressor's (regressor_scaled) mean absolute error in nm over the
  reference's truth-slice shapes (every converged primary point);
- onset error: |classifier onset - solver onset| on the reference dataset's combinations (the
  paper's, on the reference's c0 grid), in steps of that grid: median, and the share within one
  step (a combination where one finds an onset and the other none counts as outside).

Prints one row per tier and scene, then a markdown table with the scenes side by side (pressure /
rigidity, the README's), and writes the rows to --out (the report's tier figure reads it).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "workflow" / "scripts"))

from budmap import scan  # noqa: E402
from budmap.models.features import OutsideTrainingRange  # noqa: E402
from budmap.models.io import load_regressor  # noqa: E402
from budmap.models.portable import outcome_probabilities  # noqa: E402
from budmap.truth import read_slice, slice_scores  # noqa: E402
from extrapolation import _classifiers  # noqa: E402  (the ranking the workflow and predict use)

SCENES = ("pressure", "rigidity")
REGRESSOR = "regressor_scaled.pt"


def _pairs(items: list[str], flag: str) -> dict[str, str]:
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise SystemExit(f"{flag} {item!r}: expected NAME=VALUE")
        out[name] = value
    return out


def run_tier(name: str, configfile: str, workdir: Path, jobs: int) -> tuple[Path, float]:
    """Clone HEAD into workdir/name, run the workflow there, return (results dir, wall seconds)."""
    clone = workdir / name
    if clone.exists():
        raise SystemExit(f"{clone} exists: pick an empty --workdir")
    subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True)
    command = ["snakemake", "-j", str(jobs)] + (["--configfile", configfile] if configfile else [])
    env = os.environ | {"PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}"}
    start = time.perf_counter()
    with open(workdir / f"{name}.log", "w") as log:
        subprocess.run(command, cwd=clone, env=env, stdout=log, stderr=subprocess.STDOUT, check=True)
    return clone / "results", time.perf_counter() - start


def best_classifier(results: Path, scene: str):
    """The classifier predict serves first: highest test omega average precision."""
    return _classifiers(results / scene / "models", results / scene / "metrics")[0][1]


def shape_error_nm(results: Path, scene: str, truth: pd.DataFrame) -> float | None:
    """Mean |predicted - solved| coordinate (nm) over the truth slice's converged primary shapes."""
    path = results / scene / "models" / REGRESSOR
    if not path.exists():
        return None
    rows = truth[truth["primary"].astype(bool) & truth["converged"].astype(bool)].reset_index(drop=True)
    r_pred, z_pred = load_regressor(path).predict_profiles(rows)
    r_true, z_true = np.stack(rows["r_nm"].to_numpy()), np.stack(rows["z_nm"].to_numpy())
    return float(np.mean(np.abs(np.concatenate([r_pred - r_true, z_pred - z_true], axis=1))))


def onset_steps(model, dataset: pd.DataFrame) -> np.ndarray:
    """|classifier - solver| omega onset per combination, in c0 steps (inf: only one finds it)."""
    out = []
    for _, rows in dataset.groupby("combo_id", sort=True):
        rows = scan.primary_rows(rows)
        c0 = rows["c0_per_nm"].to_numpy(dtype=float)
        step = float(np.median(np.diff(c0)))
        solver = scan.solver_onset(rows).onset_per_nm
        own = scan.classifier_onset(c0, outcome_probabilities(model, rows)).c0_per_nm
        if solver is None and own is None:
            out.append(0.0)
        elif solver is None or own is None:
            out.append(np.inf)
        else:
            out.append(abs(own - solver) / step)
    return np.asarray(out)


def score(results: Path, reference: Path, scene: str) -> dict:
    model = best_classifier(results, scene)
    truth = read_slice(reference / scene / "truth_slice.parquet")
    agreement = json.loads((reference / scene / "metrics" / "truth_slice_agreement.json").read_text())
    slice_ = slice_scores(truth, outcome_probabilities(model, truth), agreement["threshold"], agreement["band_steps"])
    steps = onset_steps(model, pd.read_parquet(reference / scene / "dataset.parquet"))
    return {
        "scene": scene,
        "classifier": model.name,
        "agreement_physical": slice_["overall_outcome"],
        "agreement_band": slice_["band"],
        "shape_error_nm": shape_error_nm(results, scene, truth),
        "onset_steps_median": float(np.median(steps)),
        "onset_within_1_step": float(np.mean(steps <= 1.0)),
        "combinations": int(len(steps)),
    }


def markdown(table: pd.DataFrame) -> str:
    """One row per tier, the scenes side by side (pressure / rigidity): the README's table."""
    def both(rows, column, fmt):
        return " / ".join(fmt(v) for v in rows.sort_values("scene")[column])

    def percent(v):
        return f"{100 * v:.1f}%"

    lines = ["| tier | wall (s) | agreement, physical | agreement, band | shape error (nm) | onsets within 1 step |",
             "|:--|--:|--:|--:|--:|--:|"]
    for tier, rows in table.groupby("tier", sort=False):
        wall = rows["wall_s"].iloc[0]
        lines.append(f"| {tier} | {'?' if not np.isfinite(wall) else f'{wall:.0f}'} | "
                     f"{both(rows, 'agreement_physical', percent)} | {both(rows, 'agreement_band', percent)} | "
                     f"{both(rows, 'shape_error_nm', lambda v: f'{v:.2f}')} | "
                     f"{both(rows, 'onset_within_1_step', percent)} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--run", nargs="*", default=[], metavar="NAME=CONFIG", help="tiers to run on fresh clones")
    parser.add_argument("--results", nargs="*", default=[], metavar="NAME=DIR", help="tiers already run")
    parser.add_argument("--reference", required=True, help="the tier whose solver truth scores every tier")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--workdir", type=Path, default=Path("/tmp/budmap-tiers"))
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    # the paper's combinations past the Laplace bound lie outside the trained ranges by design
    warnings.simplefilter("ignore", OutsideTrainingRange)
    runs, done = _pairs(args.run, "--run"), _pairs(args.results, "--results")
    tiers: dict[str, tuple[Path, float]] = {name: (Path(d), np.nan) for name, d in done.items()}
    if runs:
        args.workdir.mkdir(parents=True, exist_ok=True)
    for name, configfile in runs.items():
        tiers[name] = run_tier(name, configfile, args.workdir, args.jobs)
        print(f"{name}: {tiers[name][1]:.0f} s", flush=True)
    if args.reference not in tiers:
        raise SystemExit(f"--reference {args.reference!r} is none of the tiers {sorted(tiers)}")
    reference = tiers[args.reference][0]
    rows = [{"tier": name, "wall_s": wall, "jobs": args.jobs, **score(results, reference, scene)}
            for name, (results, wall) in tiers.items() for scene in SCENES]
    table = pd.DataFrame(rows)
    with pd.option_context("display.width", 200, "display.max_columns", 20):
        print(table.round(4).to_string(index=False))
    print()
    print(markdown(table))
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        table.to_csv(args.out, index=False)


if __name__ == "__main__":
    main()
