"""The budmap command line: `budmap sweep` (one combination over a c0 grid), `budmap predict`,
`budmap infer` and `budmap compile` (the solver kernel, once per machine).

Importing this module (and building the parser, so `budmap --help`) loads no numpy, pandas,
pyarrow, torch, scikit-learn or xgboost: each subcommand's handler imports what it needs.
benchmarks/cli_startup.py measures it.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

START = time.perf_counter()
"""When the command started (this module is the first budmap import of `budmap ...`): what
`budmap infer` reports as its seconds, the whole command's."""

from .params import KAPPA0_PN_NM, MembraneParams
from .presets import BACKENDS, DEFAULT_PRESET, PRESETS

# budmap.dataset.LABEL_POLICIES, spelled out here because budmap.dataset loads pandas and pyarrow
# (tests/test_cli.py checks that the two agree).
LABEL_POLICIES = ("first", "lowest_energy")


def _add_sweep_parser(sub) -> None:
    p = sub.add_parser(
        "sweep",
        help="solve one parameter combination over a c0 grid and write one Parquet row per grid point",
        description="Continue the axisymmetric Helfrich shape in the preferred curvature c0 from the flat "
        "membrane, for one combination of physical parameters, and write one row per c0 grid point "
        "(converged or failed, with its status) to a Parquet file.",
    )
    p.add_argument("--radius-nm", type=float, required=True, help="microparticle (patch) radius r in nm: patch area 4 pi r^2, so a flat patch of radius 2r; the clamped domain's radius is 6r (area 4 pi (3r)^2)")
    p.add_argument("--tension-pN-per-nm", type=float, required=True, help="membrane tension at the clamped edge, pN/nm")
    p.add_argument("--pressure-pN-per-nm2", type=float, default=0.0, help="outward pressure on the patch, pN/nm^2 (default 0)")
    p.add_argument("--rigidity-ratio", type=float, default=1.0, help="patch bending rigidity / membrane rigidity, dimensionless (default 1)")
    p.add_argument("--kappa-pN-nm", type=float, default=KAPPA0_PN_NM, help=f"membrane bending rigidity, pN nm (default {KAPPA0_PN_NM:g})")
    p.add_argument("--edge-steepness", type=float, default=20.0, help="tanh steepness g of the patch edge in area units (default 20)")
    p.add_argument("--gaussian-modulus-step", type=float, default=0.0, help="Gaussian-modulus jump on the patch, in units of kappa (default 0)")
    p.add_argument("--c0-per-nm", dest="c0", default="0:0.07:100", metavar="GRID",
                   help="the patch's preferred curvatures, 1/nm, as budmap predict takes them: start:stop:count "
                   "(count points, ends included), a comma list or one value (default 0:0.07:100)")
    p.add_argument("--preset", default=DEFAULT_PRESET, choices=sorted(PRESETS), help=f"solver preset (default {DEFAULT_PRESET}); 'paper' runs the paper's protocol")
    p.add_argument("--backend", default=None, choices=BACKENDS,
                   help="solver backend: compiled (numba, compiled once per machine; the default) or numpy (the reference path)")
    p.add_argument("--follow-folds", action=argparse.BooleanOptionalAction, default=None,
                   help="pass snap-through folds by arclength continuation and keep every branch (budmap.folds); "
                   "default: on, except with --preset paper (the workflow's default, solver.follow_folds)")
    p.add_argument("--label-policy", default=None, choices=LABEL_POLICIES,
                   help="with fold passing: which solution labels a grid point with several (default first)")
    p.add_argument("--verbose", action="store_true", help="the solver's status and message where the shapes end")
    p.add_argument("--table", action="store_true", help="also print every grid point: outcome, height, neck, other branches")
    p.add_argument("--out", type=Path, required=True, help="output Parquet file")
    p.add_argument("--folds-out", type=Path, default=None, help="with fold passing: also write the folds found to this Parquet file")
    p.add_argument("--events-out", type=Path, default=None,
                   help="with fold passing: also write the events located on the branches (omega windows, folds, "
                   "the onset, the end of the open shapes) to this Parquet file")
    p.set_defaults(handler=_sweep)


