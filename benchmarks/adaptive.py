"""Adaptive sampling against random sampling at equal solved combinations, on held-out truth.

    OMP_NUM_THREADS=1 PYTHONPATH=workflow/scripts python benchmarks/adaptive.py --scene gaussian \
        --c0-steps 40 --initial 16 --rounds 3 --per-round 8 --random 40
    OMP_NUM_THREADS=1 PYTHONPATH=workflow/scripts python benchmarks/adaptive.py --scene pressure \
        --initial 50 --rounds 1 --per-round 25 --random 50 75 --initial-from-random --slice-tensions 10
    # with the default run's outputs as truth (add to the line above):
    #   --truth-dataset results/pressure/dataset.parquet --truth-slice results/pressure/truth_slice.parquet

The random sizes are prefixes of one draw of max(--random, --initial) combinations: change the
largest size and the draw (and the sweep cache's use) changes with it. --random-beyond sizes
continue that draw (a second seeded draw from the grid points left), so a learning curve past
the arms' sizes keeps their first combinations, sweeps and models; its files are named
`..._beyond<largest>` (the sizes past max(--random) nest within one call, not across calls
with another largest size).

Two arms on the same scene, solver, label policy, split and training preset as the workflow
(config/config.yaml): `random`, the prefixes of one seeded random draw without replacement from
the scene's grid (sizes --random), and `adaptive`, one run of budmap.adaptive (initial design,
then rounds; its sizes are the rounds). Each combination is swept once and cached under --out
(sweeps/), so the arms and the sizes share nothing but the cache, and a rerun only evaluates.
At every size both classifiers are trained as the workflow trains them (cached under models/)
and scored against truth the runs never see:

- `slice`: a truth slice (budmap.truth: tensions x c0 at the figures.at values),
  read from --truth-slice or, without one, solved here once (cached);
- `combos`: every converged primary grid point of --truth-dataset (the default run's dataset on
  the paper's combinations), overall and in the band within 2 c0 steps of a label change along
  the combination's line.

--oracle-pool-seeds: the adaptive arm's acquisition becomes the oracle (oracle_round): each round
takes the candidates where the current network is most wrong, counted against the solver's answer
on them, with the rounds' spread and explore share; the candidates are the random draws of those
seeds to --oracle-pool-size (solved here if not cached) minus the truth's grid points. A ceiling
for acquisitions that rank candidates by the network's error, not a usable one; files `..._oracle`
(`..._oracleall` with --oracle-score all). --lookahead K (with the oracle) tries K batches a round
and keeps the one whose retrained network is best on the truth (lookahead_round; every batch's
score in lookahead_<name>.csv, files `..._oraclelookahead<K>`); benchmarks/adaptive_retrain.py
retrains the network on its lines with other training seeds.

Output: --out/results_<tag>.csv (one row per arm x size x model x truth, with the run's explore
share and acquisition; `new_lines_wrong`, the network's band points wrong per newly added line
under the network trained before them, and `wrong_per_line` on the truth;
benchmarks/adaptive_summary.py sums them over seeds), the samples of every
arm (samples_<tag>_<arm>.parquet, with `round`), the Sobol' indices of the last adaptive round's
classifiers (sensitivity_<tag>.csv, budmap.sensitivity), and the tables on stdout. The scene `gaussian` is
README's example (tension x radius x Gaussian-modulus step); others come from --config.
"""

from __future__ import annotations

import argparse
import copy
import hashlib
import json
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "workflow" / "scripts"))

from budmap.adaptive import adaptive, next_round_samples, spacing, spread_picks  # noqa: E402
from budmap.config import load_config, validate_config  # noqa: E402
from budmap.continuation import sweep_branches  # noqa: E402
from budmap.dataset import PHYSICAL_COLUMNS, SHARD_SCHEMA, assign_splits, records_to_table, write_parquet_atomic  # noqa: E402
from budmap.sampling import grid_index, grid_values, round_table, sample, unit_coordinates, write_round_samples  # noqa: E402
from budmap.models.features import OutsideTrainingRange  # noqa: E402
from budmap.models.portable import outcome_probabilities  # noqa: E402
from budmap.sensitivity import scene_sensitivity  # noqa: E402
from budmap.truth import boundary_band, omega_given_shape, read_slice, slice_scores, solve_slice, to_grid  # noqa: E402

