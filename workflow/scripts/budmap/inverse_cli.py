"""`budmap infer`: the parameter sets of a scene whose solver shape reproduces an observed profile.

    budmap infer --models-dir results/pressure/models --profile obs.csv --sigma-nm 1.0 --out fit.json \
        [--set-out set.parquet] [--figure fit.png] [--truth truth.json] [--fit-offset]

Imports nothing heavy at module import: the handler loads the search (budmap.inverse) and the
models when it runs.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def add_infer_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register `budmap infer` on the CLI's subparsers."""
    p = subparsers.add_parser(
        "infer",
        help="every parameter set whose solver shape reproduces an observed profile within its noise",
        description="Find every parameter set of the models' scene (c0 always free) whose solver shape lies "
        "within the noise of an observed profile (CSV r_nm, z_nm, points in any order): the surrogate "
        "proposes, the solver decides. Consistent: chi2 = sum d_i^2 / sigma^2 (d_i: distance of point i to "
        "the solver contour) at most the 95% quantile of chi-square with n points degrees of freedom. Where nothing fits at the given noise, the set at the noise the data need (the Birge ratio times sigma) is given too.",
    )
    p.add_argument("--models-dir", type=Path, required=True, help="results/{scene}/models (needs regressor_scaled.pt and its sidecar)")
    p.add_argument("--profile", type=Path, required=True, help="CSV with columns r_nm, z_nm, in any order ('#' lines are comments)")
    p.add_argument("--sigma-nm", required=True,
                   help="noise of the traced points (nm, on r and on z), or 'auto': a first search at 1 nm estimates it "
                   "(the Birge ratio: the noise at which the best fit's reduced chi2 is 1), a second gives the set there")
    p.add_argument("--out", type=Path, required=True, help="fit.json: best, intervals, range_fraction, rms_nm, label, branch, n_consistent, verified, seconds")
    p.add_argument("--set-out", type=Path, default=None, help="Parquet of the consistent set (one row per solved parameter set)")
    p.add_argument("--figure", type=Path, default=None, help="figure: profile over the best contour and the set's envelope, pairwise scatter of the set")
    p.add_argument("--truth", type=Path, default=None, help="JSON parameter name -> value, marked in the figure and checked against the intervals")
    p.add_argument("--fit-offset", action="store_true", help="fit an unknown vertical offset of the profile")
    p.add_argument("--preset", default="balanced", help="solver preset (default balanced)")
    p.add_argument("--backend", default=None, choices=("compiled", "numpy"),
                   help="solver backend: compiled (the default) or numpy (the reference path)")
    p.add_argument("--seed", type=int, default=0, help="seed of the proposals (default 0)")
    p.set_defaults(handler=run_infer)
    return p


def read_truth(path: Path | None) -> dict | None:
    import json

    if path is None:
        return None
    if not path.is_file():
        raise ValueError(f"--truth {path}: file not found")
    truth = json.loads(path.read_text())
    if not isinstance(truth, dict) or not all(isinstance(v, (int, float)) for v in truth.values()):
        raise ValueError(f"--truth {path}: expected a JSON object parameter name -> number")
    return truth


def _sigma(text: str) -> float | None:
    """The --sigma-nm value: None for 'auto'."""
    import math

    if str(text).strip().lower() == "auto":
        return None
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"--sigma-nm {text!r}: give a noise in nm (a number > 0) or 'auto'") from None
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"--sigma-nm {text!r}: must be a finite number > 0, or 'auto'")
    return value


def run_infer(args: argparse.Namespace) -> int:
    """Both searches (budmap.inverse.infer), the figure and the set, then fit.json, whose `seconds`
    is the whole command's (from the CLI's start, budmap.cli.START), and the console's lines, made
    from fit.json alone (budmap.inverse_report.console_lines)."""
    import time

    from budmap.cli import START
    from budmap.inverse import infer
    from budmap.inverse_report import console_lines, write_outputs
    from budmap.observation import read_profile

    truth = read_truth(args.truth)
    sigma = _sigma(args.sigma_nm)
    profile = read_profile(args.profile)
    result = infer(args.models_dir, profile, sigma, args.fit_offset, _preset(args), seed=args.seed)
    fit = write_outputs(result, args.out, args.set_out, args.figure, truth, str(args.profile),
                        seconds=lambda: time.perf_counter() - START)
    for line in console_lines(fit, truth, str(args.truth)):
        print(line)
    print(f"wrote {args.out}")
    return 0


def _preset(args):
    from .presets import get_preset

    return get_preset(args.preset, backend=args.backend)
