"""`budmap predict`: where omega buds first appear over a c0 grid, from the models and the solver.

    budmap predict --models-dir results/rigidity/models --radius-nm 200 --tension-pN-per-nm 0.05 \
        --c0-per-nm 0:0.07:100 --verify

Prints a summary: each classifier's omega onset c0 with its uncertainty (budmap.scan), the
no-open-shape onset where the classifier knows outcomes without a shape, the shape a regressor
predicts at the onset (pole height and neck radius in nm) and, with --verify, the solver's own
last hill and first omega (budmap.continuation.sweep on the same grid with the default fold
passing, not followed past the snap-through, then on a finer bracket). --out writes the profiles (columns model, c0_per_nm, point,
r_nm, z_nm; the solver's own with --verify), --probabilities-out one row per c0 and classifier.

It refuses rather than guesses: no profile where a classifier's most probable outcome has no
shape or (with --verify) the solver finds none, none that is not a plausible membrane
(budmap.scan.implausible), none from a model that fails its own test metrics unless
--include-failing-models; a parameter the scene fixes at another value, or a value far outside
the trained range (unless --extrapolate), is an error. Flags are physical units.

Importing this module loads argparse only (the CLI's --help stays fast); run_predict loads the
models' numpy-only portable copies (budmap.models.portable), so it imports no torch or XGBoost.
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path

from budmap.presets import BACKENDS, DEFAULT_PRESET, PRESETS

FLAGS = {
    "radius_nm": ("--radius-nm", "microparticle (patch) radius r in nm: patch area 4 pi r^2, a flat patch of radius 2r, "
                  "the clamped domain's radius 6r"),
    "tension_pN_per_nm": ("--tension-pN-per-nm", "membrane tension at the clamped edge (pN/nm)"),
    "pressure_pN_per_nm2": ("--pressure-pN-per-nm2", "outward pressure on the patch (pN/nm^2)"),
    "rigidity_ratio": ("--rigidity-ratio", "patch over membrane bending rigidity (-)"),
}
C0_FLAG = "--c0-per-nm"
FLAG_OF = {c: f for c, (f, _) in FLAGS.items()} | {"c0_per_nm": C0_FLAG}
CLASSIFIER_FILES = ("xgb.ubj", "xgb.json", "nn_classifier.pt")
NOT_SERVED = ("regressor_paper",)
SHORT_GRID = 5
"""Grids this short also print each classifier's P(omega) at every c0."""
DEFAULT_C0R_POINTS = 100
"""Without --c0-per-nm: this many points uniform in c0 r (budmap.scan.c0r_grid), the same steps in
the physics' units at every radius; the onsets are refined below them anyway."""
BOUNDARY_FILE = "boundary.meta.json"
BOUNDARY_COMPARISON = "boundary_vs_classifiers.json"