# The models see c0 only where the solver found shapes; the truth grid runs past it (expected).
warnings.simplefilter("ignore", OutsideTrainingRange)

GAUSSIAN = {
    "description": "Tension x radius x Gaussian-modulus step of the patch (README's example).",
    "vary": {
        "tension_pN_per_nm": {"min": 0.003, "max": 0.15, "steps": 30},
        "radius_nm": {"min": 25.0, "max": 500.0, "steps": 41},
        "gaussian_modulus_step": {"min": -1.0, "max": 1.0, "steps": 21},
    },
    "fixed": {"pressure_pN_per_nm2": 0.0, "rigidity_ratio": 1.0},
    "c0_per_nm": {"min": 0.0, "max": 0.07, "steps": 100},
}
GAUSSIAN_AT = {"radius_nm": 96.25, "gaussian_modulus_step": 0.0}
CLASSIFIERS = ("xgb", "nn_classifier")


def load_scene(args) -> tuple:
    config = load_config(args.config)
    if args.scene == "gaussian":
        config["scenes"] = {"gaussian": copy.deepcopy(GAUSSIAN)}
        config.setdefault("figures", {}).setdefault("at", {})["gaussian"] = GAUSSIAN_AT
    raw = config["scenes"][args.scene]
    config["scenes"] = {args.scene: raw}
    if args.c0_steps:
        raw["c0_per_nm"]["steps"] = args.c0_steps
    raw["sampling"] = {"adaptive": {"initial": args.initial, "rounds": args.rounds, "per_round": args.per_round,
                                    "seed": args.seed}}
    if args.explore is not None:
        raw["sampling"]["adaptive"]["explore"] = args.explore
    scene = validate_config(config, base_dir=ROOT)[args.scene]
    return scene, config


class SweepCache:
    """One Parquet file per solved combination (its rows without the run keys), keyed by its values."""

    def __init__(self, root: Path, scene, solver: dict):
        self.scene, self.solver = scene, solver
        self.dir = root / "sweeps" / f"{scene.name}_{scene.c0_per_nm.steps}"
        self.dir.mkdir(parents=True, exist_ok=True)
        self.seconds = 0.0
        self.solved = 0

    def _path(self, values: dict) -> Path:
        key = json.dumps({k: round(float(values[k]), 12) for k in PHYSICAL_COLUMNS}, sort_keys=True)
        return self.dir / (hashlib.sha1(key.encode()).hexdigest()[:16] + ".parquet")

    def has(self, combo) -> bool:
        """Whether this combination's sweep is cached (rows() would not solve it)."""
        return self._path({k: float(combo[k]) for k in PHYSICAL_COLUMNS}).exists()

    def rows(self, combo) -> pd.DataFrame:
        values = {k: float(combo[k]) for k in PHYSICAL_COLUMNS}
        path = self._path(values)
        if not path.exists():
            from budmap.params import MembraneParams

            start = time.perf_counter()
            records = sweep_branches(MembraneParams(**values), self.scene.c0_per_nm.grid(), **self.solver)[0]
            self.seconds += time.perf_counter() - start
            self.solved += 1
            for r in records:
                r.update(scene=self.scene.name, combo_id=0, paper_index=None, shard=0)
            write_parquet_atomic(records_to_table(records), path)
        return pq.read_table(path, schema=SHARD_SCHEMA).to_pandas()


def solver_args(config: dict) -> dict:
    """The workflow's solver settings as budmap.continuation.sweep_branches takes them (the paper
    preset's protocol does not pass folds)."""
    solver = config["solver"]
    return dict(preset=solver["preset"], follow_folds=solver["follow_folds"] and solver["preset"] != "paper",
                label_policy=solver["label_policy"], work_budget=solver["fold_work_budget"])


def read_truth_lines(path: Path) -> pd.DataFrame:
    """The primary rows of a truth dataset (the default run's, on the paper combinations)."""
    truth = pq.read_table(path).to_pandas()
    return truth[truth["primary"]].reset_index(drop=True)


def dataset(cache: SweepCache, samples: pd.DataFrame, split: dict) -> pd.DataFrame:
    """The merged dataset of these combinations, as the workflow's merge builds it (split by combination)."""
    parts = []
    for combo in samples.to_dict("records"):
        rows = cache.rows(combo)
        rows["combo_id"] = int(combo["combo_id"])
        parts.append(rows)
    frame = pd.concat(parts, ignore_index=True).sort_values(["combo_id", "step", "branch_id"], kind="stable")
    frame["n_solutions"] = frame.groupby(["combo_id", "step"])["converged"].transform("sum").astype(np.int32)
    splits = assign_splits(samples["combo_id"], split, split["seed"])
    frame["split"] = frame["combo_id"].map(splits)
    return frame.reset_index(drop=True)