def _sweep(args) -> int:
    from .continuation import default_follow_folds, sweep_branches
    from .dataset import EVENT_SCHEMA, FOLD_SCHEMA, SHARD_SCHEMA, records_to_table, write_parquet_atomic
    from .folds import event_summary, fold_records, trace_branches
    from .scan import branch_report, grid_report, parse_c0_grid

    refuse_implausible(args, SWEEP_FLAGS)
    grid = parse_c0_grid(args.c0)
    follow_folds = default_follow_folds(args.preset) if args.follow_folds is None else args.follow_folds
    if not follow_folds:
        why = "--no-follow-folds" if args.follow_folds is False else f"--preset {args.preset} (no fold passing)"
        if args.label_policy is not None:
            raise ValueError(f"--label-policy {args.label_policy} needs fold passing; it is off with {why}")
        for flag, value in (("--folds-out", args.folds_out), ("--events-out", args.events_out)):
            if value is not None:
                raise ValueError(f"{flag} {value} needs fold passing; it is off with {why}")
    label_policy = args.label_policy or "first"
    params = MembraneParams(
        radius_nm=args.radius_nm,
        tension_pN_per_nm=args.tension_pN_per_nm,
        pressure_pN_per_nm2=args.pressure_pN_per_nm2,
        rigidity_ratio=args.rigidity_ratio,
        kappa_pN_nm=args.kappa_pN_nm,
        edge_steepness=args.edge_steepness,
        gaussian_modulus_step=args.gaussian_modulus_step,
    )
    from .presets import get_preset

    preset = get_preset(args.preset, backend=args.backend)
    if follow_folds:
        traced = trace_branches(params, grid, preset, label_policy=label_policy)
        records, folds = traced.records, traced.folds
        report = branch_report(traced, grid, event_summary(params, preset), args.verbose,
                               pressure=params.pressure_pN_per_nm2 != 0.0)
    else:
        records, folds, _ = sweep_branches(params, grid, preset, follow_folds, label_policy)
        report = grid_report(records, args.verbose)
    write_parquet_atomic(records_to_table(records, _without_keys(SHARD_SCHEMA)), args.out)
    primary = [r for r in records if r["primary"]]
    print(sweep_summary(primary, args.verbose) + f"; wrote {len(records)} rows to {args.out}")
    if follow_folds:
        print(folds_summary(folds))
    for line in report:
        print(line)
    if args.table:
        print(sweep_table(records))
    if args.folds_out is not None:
        rows = [{**params.as_dict(), **fold} for fold in fold_records(folds)]
        write_parquet_atomic(records_to_table(rows, _without_keys(FOLD_SCHEMA)), args.folds_out)
    if args.events_out is not None:
        rows = [{**params.as_dict(), **event} for event in traced.events]
        write_parquet_atomic(records_to_table(rows, _without_keys(EVENT_SCHEMA)), args.events_out)
        print(f"wrote {len(rows)} events to {args.events_out}")
    return 0


SWEEP_FLAGS = {"radius_nm": "--radius-nm", "tension_pN_per_nm": "--tension-pN-per-nm",
               "pressure_pN_per_nm2": "--pressure-pN-per-nm2", "kappa_pN_nm": "--kappa-pN-nm"}


def refuse_implausible(args, flags: dict[str, str]) -> None:
    """ValueError naming every flag whose value no membrane has (budmap.params.PLAUSIBLE), with the
    unit it was probably given in, before any work."""
    from .params import implausible

    problems = [f"{flag} {value:g}: {why}" for name, flag in flags.items()
                if (value := getattr(args, name, None)) is not None and (why := implausible(name, value))]
    if problems:
        raise ValueError("; ".join(problems))


def sweep_summary(primary: list[dict], verbose: bool = False) -> str:
    """'n/N grid points with a shape (k omega)', and why the first grid point without a shape has
    none, in the words predict --verify uses (budmap.scan.SolverOnset.end_text: the outcome there;
    the solver's status and message with verbose, or where the rows have no outcome)."""
    from .scan import solver_onset

    n_ok = sum(bool(r["converged"]) for r in primary)
    n_omega = sum(bool(r["omega"]) for r in primary)
    line = f"{n_ok}/{len(primary)} grid points converged ({n_omega} omega)"
    onset = solver_onset(primary)
    if onset.no_shape_per_nm is not None:
        line += f"; no shape from c0 = {onset.no_shape_per_nm:.5g} 1/nm: {onset.end_text(verbose)}"
    return line


def sweep_table(records: list[dict]) -> str:
    """Every grid point's primary row, and how many other branches hold a shape there."""
    import pandas as pd

    frame = pd.DataFrame(records)
    extra = frame[~frame["primary"] & frame["converged"]].groupby("step").size()
    rows = frame[frame["primary"]].sort_values("step")
    table = pd.DataFrame({
        "c0_per_nm": rows["c0_per_nm"].round(6).to_numpy(), "outcome": rows["outcome"].to_numpy(),
        "height_nm": rows["height_nm"].round(1).to_numpy(), "neck_radius_nm": rows["neck_radius_nm"].round(1).to_numpy(),
        "max_psi_deg": rows["max_psi_deg"].round(0).to_numpy(),
        "other_branches": extra.reindex(rows["step"].to_numpy(), fill_value=0).to_numpy()})
    return table.to_string(index=False)


def folds_summary(folds) -> str:
    if not folds:
        return "0 folds"
    return f"{len(folds)} fold(s): " + ", ".join(f"{f.kind} at c0 = {f.c0_per_nm:.5g} 1/nm" for f in folds)


def _without_keys(schema):
    """A workflow schema without the columns only a workflow run has (budmap.dataset.RUN_KEYS)."""
    from .dataset import RUN_KEYS

    for name in RUN_KEYS:
        schema = schema.remove(schema.get_field_index(name))
    return schema


def _add_compile_parser(sub) -> None:
    p = sub.add_parser(
        "compile",
        help="compile the solver kernel once (numba's on-disk cache), so that no later run has to",
        description="Compile the compiled solver backend's kernel (budmap.kernel) and store it in numba's on-disk "
        "cache, or find it there: every later process (a sweep, predict --verify, a workflow job) loads it in well "
        "under a second. Run once after installing; the workflow's first rule does the same.",
    )
    p.set_defaults(handler=_compile)


def _compile(args) -> int:
    from . import compiled

    info = compiled.warm()
    state = "compiled" if info["compiled"] else "already compiled: loaded from the cache"
    print(f"solver kernel {state} in {info['seconds']:.1f} s (numba {info['numba']}; cache {info['cache_dir']})")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="budmap", description="Where does a membrane form buds? Helfrich shapes, surrogates and phase maps.")
    sub = parser.add_subparsers(dest="command", required=True)
    _add_sweep_parser(sub)
    _add_compile_parser(sub)
    # Registration imports argparse only; the handler loads the models (torch, xgboost) when run.
    from .models.predict import add_predict_parser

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