def add_predict_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register `budmap predict` on the CLI's subparsers (imports nothing heavy)."""
    parser = subparsers.add_parser(
        "predict", help="omega onset over a c0 grid and predicted profiles, from trained models (and the solver)",
        description=__doc__.split("\n\n")[2], formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    for column, (flag, text) in FLAGS.items():
        parser.add_argument(flag, dest=column, type=float, default=None, help=text)
    parser.add_argument(C0_FLAG, dest="c0", default=None,
                        help="preferred curvature(s) of the patch, 1/nm: one value, a comma list, or start:stop:count "
                        "(count points, ends included, e.g. 0:0.07:100); default: "
                        f"{DEFAULT_C0R_POINTS} points uniform in c0 r over the range the models were trained on")
    parser.add_argument("--models-dir", type=Path, required=True, help="results/{scene}/models")
    parser.add_argument("--dataset", type=Path, default=None,
                        help="the scene's dataset, for its fixed parameters (default: models-dir/../dataset.parquet)")
    parser.add_argument("--out", type=Path, default=None, help="CSV for the predicted (and, with --verify, solved) profiles")
    parser.add_argument("--probabilities-out", type=Path, default=None, help="CSV: each classifier's outcome probabilities per c0")
    parser.add_argument("--verify", action="store_true", help="also sweep the solver over the grid (fold passing) and report its onset")
    parser.add_argument("--preset", default=DEFAULT_PRESET, choices=sorted(PRESETS),
                        help=f"solver preset for --verify (default {DEFAULT_PRESET})")
    parser.add_argument("--backend", default=None, choices=BACKENDS,
                        help="solver backend for --verify: compiled (the default) or numpy (the reference path)")
    parser.add_argument("--verbose", action="store_true",
                        help="also print where each classifier is unsure, and the solver's status and message where the shapes end")
    parser.add_argument("--extrapolate", action="store_true", help="predict even far outside the models' training ranges")
    parser.add_argument("--include-failing-models", action="store_true",
                        help="also write profiles from models that fail their own test metrics (with a warning)")
    parser.set_defaults(handler=run_predict)
    return parser


def _warn(text: str) -> None:
    print(f"warning: {text}", file=sys.stderr)


def _scene_of(args, models_dir: Path) -> tuple[str, dict]:
    """(scene name, its fixed parameters) from the dataset's provenance; ('', {}) without one."""
    path = args.dataset or models_dir.parent / "dataset.parquet"
    if not path.exists():
        if args.dataset is not None:
            raise ValueError(f"--dataset {path} does not exist")
        _warn(f"no dataset at {path}: the scene's fixed parameters cannot be checked (give --dataset)")
        return "", {}
    from budmap.dataset import read_provenance

    scene = read_provenance(path)["scene"]
    return scene.get("name", path.parent.name), dict(scene.get("fixed", {}))


def _metrics(models_dir: Path, name: str) -> dict | None:
    path = models_dir.parent / "metrics" / f"{name}.json"
    return json.loads(path.read_text()) if path.exists() else None


def _load(path: Path, regressor: bool):
    """A model's numpy-only portable copy (no torch, XGBoost or scikit-learn import: 7 s here), or,
    for models saved before copies existed, the original through budmap.models.io."""
    from budmap.models import portable

    if portable.portable_path(path).exists():
        return portable.load_portable(path)
    _warn(f"{path} has no portable copy {portable.portable_path(path).name} (saved by an older budmap): "
          "loading it through torch / XGBoost, which takes seconds (snakemake writes the copy on its next run)")
    from budmap.models import io

    return io.load_regressor(path) if regressor else io.load_classifier(path)


def _named_warnings(name: str, seen: dict, fn, *args):
    """fn(*args), its OutsideTrainingRange warnings kept in `seen` with the model's name before them:
    each model has its own training ranges (the regressor learns on the rows with a shape), so the
    ranges two models quote differ, and each is named."""
    from budmap.models.features import OutsideTrainingRange

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", OutsideTrainingRange)
        out = fn(*args)
    for w in caught:
        if issubclass(w.category, OutsideTrainingRange):
            seen.setdefault(f"{name}: {w.message}", None)
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return out


def run_predict(args: argparse.Namespace) -> int:
    import numpy as np
    import pandas as pd

    from budmap import scan
    from budmap.params import MembraneParams

    grid = None if args.c0 is None else scan.parse_c0_grid(args.c0, C0_FLAG)
    given = {c: getattr(args, c) for c in FLAGS if getattr(args, c) is not None}
    if "radius_nm" not in given or "tension_pN_per_nm" not in given:
        raise ValueError("--radius-nm and --tension-pN-per-nm are required")
    from budmap.cli import refuse_implausible

    refuse_implausible(args, FLAG_OF)  # a length or tension no membrane has, with the unit probably meant
    try:
        MembraneParams(**given)  # the library's checks (finite, positive), which name the column
    except ValueError as err:
        flag = next((f for c, f in FLAG_OF.items() if str(err).startswith(c)), None)
        raise ValueError(f"{flag}: {err}" if flag else str(err)) from None
    models_dir: Path = args.models_dir
    if not models_dir.is_dir():
        raise ValueError(f"--models-dir {models_dir} is not a directory")
    classifiers = [models_dir / n for n in CLASSIFIER_FILES if (models_dir / n).exists()]
    # regressor_paper is the paper's comparison (its figure and metrics), not an answer: the
    # paper's architecture, which collapses on the rigidity scene
    regressors = sorted(p for p in models_dir.glob("regressor_*.pt") if p.stem not in NOT_SERVED)
    if not classifiers and not regressors:
        raise ValueError(f"--models-dir {models_dir} holds no models ({', '.join(CLASSIFIER_FILES)}, regressor_*.pt)")
    scene, fixed = _scene_of(args, models_dir)
    errors = scan.check_fixed(given, fixed, FLAG_OF, scene)
    if errors:
        raise ValueError("; ".join(errors))
    point = {**fixed, **given}

    from budmap.models.portable import outcome_probabilities

    models = [(p, _load(p, regressor=False)) for p in classifiers] + [(p, _load(p, regressor=True)) for p in regressors]
    if grid is None:
        grid = scan.c0r_grid(point["radius_nm"], _c0r_top(models, point), DEFAULT_C0R_POINTS)
    frame = pd.DataFrame({name: np.full(len(grid), value, dtype=float) for name, value in point.items()})
    frame["c0_per_nm"] = grid
    from budmap.models.features import past_bound

    for path, model in models:
        missing = [FLAG_OF.get(f, f) for f in model.inputs if f not in frame.columns and f not in model.scaler.fixed]
        if missing:
            raise ValueError(f"the model {path} needs {missing}")
    if point["tension_pN_per_nm"] == 0.0 and any("log10_tension_group" in m.features for _, m in models):
        lo, hi = next(m.training_ranges["log10_tension_group"] for _, m in models if "log10_tension_group" in m.features)
        raise ValueError(f"--tension-pN-per-nm 0: a tensionless membrane has L = tension r^2 / kappa = 0, outside the "
                         f"range the models were trained on [{10**lo:.4g}, {10**hi:.4g}] (they learn log10 L); the "
                         "equations hold at tension 0 and the solver answers there: budmap sweep --tension-pN-per-nm 0")
    # past the Laplace bound the rule answers (no equilibrium at any c0), whatever the ranges
    past = any(past_bound(frame, getattr(m, "rule", None)).any() for _, m in models)
    refusals, not_answered, c0_message = {}, np.zeros(len(grid), dtype=bool), ""
    for path, model in models:
        if past:
            break
        check = scan.range_refusals(model.features, model.scaler.values(frame), model.training_ranges, FLAG_OF, model.name)
        for name, text in check.refusals.items():  # one message per feature: a scene's models share their ranges
            refusals.setdefault(name, text)
        if hasattr(model, "predict_proba"):
            not_answered |= check.outside_c0
            c0_message = c0_message or check.c0_message
    if refusals and not args.extrapolate:
        raise ValueError("; ".join(refusals.values()) + " (--extrapolate to predict anyway)")
    if not_answered.any() and not args.extrapolate:
        if not_answered.all():
            raise ValueError(f"{C0_FLAG} {args.c0 or '(default)'}: no c0 of the grid is inside the trained range here: {c0_message} "
                             "(--extrapolate to predict anyway)")
        kept = ~not_answered
        _warn(f"c0 outside {grid[kept][0]:.5g} .. {grid[kept][-1]:.5g} 1/nm is not answered ({c0_message} from "
              f"c0 = {grid[not_answered][0]:.5g} 1/nm; --extrapolate to answer there): the grid is cut to that span")
        grid, frame = grid[kept], frame[kept].reset_index(drop=True)

    step = f" (step {np.diff(grid)[0]:.3g})" if len(grid) > 1 else ""
    where = ", ".join(f"{FLAG_OF.get(k, k).lstrip('-')} {v:g}" + (" (fixed)" if k in fixed and k not in given else "")
                      for k, v in point.items() if k in FLAGS)
    print(f"scene '{scene or '?'}': {where}; c0 {grid[0]:g} .. {grid[-1]:g} 1/nm, {len(grid)} point(s){step}")
    print(f"  (r = {point['radius_nm']:g} nm is the microparticle radius: flat patch radius {2 * point['radius_nm']:g} nm, "
          f"domain radius {6 * point['radius_nm']:g} nm)")
    if past:
        print(no_equilibrium_text(point))

    boundary = None if past else _boundary_answers(models_dir, point, args.extrapolate)
    leads = boundary is not None and boundary["leads"]
    if leads:
        _print_boundary(boundary, args.verbose)

    table_rows, profiles, refused = [], [], []
    no_shape = np.zeros(len(grid), dtype=bool)
    omega_onsets, gone_onsets = {}, {}
    seen: dict[str, None] = {}  # each model's warnings, named by it, in order
    # the best classifier (budmap.scan.best_classifier: the one rule the onset map and
    # truth_slice_agreement.json use) leads; the others follow as listed
    cls_models = [(p, m) for p, m in models if hasattr(m, "predict_proba")]
    best_name, _ = scan.best_classifier({m.name: _metrics(models_dir, m.name) for _, m in cls_models})
    cls_models.sort(key=lambda pm: pm[1].name != best_name)
    reg_models = [(p, m) for p, m in models if not hasattr(m, "predict_proba")]
    if cls_models:
        print("omega onset (where omega becomes the most probable outcome" +
              ("; unsure where 0.1 < P(omega) < 0.9):" if args.verbose else "):"))
    for path, model in cls_models:
        proba = _named_warnings(model.name, seen, outcome_probabilities, model, frame)
        metrics = _metrics(models_dir, model.name)
        problem = scan.metrics_problem(metrics, classifier=True)
        # read on the grid and on points added where the onsets lie (down to scan.FINE_C0R in c0 r)
        fine, fine_proba = scan.refined_probabilities(
            lambda c0, m=model: _quiet_probabilities(m, point, c0), grid, point["radius_nm"], proba)
        onset = scan.classifier_onset(fine, fine_proba)
        omega_onsets[model.name] = (onset, metrics)
        lead = " (best by test scores)" if len(cls_models) > 1 and model.name == best_name else ""
        print(f"  {model.name + lead:<16} {onset.describe(args.verbose)}" + (f"  [WARNING: {problem[0]}: {problem[1]}]" if problem else ""))
        if len(grid) <= SHORT_GRID:
            print(f"  {'':<16} " + ", ".join(f"P(omega) at {c0:.4g} = {p:.4f}" for c0, p in zip(grid, proba["omega"])))
        gone = scan.no_shape_onset(fine, fine_proba)
        gone_onsets[model.name] = gone
        if gone.c0_per_nm is not None or not gone.note.startswith("not known"):
            print(f"  {'':<16} no open shape: {gone.describe(args.verbose)}")
        no_shape |= ~np.isin(scan.most_probable(proba), list(scan.SHAPE_OUTCOMES))
        table_rows.append(proba.assign(model=model.name, c0_per_nm=grid))
    if cls_models and all(not set(t.columns) - {"hill", "omega", "model", "c0_per_nm"} for t in table_rows):
        print("  (binary classifiers: they cannot say where no open shape exists; --verify asks the solver)")

    if boundary is not None and not leads:
        _print_boundary(boundary, args.verbose)
    if boundary is not None:
        for text in boundary_disagreements(boundary["answers"], omega_onsets, gone_onsets, (grid[0], grid[-1])):
            _warn(text)
    disagreement = classifiers_disagree(omega_onsets, grid)
    if disagreement:
        _warn(disagreement + ("; the solver's answer follows" if args.verify else "; --verify asks the solver"))
    solver = None
    if args.verify:
        from budmap.presets import get_preset

        solver, solver_profiles = _verify(MembraneParams(**point), grid,
                                          get_preset(args.preset, backend=args.backend), args.verbose)
        profiles += solver_profiles
    shape_ok = ~no_shape
    if solver is not None:
        shape_ok &= solver["has_shape"]

    lead_onset = omega_onsets.get(best_name) or next(iter(omega_onsets.values()), None)
    onset_c0 = None if lead_onset is None else lead_onset[0].c0_per_nm
    for path, model in reg_models:
        problem = scan.metrics_problem(_metrics(models_dir, model.name), classifier=False)
        r, z = _named_warnings(model.name, seen, model.predict_profiles, frame)
        failing = problem is not None and problem[0] == "fails"
        if failing:
            _warn(f"{model.name} fails its test metrics: {problem[1]}"
                  + ("; its profiles are written anyway (--include-failing-models)" if args.include_failing_models
                     else "; its profiles are not written (--include-failing-models to write them)"))
        elif problem:
            _warn(f"{model.name} is unchecked: {problem[1]}")
        at = None if onset_c0 is None else int(np.searchsorted(grid, onset_c0))
        for i, c0 in enumerate(grid):
            why = None
            if not shape_ok[i]:
                why = "no open shape here (" + ("solver" if solver is not None and not solver["has_shape"][i] else "classifier") + ")"
            else:
                why = scan.implausible(r[i], z[i], point["radius_nm"])
            if i == at and solver is None:  # with --verify the solver's own shape is printed
                if why:
                    print(f"  preview of the shape at the onset from {model.name} (c0 = {c0:.5g}): refused ({why})")
                else:
                    height, neck = scan.bud_size(r[i], z[i])
                    # the classifier says hill or omega; the preview only measures
                    neck_text = "" if neck is None else f", narrowest radius {neck:.1f} nm"
                    tag = f"  [WARNING: {problem[0]}: {problem[1]}]" if problem else ""
                    print(f"  preview of the shape at the onset from {model.name} (c0 = {c0:.5g}): height "
                          f"{height:.1f} nm{neck_text} (--verify for the solver's){tag}")
            if why:
                refused.append((model.name, c0, why))
            elif not failing or args.include_failing_models:
                profiles.append(pd.DataFrame({"model": model.name, "c0_per_nm": c0, "point": range(r.shape[1]),
                                              "r_nm": r[i], "z_nm": z[i]}))
    for text in seen:
        _warn(text)
    if solver is not None:
        print(f"solver (--verify, preset {args.preset}, fold passing, as budmap sweep):")
        for line in solver["report"]:  # (with a pressure it says the energies leave out its work)
            print("  " + line)
        for name, (onset, _) in omega_onsets.items():
            print(f"  {name}: {_agreement(onset, solver['onset_per_nm'], grid)}")
        answer = (boundary or {}).get("answers", {}).get("onset")
        if answer is not None and answer.c0_per_nm is not None and solver["onset_per_nm"] is not None:
            off = answer.c0_per_nm - solver["onset_per_nm"]
            inside = abs(off) <= (answer.uncertainty_per_nm or 0.0)
            print(f"  boundary models: onset {off:+.3g} 1/nm from the solver's ("
                  + ("inside" if inside else "outside") + " their 95% interval)")
    _report_refused(refused)
    if args.out is not None and profiles:
        table = pd.concat(profiles, ignore_index=True)
        args.out.parent.mkdir(parents=True, exist_ok=True)
        table.to_csv(args.out, index=False)
        print(f"{table.groupby(['model', 'c0_per_nm']).ngroups} profile(s) of {', '.join(table['model'].unique())} written to {args.out}")
    elif args.out is not None:
        print(f"no profile written to {args.out}: none passed the checks above")
    elif profiles:
        print("(--out FILE writes the profiles)")
    if args.probabilities_out is not None and table_rows:
        args.probabilities_out.parent.mkdir(parents=True, exist_ok=True)
        pd.concat(table_rows, ignore_index=True).to_csv(args.probabilities_out, index=False)
        print(f"outcome probabilities written to {args.probabilities_out}")
    return 0


def classifiers_disagree(onsets, grid) -> str:
    """A warning where the classifiers' omega onsets differ by more than one grid step, or one
    finds an omega and another does not ("" where they agree, or with one classifier)."""
    import numpy as np

    found = {name: onset.c0_per_nm for name, (onset, _) in onsets.items()}
    if len(found) < 2:
        return ""
    step = float(np.min(np.diff(grid))) if len(grid) > 1 else 0.0
    with_omega = {n: v for n, v in found.items() if v is not None}
    if with_omega and len(with_omega) < len(found):
        none = [n for n, v in found.items() if v is None]
        return (f"the classifiers disagree: {', '.join(f'{n} finds the omega onset at {v:.5g} 1/nm' for n, v in with_omega.items())}, "
                f"{', '.join(none)} no omega on this grid")
    if len(with_omega) > 1 and max(with_omega.values()) - min(with_omega.values()) > step:
        text = ", ".join(f"{n} {v:.5g}" for n, v in with_omega.items())
        return f"the classifiers' omega onsets differ by more than one grid step ({text} 1/nm)"
    return ""


def no_equilibrium_text(point) -> str:
    """Why a point past the Laplace bound has no shape, in its numbers."""
    from budmap import groups
    from budmap.params import KAPPA0_PN_NM, laplace_pressure_pN_per_nm2

    r, kappa = point["radius_nm"], point.get("kappa_pN_nm", KAPPA0_PN_NM)
    L = groups.tension_group(point["tension_pN_per_nm"], r, kappa)
    p_max = float(groups.pressure_group_max(L)) * kappa / r**3
    bound = laplace_pressure_pN_per_nm2(point["tension_pN_per_nm"], r)
    return (f"no equilibrium at any c0: the pressure {point['pressure_pN_per_nm2']:.4g} pN/nm^2 exceeds the most this "
            f"patch holds, {p_max:.4g} pN/nm^2 (the Laplace bound 2 tension / r = {bound:.4g}, what a patch closing "
            "into a sphere of radius r holds on tension, corrected for bending as measured: budmap.groups); the "
            "classifiers are not asked (lower the pressure, or raise the tension)")


def _report_refused(refused) -> None:
    if not refused:
        return
    by_reason: dict[tuple[str, str], list[float]] = {}
    for model, c0, why in refused:
        key = (model, why.split(" (")[0] if why.startswith("no open shape") else why.split(":")[0].split(" (")[0])
        by_reason.setdefault(key, []).append(c0)
    for (model, why), c0s in by_reason.items():
        span = f"c0 = {c0s[0]:.5g}" if len(c0s) == 1 else f"{len(c0s)} c0 from {min(c0s):.5g} to {max(c0s):.5g}"
        _warn(f"{model}: no profile at {span} 1/nm: {why}")


def _agreement(onset, truth: float | None, grid) -> str:
    """A classifier's onset against the solver's located one (1/nm), in grid steps there."""
    import numpy as np

    if onset.c0_per_nm is None or truth is None:
        return "no comparison (an onset is missing)"
    # in units of the grid's step where the solver's onset lies
    j = int(np.clip(np.searchsorted(grid, truth), 1, len(grid) - 1)) if len(grid) > 1 else 0
    off = onset.c0_per_nm - truth
    if not j:
        return f"onset {off:+.3g} 1/nm from the solver's"
    return f"onset {off:+.3g} 1/nm from the solver's ({abs(off) / (grid[j] - grid[j - 1]):.2f} grid steps)"


def _verify(params, grid, preset, verbose: bool = False):
    """The solver's traced branches read at the grid, as `budmap sweep` runs them (fold passing;
    its report reads the same), and the onset located on them. Returns ({report, onset_per_nm,
    records, has_shape}, profile frames)."""
    import numpy as np
    import pandas as pd

    from budmap import scan
    from budmap.folds import event_summary, trace_branches

    traced = trace_branches(params, grid, preset)
    records = traced.records
    rows = scan.primary_rows(records)
    onset = next((e["c0_per_nm"] for e in traced.events if e["kind"] == "onset"), None)
    has_shape = np.zeros(len(grid), dtype=bool)
    step = rows.set_index("step")["converged"].astype(bool)
    has_shape[step.index.to_numpy()] = step.to_numpy()
    report = scan.branch_report(traced, grid, event_summary(params, preset), verbose,
                                pressure=params.pressure_pN_per_nm2 != 0.0)
    frames = [
        pd.DataFrame({"model": "solver", "c0_per_nm": row["c0_per_nm"], "point": range(len(row["r_nm"])),
                      "r_nm": row["r_nm"], "z_nm": row["z_nm"]})
        for _, row in rows.iterrows() if row["converged"]
    ]
    return {"report": report, "onset_per_nm": onset, "records": records, "has_shape": has_shape}, frames


def _frame_at(point, c0):
    """The point's physical inputs on every c0 of an array, as the models read them."""
    import numpy as np
    import pandas as pd

    c0 = np.asarray(c0, dtype=float)
    frame = pd.DataFrame({name: np.full(len(c0), value, dtype=float) for name, value in point.items()})
    frame["c0_per_nm"] = c0
    return frame


def _quiet_probabilities(model, point, c0):
    """Outcome probabilities on points added between the grid's: within the grid's span, whose own
    answer already warned of any feature outside the trained ranges."""
    from budmap.models.features import OutsideTrainingRange
    from budmap.models.portable import outcome_probabilities

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OutsideTrainingRange)
        return outcome_probabilities(model, _frame_at(point, c0))