def train(frame: pd.DataFrame, scene, training: dict, where: Path, kinds: tuple = CLASSIFIERS) -> list:
    """The classifiers `kinds` (both by default), as the workflow trains and loads them; cached under
    `where` by a digest of the combinations (equal data, e.g. a shared round 0, trains once; a
    changed pick never reuses another's models)."""
    from budmap.models.io import load_for_evaluation
    from budmap.models.train import train_classifier

    combos = frame.drop_duplicates("combo_id")[["combo_id", *PHYSICAL_COLUMNS]].to_numpy().tobytes()
    where = where / hashlib.sha1(combos).hexdigest()[:16]
    files = {"xgb": where / "xgb.ubj", "nn_classifier": where / "nn_classifier.pt"}
    models = []
    for kind in kinds:
        if not files[kind].exists():
            model, _ = train_classifier(frame, scene.features, kind, training, threads=1)
            where.mkdir(parents=True, exist_ok=True)
            model.save(files[kind])
        models.append(load_for_evaluation(files[kind]))
    return models


def random_samples(scene, n: int, seed: int, beyond: int = 0) -> pd.DataFrame:
    """The first n of one seeded random order of the grid's points (prefixes nest); with beyond > n,
    continued to `beyond` by a second seeded draw from the points left, so that the first n stay
    those of a draw of n (and their cached sweeps and models serve)."""
    steps = [r.steps for r in scene.vary.values()]
    total = int(np.prod(steps))
    flat = np.random.default_rng(seed).choice(total, size=n, replace=False)
    if beyond > n:
        rest = np.setdiff1d(np.arange(total), flat)
        flat = np.concatenate([flat, np.random.default_rng([seed, 1]).choice(rest, size=beyond - n, replace=False)])
    index = np.column_stack(np.unravel_index(flat, steps))
    return round_table(scene, grid_values(scene, index), 0, 0, 0, 10**9)


POOL_DRAW = 400
"""The oracle pool's draws are random_samples(scene, POOL_DRAW, seed, size): those of --random 200
400 --random-beyond ... size, so that the learning-curve runs' sweeps serve as its candidates."""


def oracle_pool(cache: SweepCache, scene, seeds: list[int], size: int, exclude: pd.DataFrame) -> pd.DataFrame:
    """The oracle's candidate lines, solved: the union of the random draws of `seeds` to `size`
    (POOL_DRAW), without the grid points of `exclude` (the truth's combinations, which no arm may
    see). Their primary rows, combo_id numbering the lines."""
    draws = pd.concat([random_samples(scene, POOL_DRAW, s, size) for s in seeds], ignore_index=True)
    cells = grid_index(scene, draws)
    _, first = np.unique(cells, axis=0, return_index=True)
    draws, cells = draws.iloc[np.sort(first)].reset_index(drop=True), cells[np.sort(first)]
    banned = {tuple(c) for c in grid_index(scene, exclude)}
    draws = draws[[tuple(c) not in banned for c in cells]].reset_index(drop=True)
    parts = []
    for i, combo in enumerate(draws.to_dict("records")):
        rows = cache.rows(combo)
        parts.append(rows[rows["primary"]].assign(combo_id=i))
    return pd.concat(parts, ignore_index=True)


