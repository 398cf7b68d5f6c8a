"""The budmap command line: `budmap sweep` (one combination over a c0 grid), `budmap predict` and `budmap infer`."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from .dataset import LABEL_POLICIES, RUN_KEYS
from .params import KAPPA0_PN_NM, MembraneParams
from .presets import DEFAULT_PRESET, PRESETS


def _add_sweep_parser(sub) -> None:
    p = sub.add_parser(
        "sweep",
        help="solve one parameter combination over a c0 grid and write one Parquet row per grid point",
        description="Continue the axisymmetric Helfrich shape in the preferred curvature c0 from the flat "
        "membrane, for one combination of physical parameters, and write one row per c0 grid point "
        "(converged or failed, with its status) to a Parquet file.",
    )
    p.add_argument("--radius-nm", type=float, required=True, help="patch (microparticle) radius r in nm; patch area 4 pi r^2, domain 4 pi (3r)^2")
    p.add_argument("--tension-pN-per-nm", type=float, required=True, help="membrane tension at the clamped edge, pN/nm")
    p.add_argument("--pressure-pN-per-nm2", type=float, default=0.0, help="outward pressure on the patch, pN/nm^2 (default 0)")
    p.add_argument("--rigidity-ratio", type=float, default=1.0, help="patch bending rigidity / membrane rigidity, dimensionless (default 1)")
    p.add_argument("--kappa-pN-nm", type=float, default=KAPPA0_PN_NM, help=f"membrane bending rigidity, pN nm (default {KAPPA0_PN_NM:g})")
    p.add_argument("--edge-steepness", type=float, default=20.0, help="tanh steepness g of the patch edge in area units (default 20)")
    p.add_argument("--gaussian-modulus-step", type=float, default=0.0, help="Gaussian-modulus jump on the patch, in units of kappa (default 0)")
    p.add_argument("--c0-max", type=float, default=0.07, help="largest preferred curvature of the patch, 1/nm (default 0.07)")
    p.add_argument("--steps", type=int, default=100, help="c0 grid points from 0 to --c0-max inclusive (default 100)")
    p.add_argument("--preset", default=DEFAULT_PRESET, choices=sorted(PRESETS), help=f"solver preset (default {DEFAULT_PRESET}); 'paper' runs the paper's protocol")
    p.add_argument("--follow-folds", action="store_true", help="pass snap-through folds by arclength continuation and keep every branch (budmap.folds)")
    p.add_argument("--label-policy", default="first", choices=LABEL_POLICIES, help="with --follow-folds: which solution labels a grid point with several (default first)")
    p.add_argument("--out", type=Path, required=True, help="output Parquet file")
    p.add_argument("--folds-out", type=Path, default=None, help="with --follow-folds: also write the folds found to this Parquet file")
    p.set_defaults(handler=_sweep)


def _sweep(args) -> int:
    from .continuation import sweep_branches
    from .dataset import FOLD_SCHEMA, SHARD_SCHEMA, records_to_table, write_parquet_atomic
    from .folds import fold_records

    if args.steps < 1:
        raise ValueError(f"--steps must be >= 1, got {args.steps}")
    if not np.isfinite(args.c0_max) or args.c0_max < 0:
        raise ValueError(f"--c0-max must be finite and >= 0, got {args.c0_max}")
    if args.folds_out is not None and not args.follow_folds:
        raise ValueError(f"--folds-out {args.folds_out} needs --follow-folds")
    params = MembraneParams(
        radius_nm=args.radius_nm,
        tension_pN_per_nm=args.tension_pN_per_nm,
        pressure_pN_per_nm2=args.pressure_pN_per_nm2,
        rigidity_ratio=args.rigidity_ratio,
        kappa_pN_nm=args.kappa_pN_nm,
        edge_steepness=args.edge_steepness,
        gaussian_modulus_step=args.gaussian_modulus_step,
    )
    grid = np.linspace(0.0, args.c0_max, args.steps) if args.steps > 1 else np.array([args.c0_max])
    records, folds = sweep_branches(params, grid, args.preset, args.follow_folds, args.label_policy)
    write_parquet_atomic(records_to_table(records, _without_keys(SHARD_SCHEMA)), args.out)
    primary = [r for r in records if r["primary"]]
    n_ok = sum(r["converged"] for r in primary)
    n_omega = sum(bool(r["omega"]) for r in primary)
    print(f"{n_ok}/{len(primary)} grid points converged ({n_omega} omega); wrote {len(records)} rows to {args.out}")
    if args.follow_folds:
        print(f"{len(folds)} fold(s): " + ", ".join(f"{f.kind} at c0 = {f.c0_per_nm:.5g} 1/nm" for f in folds))
    if args.folds_out is not None:
        rows = [{**params.as_dict(), **fold} for fold in fold_records(folds)]
        write_parquet_atomic(records_to_table(rows, _without_keys(FOLD_SCHEMA)), args.folds_out)
    return 0


def _without_keys(schema):
    """A workflow schema without the columns only a workflow run has (budmap.dataset.RUN_KEYS)."""
    for name in RUN_KEYS:
        schema = schema.remove(schema.get_field_index(name))
    return schema


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="budmap", description="Where does a membrane form buds? Helfrich shapes, surrogates and phase maps.")
    sub = parser.add_subparsers(dest="command", required=True)
    _add_sweep_parser(sub)
    try:
        from .models.predict import add_predict_parser
    except ImportError:  # models need torch/xgboost; the solver does not
        pass
    else:
        add_predict_parser(sub)
    from .inverse_cli import add_infer_parser  # imports nothing heavy; its handler does

    add_infer_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.handler(args)
    except ValueError as exc:
        print(f"budmap {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