def _c0r_top(models, point) -> float:
    """The largest c0 r inside every model's trained c0 ranges at this point (c0 r itself; c0 in
    the bending length, c0 r / sqrt(L); c0 for raw models, times r): the default grid's top."""
    import numpy as np

    from budmap import groups

    r = point["radius_nm"]
    L = float(groups.tension_group(point["tension_pN_per_nm"], r, point.get("kappa_pN_nm", 320.0)))
    tops = []
    for _, model in models:
        ranges = model.training_ranges
        if "curvature_group" in ranges:
            tops.append(ranges["curvature_group"][1])
        if "curvature_bending_length" in ranges and L > 0:
            tops.append(ranges["curvature_bending_length"][1] * np.sqrt(L))
        if "c0_per_nm" in ranges:
            tops.append(ranges["c0_per_nm"][1] * r)
    if not tops:
        raise ValueError(f"the models hold no c0 range to build a default grid from: give {C0_FLAG}")
    return float(min(tops)) * (1.0 - 1e-9)  # the range's own top, not a rounding past it


def _boundary_answers(models_dir: Path, point, extrapolate: bool) -> dict | None:
    """The boundary models' answers at the point (budmap.boundary), whether they lead (their
    comparison with the classifiers, metrics/boundary_vs_classifiers.json) and why not where
    they do not answer; None without boundary models."""
    path = models_dir / BOUNDARY_FILE
    if not path.exists():
        return None
    import pandas as pd

    from budmap.boundary import load_boundaries

    models = load_boundaries(path)
    frame = pd.DataFrame([point])
    values = models.values(frame)
    outside = models.outside(values)
    comparison_path = models_dir.parent / "metrics" / BOUNDARY_COMPARISON
    comparison = json.loads(comparison_path.read_text()) if comparison_path.exists() else None
    leads = True if comparison is None else bool(comparison.get("leads", False))
    out = {"models": models, "leads": leads, "comparison": comparison, "outside": outside, "answers": {}}
    if outside and not extrapolate:
        return out
    out["answers"] = {what: answers[0] for what, answers in models.answer(frame).items()}
    return out