def line_grids(lines: pd.DataFrame, proba: np.ndarray, band_steps: int = 2) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(converged, agrees, band) as (n_lines, n_c0) grids in combo_id order, over every primary
    grid point of solved lines: the solver's converged points, where the hill/omega prediction
    (P(omega) >= 0.5) matches its label, and the band within band_steps of its label change."""
    converged = to_grid(lines, lines["converged"].to_numpy(dtype=bool))
    omega = to_grid(lines, (lines["label"] == "omega").fillna(False).to_numpy(dtype=bool)) & converged
    return converged, (to_grid(lines, proba) >= 0.5) == omega, boundary_band(converged, omega, band_steps)


def line_errors(model, lines: pd.DataFrame, band: bool = True) -> np.ndarray:
    """Per line (combo_id order) the model's wrong band points, as combos_agreement counts them
    (band=False: its wrong converged points, the band or not)."""
    converged, ok, near = line_grids(lines, omega_given_shape(outcome_probabilities(model, lines)))
    return (~ok & (near if band else converged)).sum(axis=1)


def free_lines(scene, samples: pd.DataFrame, pool: pd.DataFrame) -> tuple[pd.DataFrame, np.ndarray]:
    """The pool's lines not yet taken: their varied columns (combo_id order) and their pool combo_ids."""
    varied = pool.drop_duplicates("combo_id").sort_values("combo_id")[["combo_id", *scene.vary]].reset_index(drop=True)
    taken = {tuple(c) for c in grid_index(scene, samples)}
    free = np.array([tuple(c) not in taken for c in grid_index(scene, varied)])
    return varied.loc[free, list(scene.vary)].reset_index(drop=True), varied.loc[free, "combo_id"].to_numpy()


def with_picks(scene, samples: pd.DataFrame, picks: pd.DataFrame, round_: int) -> pd.DataFrame:
    """The samples with the round's picks (varied columns) appended as round `round_`."""
    new = round_table(scene, picks.reset_index(drop=True), round_, int(samples["combo_id"].max()) + 1,
                      int(samples["shard"].max()) + 1, 10**9)
    return pd.concat([samples, new], ignore_index=True)


def oracle_round(scene, samples: pd.DataFrame, model, pool: pd.DataFrame, n: int, round_: int,
                 explore: float, band: bool = True) -> pd.DataFrame:
    """Round `round_` of the oracle arm: the n pool lines where `model` is most wrong (line_errors,
    the solver's answer on every candidate), picked as budmap.adaptive.pick_round picks (the
    spread term of greedy_spread; the explore share by the spread alone), so that the only
    change from those rounds is an acquisition that knows the truth of its candidates. Returns
    the samples with the picks appended. band=False: ranked by every wrong point of a line (a
    line's band errors are at most 2 per label change, so band ranking ties a 2-step miss with
    a 10-step one)."""
    varied, ids = free_lines(scene, samples, pool)
    errors = line_errors(model, pool, band)[ids]
    chosen = spread_picks(errors / scene.c0_per_nm.steps, unit_coordinates(scene, varied),
                          unit_coordinates(scene, samples), n, explore, spacing(scene))
    return with_picks(scene, samples, varied.iloc[chosen], round_)


def lookahead_batches(scene, samples: pd.DataFrame, model, pool: pd.DataFrame, n: int, k: int,
                      rng: np.random.Generator) -> list[tuple[str, pd.DataFrame]]:
    """k candidate batches of n free pool lines for a look-ahead round: the oracle's picks with
    explore 0 and 0.5, a uniform draw, and k - 3 draws weighted by the network's band errors on
    each line (lines without one fill a draw only when fewer than n have one)."""
    varied, ids = free_lines(scene, samples, pool)
    errors = line_errors(model, pool)[ids].astype(float)
    units, solved = unit_coordinates(scene, varied), unit_coordinates(scene, samples)
    score = errors / scene.c0_per_nm.steps
    batches = [("oracle0", spread_picks(score, units, solved, n, 0.0, spacing(scene))),
               ("oracle0.5", spread_picks(score, units, solved, n, 0.5, spacing(scene))),
               ("uniform", rng.choice(len(varied), size=n, replace=False))]
    wrong = np.flatnonzero(errors > 0)
    for j in range(k - 3):
        take = rng.choice(wrong, size=min(n, len(wrong)), replace=False, p=errors[wrong] / errors[wrong].sum())
        if len(take) < n:
            take = np.concatenate([take, rng.choice(np.flatnonzero(errors == 0), size=n - len(take), replace=False)])
        batches.append((f"weighted{j}", take))
    return [(label, varied.iloc[chosen]) for label, chosen in batches[:k]]


