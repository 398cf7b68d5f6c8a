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
        "the solver contour) at most the 95%% quantile of chi-square with n points degrees of freedom.",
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
    from budmap.inverse import infer
    from budmap.inverse_report import PLAUSIBLE_NOISE_FRACTION, write_outputs
    from budmap.observation import read_profile

    truth = read_truth(args.truth)
    sigma = _sigma(args.sigma_nm)
    profile = read_profile(args.profile)
    first = infer(args.models_dir, profile, 1.0 if sigma is None else sigma, args.fit_offset, _preset(args), seed=args.seed)
    fit = first.to_json()
    if fit["resampled_polyline"]:
        print(f"warning: {fit['resampled_polyline']} (docs/inverse.md)")
    result, note = first, ""
    needed = None if fit.get("birge_ratio") is None else fit["birge_ratio"] * (1.0 if sigma is None else sigma)
    if (sigma is None or not fit["consistent"]) and needed is not None and not fit.get("noise_plausible", True):
        # a best fit that needs a noise of a tenth of the profile's height fits nothing
        print(fit["message"] if sigma is not None else "")
        print(f"no fit at a plausible noise: the best fit found would need sigma {needed:.3g} nm, over "
              f"{PLAUSIBLE_NOISE_FRACTION:.0%} of the profile's height ({fit['profile_height_nm']:.4g} nm): as far as "
              "the search found, no parameter set of the scene makes this shape (a particle outside the scene's "
              "ranges, or a shape the scene's physics does not hold)")
        write_outputs(first, args.out, args.set_out, args.figure, truth, str(args.profile))
        print(f"wrote {args.out}")
        return 0
    if sigma is None or (not fit["consistent"] and not fit.get("flat_profile") and needed is not None):
        # the noise the data need: the Birge ratio times the sigma searched at, where the best
        # fit's reduced chi2 is 1; the set and intervals there come from a second search
        if sigma is None:
            note = f"sigma estimated from the data (auto): {needed:.3g} nm, the Birge ratio of a first search at 1 nm"
        else:
            print(fit["message"])
            note = (f"at the noise these data need: sigma {needed:.3g} nm (the Birge ratio {fit['birge_ratio']:.3g} "
                    f"times the given {sigma:g} nm), not the given sigma")
        result = infer(args.models_dir, profile, needed, args.fit_offset, _preset(args), seed=args.seed)
    fit = write_outputs(result, args.out, args.set_out, args.figure, truth, str(args.profile), note)
    if note:
        print(note + ":")
    if fit["consistent"]:
        print(f"{fit['n_consistent']} consistent parameter set(s); best rms {fit['rms_nm']:.3g} nm "
              f"({fit['label']}, branch {fit['branch']}); {fit['seconds']:.1f} s")
        for name, (lo, hi) in fit["intervals"].items():
            edge = " (at the range's edge)" if name in fit["best_at_range_edge"] else ""
            if name in fit["not_determined"]:
                print(f"  {name}: not determined by this profile (the set spans [{lo:.5g}, {hi:.5g}], "
                      f"{fit['range_fraction'][name]:.0%} of the range); best {fit['best'][name]:.5g}{edge}")
            else:
                print(f"  {name}: best {fit['best'][name]:.5g}{edge}, [{lo:.5g}, {hi:.5g}] "
                      f"({fit['range_fraction'][name]:.2f} of the range)")
    else:
        print(fit["message"])
    if fit.get("truth_inside") is not None:
        inside = fit["truth_inside"]
        print(f"truth ({args.truth}): inside the intervals for {sum(inside.values())} of {len(inside)} parameter(s)" +
              "".join(f"; {n} = {truth[n]:.5g} {'inside' if ok else 'OUTSIDE'}" for n, ok in inside.items()))
    elif truth is not None:
        print(f"truth ({args.truth}): no intervals to check it against")
    print(f"wrote {args.out}")
    return 0


def _preset(args):
    from .presets import get_preset

    return get_preset(args.preset, backend=args.backend)