BOUNDARY_NAMES = {"onset": "omega onset", "end": "open shapes end", "close": "window closes"}


def _print_boundary(boundary: dict, verbose: bool) -> None:
    """The boundary models' lines: each boundary's answer with its 95% interval, or why not."""
    from budmap import scan

    models = boundary["models"]
    comparison = boundary["comparison"]
    if comparison is None:
        how = "not compared with the classifiers (no metrics/boundary_vs_classifiers.json)"
    elif boundary["leads"]:
        how = "they measure better than the classifiers on the test combinations"
    else:
        how = "measured worse than the classifiers on the test combinations: the classifiers lead"
    print(f"boundary models (surfaces in the groups fitted on the solver's located events; ± a 95% interval; {how}):")
    if not boundary["answers"]:
        names = " and ".join(scan._describe_feature(n, FLAG_OF)[0] for n in boundary["outside"])
        print(f"  not asked: {names} lies outside the range they were fitted on (--extrapolate to ask anyway)")
        return
    for what, answer in boundary["answers"].items():
        cv = models.models[what].cv.get("served", {})
        tail = (f"  [cross-validated: median {_percent(cv['median_percent'])}, 90th percentile "
                f"{_percent(cv['p90_percent'])}]" if verbose and cv.get("n") else "")
        entry = ((comparison or {}).get("boundaries") or {}).get(what)
        if entry is not None and not entry.get("leads", True):
            tail += "  [the classifiers measure better for this one here: see their readings]"
        print(f"  {BOUNDARY_NAMES[what] + ':':<17} {answer.describe()}{tail}")
    for what, why in models.not_fitted.items():
        print(f"  {BOUNDARY_NAMES[what] + ':':<17} not modelled ({why})")


