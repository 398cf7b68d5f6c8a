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
        "within the noise of an observed profile (CSV r_nm, z_nm from the pole outwards): the surrogate "
        "proposes, the solver decides. Consistent: chi2 = sum d_i^2 / sigma^2 (d_i: distance of point i to "
        "the solver contour) at most the 95%% quantile of chi-square with n points degrees of freedom.",
    )
    p.add_argument("--models-dir", type=Path, required=True, help="results/{scene}/models (needs regressor_scaled.pt and its sidecar)")
    p.add_argument("--profile", type=Path, required=True, help="CSV with columns r_nm, z_nm, ordered from the pole outwards ('#' lines are comments)")
    p.add_argument("--sigma-nm", type=float, required=True, help="noise of the traced points (nm, on r and on z)")
    p.add_argument("--out", type=Path, required=True, help="fit.json: best, intervals, range_fraction, rms_nm, label, branch, n_consistent, verified, seconds")
    p.add_argument("--set-out", type=Path, default=None, help="Parquet of the consistent set (one row per solved parameter set)")
    p.add_argument("--figure", type=Path, default=None, help="figure: profile over the best contour and the set's envelope, pairwise scatter of the set")
    p.add_argument("--truth", type=Path, default=None, help="JSON parameter name -> value, marked in the figure and checked against the intervals")
    p.add_argument("--fit-offset", action="store_true", help="fit an unknown vertical offset of the profile")
    p.add_argument("--preset", default="balanced", help="solver preset (default balanced)")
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


def run_infer(args: argparse.Namespace) -> int:
    from budmap.inverse import infer, read_profile, write_outputs

    truth = read_truth(args.truth)
    result = infer(args.models_dir, read_profile(args.profile), args.sigma_nm, args.fit_offset, args.preset, seed=args.seed)
    fit = write_outputs(result, args.out, args.set_out, args.figure, truth, str(args.profile))
    if fit["consistent"]:
        print(f"{fit['n_consistent']} consistent parameter set(s); best rms {fit['rms_nm']:.3g} nm "
              f"({fit['label']}, branch {fit['branch']}); {fit['seconds']:.1f} s")
        for name, (lo, hi) in fit["intervals"].items():
            print(f"  {name}: best {fit['best'][name]:.5g}, [{lo:.5g}, {hi:.5g}] ({fit['range_fraction'][name]:.2f} of the range)")
    else:
        print(fit["message"])
    print(f"wrote {args.out}")
    return 0