def lookahead_round(scene, samples: pd.DataFrame, model, pool: pd.DataFrame, n: int, round_: int, k: int,
                    score, seed: int) -> tuple[pd.DataFrame, list[dict]]:
    """Round `round_` with foresight: each of k candidate batches (lookahead_batches) is added in
    turn, the network retrained on it, and the batch whose network scores best on the truth
    (`score(samples)`: its band points wrong, lower is better) is kept. It chooses on the very
    truth it is scored on, training noise included, so it bounds from above what a design made
    with the next network in view could get from these candidates. Returns the samples with the
    kept batch and every batch's score."""
    rng = np.random.default_rng([seed, round_])
    tried = []
    for label, picks in lookahead_batches(scene, samples, model, pool, n, k, rng):
        grown = with_picks(scene, samples, picks, round_)
        tried.append({"round": round_, "batch": label, "wrong_band": score(grown), "samples": grown})
    best = min(tried, key=lambda t: t["wrong_band"])
    return best["samples"], [{**{key: t[key] for key in ("round", "batch", "wrong_band")},
                              "kept": t is best} for t in tried]


def picks_wrong(before: list, new: pd.DataFrame) -> float:
    """The network's band points wrong per line on an arm's newly added lines, the network being
    the one trained before them (the arm's last entry in `before`; NaN for the first). Beside that
    network's wrong_per_line on the truth (a uniform draw of lines), it says how much of the
    network's error a round's picks hold."""
    if not before:
        return float("nan")
    net = before[-1][3][CLASSIFIERS.index("nn_classifier")]
    return float(line_errors(net, new[new["primary"]]).mean())


def line_changes(frame: pd.DataFrame) -> float:
    """Share of the combinations whose primary converged line holds both labels."""
    rows = frame[frame["primary"] & frame["converged"]]
    return float(rows.groupby("combo_id")["label"].nunique().reindex(frame["combo_id"].unique(), fill_value=0).ge(2).mean())


def combos_agreement(truth: pd.DataFrame, proba: np.ndarray, band_steps: int = 2) -> dict:
    """Agreement on the truth dataset's primary grid points (full combination x c0 grid)."""
    converged, ok, band = line_grids(truth, proba, band_steps)
    return {"overall": float(ok[converged].mean()), "band": float(ok[band].mean()), "n_converged": int(converged.sum()),
            "n_band": int(band.sum()), "wrong_band": int((~ok & band).sum()), "wrong": int((~ok & converged).sum())}


def evaluate(models, truths: dict) -> list[dict]:
    """Scores as the workflow's truth-slice agreement computes them: hill/omega on the solver's
    hill and omega points from P(omega) / (P(hill) + P(omega)) (budmap.truth.omega_given_shape),
    and on the slice the most probable outcome over every point with a physical outcome."""
    out = []
    for model in models:
        for name, (kind, frame) in truths.items():
            table = outcome_probabilities(model, frame)  # (outside-range warnings: off for the module)
            if kind == "slice":
                a = slice_scores(frame, table, 0.5, 2)
                a["wrong_band"] = int(round((1 - a["band"]) * a["n_band"])) if a["band"] is not None else None
                a["outcome"] = a["overall_outcome"]
            else:
                a = combos_agreement(frame, omega_given_shape(table))
                a["outcome"] = None
            out.append({"model": model.name, "truth": name,
                        **{k: a[k] for k in ("overall", "band", "n_band", "wrong_band", "outcome")},
                        "wrong_per_line": None if a["wrong_band"] is None else a["wrong_band"] / frame["combo_id"].nunique()})
    return out