def _percent(value) -> str:
    return "a miss" if value is None else f"{value:.2g}%"


def _interval(onset) -> tuple[float, float] | None:
    """A classifier onset's stated uncertainty: where it is unsure, or the onset alone."""
    if onset.c0_per_nm is None:
        return None
    low = onset.low_per_nm if onset.low_per_nm is not None else onset.c0_per_nm
    high = onset.high_per_nm if onset.high_per_nm is not None else onset.c0_per_nm
    return min(low, onset.c0_per_nm), max(high, onset.c0_per_nm)


def boundary_disagreements(answers, omega_onsets, gone_onsets, span: tuple[float, float]) -> list[str]:
    """Warnings where a classifier's onset (or its c0 of no open shape) and the boundary model's
    differ by more than both their stated uncertainties (the classifier's unsure range, the
    boundary's 95% interval), or where one finds it inside the grid's span (c0 low, high) and
    the other does not."""
    out = []
    pairs = (("onset", {n: o for n, (o, _) in omega_onsets.items()}, "omega onset"),
             ("end", gone_onsets, "end of the open shapes"))
    for what, onsets, words in pairs:
        answer = answers.get(what)
        if answer is None:
            continue
        ours = answer.interval_per_nm()
        inside = ours is not None and ours[0] <= span[1] and answer.c0_per_nm >= span[0]
        for name, onset in onsets.items():
            if onset.note.startswith("not known"):
                continue
            theirs = _interval(onset)
            if theirs is None and inside and ours[1] <= span[1]:
                out.append(f"the boundary model's {words} ({answer.describe()}) lies on this grid; {name} finds none")
            elif theirs is not None and ours is None:
                out.append(f"the boundary model finds no {words} ({answer.describe()}); {name} finds one at "
                           f"{onset.c0_per_nm:.5g} 1/nm")
            elif theirs is not None and (theirs[1] < ours[0] or theirs[0] > ours[1]):
                out.append(f"the boundary model's {words} (c0 = {answer.c0_per_nm:.5g} ± {answer.uncertainty_per_nm:.2g} "
                           f"1/nm) and {name}'s ({onset.describe(True)}) differ by more than their stated uncertainties")
    return out