def wait_for_truth(args) -> None:
    """Wait up to --wait seconds for the truth files given (the default run may still be writing
    them); SystemExit naming any still missing."""
    paths = [p for p in (args.truth_slice, args.truth_dataset) if p is not None]
    deadline = time.time() + args.wait
    while any(not p.exists() for p in paths) and time.time() < deadline:
        time.sleep(30)
    for flag, p in (("--truth-slice", args.truth_slice), ("--truth-dataset", args.truth_dataset)):
        if p is not None and not p.exists():
            raise SystemExit(f"{flag} {p} does not exist (waited {args.wait} s)")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scene", default="pressure")
    parser.add_argument("--config", type=Path, default=ROOT / "config" / "config.yaml")
    parser.add_argument("--c0-steps", type=int, default=None, help="override the scene's c0 steps")
    parser.add_argument("--initial", type=int, default=50)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--per-round", type=int, default=50)
    parser.add_argument("--seed", type=int, default=1, help="seed of the adaptive design and of the random draw")
    parser.add_argument("--explore", type=float, default=None,
                        help="sampling.adaptive.explore (default: the config schema's, 0: the acquisition places every pick)")
    parser.add_argument("--random", type=int, nargs="*", default=[50, 100, 150, 200], help="sizes of the random arm")
    parser.add_argument("--random-beyond", type=int, nargs="*", default=[],
                        help="larger random sizes that continue the draw of max(--random) instead of redrawing it")
    parser.add_argument("--truth-dataset", type=Path, default=None)
    parser.add_argument("--truth-slice", type=Path, default=None)
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "out" / "adaptive")
    parser.add_argument("--initial-from-random", action="store_true",
                        help="round 0 = the random arm's first --initial combinations instead of the design")
    parser.add_argument("--slice-tensions", type=int, default=None,
                        help="tensions of the truth slice solved here (default: figures.truth_slice.tension_steps)")
    parser.add_argument("--wait", type=float, default=0.0, help="seconds to wait for the truth files to appear")
    parser.add_argument("--oracle-pool-seeds", type=int, nargs="*", default=[],
                        help="replace the rounds' acquisition by the oracle (oracle_round): its candidates are the"
                             " random draws of these seeds to --oracle-pool-size, minus the truth's combinations")
    parser.add_argument("--oracle-pool-size", type=int, default=1600)
    parser.add_argument("--oracle-score", choices=("band", "all"), default="band",
                        help="the oracle ranks candidates by the network's wrong band points (band) or all wrong points")
    parser.add_argument("--lookahead", type=int, default=0,
                        help="with the oracle: each round tries this many candidate batches (lookahead_round) and keeps"
                             " the one whose retrained network is best on the truth (at least 3)")
    args = parser.parse_args(argv)
    oracle = bool(args.oracle_pool_seeds)
    if oracle and not args.truth_dataset:
        raise SystemExit("the oracle arm needs --truth-dataset: its combinations are kept out of the oracle's pool")
    if args.lookahead and (not oracle or args.lookahead < 3 or args.oracle_score != "band"):
        raise SystemExit(f"--lookahead {args.lookahead}: needs --oracle-pool-seeds, the band score and at least 3 batches")

    scene, config = load_scene(args)
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    cache = SweepCache(out, scene, solver_args(config))
    tag = f"{scene.name}_{scene.c0_per_nm.steps}_seed{args.seed}" + ("_shared" if args.initial_from_random else "") \
        + ("" if args.explore is None else f"_explore{args.explore:g}")
    beyond = max(args.random_beyond, default=0)
    # models are cached under `tag`; the files written here under `name` (a longer draw is a new table)
    explore = float(adaptive(scene)["explore"])  # the adaptive arm's share (the schema's default without --explore)
    acquisition = "classifiers" if not oracle else "oracle" if args.oracle_score == "band" else "oracle-all"
    acquisition += f"-lookahead{args.lookahead}" if args.lookahead else ""
    name = tag + ("" if acquisition == "classifiers" else "_" + acquisition.replace("-", "")) \
        + (f"_beyond{beyond}" if beyond else "")
    started = time.perf_counter()

    # adaptive arm: one run, its sizes are the rounds; random arm: prefixes of one draw.
    # Truth is read only after both arms are trained (--wait: the default run may still be writing it).
    trained = []
    path = out / f"samples_{name}_adaptive.parquet"
    draw = random_samples(scene, max([*args.random, args.initial]), args.seed, beyond)
    # --initial-from-random: round 0 is the random arm's first `initial` combinations (shared
    # solves; the arms then differ only in how they grow), else the Latin-hypercube design
    samples = draw.iloc[: args.initial].copy() if args.initial_from_random else sample(scene, 10**9)
    if oracle:
        wait_for_truth(args)
        held_out = [pq.read_table(args.truth_dataset, columns=list(scene.vary)).to_pandas()]
        if args.truth_slice:
            held_out.append(read_slice(args.truth_slice)[list(scene.vary)])
        pool = oracle_pool(cache, scene, args.oracle_pool_seeds, args.oracle_pool_size,
                           pd.concat(held_out, ignore_index=True).drop_duplicates())
        print(f"oracle pool: {pool['combo_id'].nunique()} lines, {time.perf_counter() - started:.0f} s", flush=True)
    truth_lines = None  # read once: early for the look-ahead, which scores on it, else after training
    if args.lookahead:
        truth_lines = read_truth_lines(args.truth_dataset)

        def score(grown: pd.DataFrame) -> int:
            net, = train(dataset(cache, grown, config["split"]), scene, config["training"], out / "models" / tag,
                         ("nn_classifier",))
            return combos_agreement(truth_lines, omega_given_shape(outcome_probabilities(net, truth_lines)))["wrong_band"]
        looked = []
    for k in range(args.rounds + 1):
        frame = dataset(cache, samples, config["split"])
        models = train(frame, scene, config["training"], out / "models" / tag)
        new = frame[frame["combo_id"].isin(samples.loc[samples["round"] == k, "combo_id"])]
        trained.append(("adaptive", len(samples), frame, models, {"round": k, "new_lines_with_boundary": line_changes(new),
                                                                  "new_lines_wrong": picks_wrong(trained, new)}))
        print(f"adaptive round {k}: {len(samples)} combinations, {time.perf_counter() - started:.0f} s", flush=True)
        if k < args.rounds:
            if args.lookahead:
                samples, tried = lookahead_round(scene, samples, models[CLASSIFIERS.index("nn_classifier")], pool,
                                                 args.per_round, k + 1, args.lookahead, score, args.seed)
                looked += tried
                print(pd.DataFrame(tried).to_string(index=False), flush=True)
            elif oracle:
                samples = oracle_round(scene, samples, models[CLASSIFIERS.index("nn_classifier")], pool,
                                       args.per_round, k + 1, explore,
                                       args.oracle_score == "band")
            else:
                samples, _ = next_round_samples(scene, samples, models, k + 1, 10**9, frame)
    write_round_samples(samples, path)
    if args.lookahead:
        pd.DataFrame(looked).to_csv(out / f"lookahead_{name}.csv", index=False)

    for size in sorted({*args.random, *args.random_beyond}):
        frame = dataset(cache, draw.iloc[:size], config["split"])
        models = train(frame, scene, config["training"], out / "models" / tag)
        previous = [t for t in trained if t[0] == "random"]
        new = frame[~frame["combo_id"].isin(previous[-1][2]["combo_id"])] if previous else frame
        trained.append(("random", size, frame, models, {"round": 0, "new_lines_with_boundary": line_changes(frame),
                                                        "new_lines_wrong": picks_wrong(previous, new)}))
        print(f"random {size}: {time.perf_counter() - started:.0f} s", flush=True)
    write_round_samples(draw.iloc[: max([*args.random, beyond], default=0)], out / f"samples_{name}_random.parquet")

    # truth: the slice (given, or solved here once) and the default run's dataset
    truths = {}
    slice_name = f"truth_slice_{scene.name}_{scene.c0_per_nm.steps}" + (f"_t{args.slice_tensions}" if args.slice_tensions else "")
    slice_path = args.truth_slice or out / f"{slice_name}.parquet"
    wait_for_truth(args)
    if not slice_path.exists():
        at = config["figures"]["at"][scene.name]
        t = time.perf_counter()
        steps = args.slice_tensions or config["figures"]["truth_slice"]["tension_steps"]
        records = solve_slice(scene, at, steps, workers=1, **solver_args(config))
        write_parquet_atomic(records_to_table(records), slice_path)
        print(f"truth slice solved in {time.perf_counter() - t:.0f} s -> {slice_path}", flush=True)
    truths["slice"] = ("slice", read_slice(slice_path))
    if args.truth_dataset:
        truths["combos"] = ("combos", truth_lines if truth_lines is not None else read_truth_lines(args.truth_dataset))

    rows = []
    for arm, size, frame, models, extra in trained:
        for r in evaluate(models, truths):
            rows.append({"scene": scene.name, "seed": args.seed, "explore": explore,
                         "acquisition": acquisition, "arm": arm, "size": size,
                         "lines_with_boundary": line_changes(frame), **extra, **r})
    print(pd.DataFrame(rows).to_string(index=False), flush=True)
    table = pd.DataFrame(rows)
    table.to_csv(out / f"results_{name}.csv", index=False)
    # which parameters drive the boundary, on the last adaptive round's classifiers
    final = [t for t in trained if t[0] == "adaptive"][-1]
    sens = scene_sensitivity(scene, final[3], seed=int(config["training"]["seed"]))
    sens.to_csv(out / f"sensitivity_{name}.csv", index=False)
    print(sens.round(3).to_string(index=False))
    print(f"{cache.solved} sweeps solved in {cache.seconds:.0f} s this run; {time.perf_counter() - started:.0f} s in all"
          f" -> {out / f'results_{name}.csv'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
