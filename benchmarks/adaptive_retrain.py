"""Is a design better data, or did its network win on the training's luck? Retrain the network on
designs that benchmarks/adaptive.py wrote, with other training seeds, and score each on the truth.

    OMP_NUM_THREADS=1 PYTHONPATH=workflow/scripts python benchmarks/adaptive_retrain.py --scene pressure \
        --out benchmarks/out/s24 --truth-dataset <run>/results/pressure/dataset.parquet --size 200 \
        --training-seeds 23 24 25 --reference random benchmarks/out/s24/samples_pressure_*_lookahead6_*.parquet

Each samples file (samples_<tag>_<arm>.parquet: the combinations in the order the arm added them)
gives a design of its first --size combinations; its label is the file name without the seed, and
`seed<S>` in the name pairs designs of one seed. The network is trained on the design's dataset
(the sweeps cached under --out, which must hold them: nothing is solved here) as the workflow
trains it, but with each training seed (cached under --out/retrain/), and scored as
benchmarks/adaptive.py scores it: band points wrong on the paper combinations (`combos`). A
look-ahead design (--lookahead) was chosen on the network of the config's training seed (23), so
its score there carries that network's luck; the other seeds say what its lines are worth.

Output: every score (--out/retrain_<scene>_<size>.csv) and, per label and training seed, the band
points wrong summed over the seeds that have the --reference label too, their ratio to it with a
95% bootstrap interval over those pairs (folds.bootstrap_ratio; in `all`, over the seed x training
seed pairs), and in how many pairs it is worse.
"""

from __future__ import annotations

import argparse
import copy
import re
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq

sys.path.insert(0, str(Path(__file__).resolve().parent))

from adaptive import ROOT, SweepCache, combos_agreement, dataset, load_scene, read_truth_lines, solver_args, train  # noqa: E402
from folds import bootstrap_ratio  # noqa: E402

from budmap.models.portable import outcome_probabilities  # noqa: E402
from budmap.truth import omega_given_shape  # noqa: E402


def label_and_seed(path: Path) -> tuple[str, int]:
    """(the file's name without `seed<S>`, S); SystemExit for a name without one."""
    found = re.search(r"_seed(\d+)", path.stem)
    if not found:
        raise SystemExit(f"{path}: no _seed<S> in its name, so it pairs with nothing")
    return path.stem[: found.start()] + path.stem[found.end():], int(found.group(1))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("samples", type=Path, nargs="+", help="samples_<tag>_<arm>.parquet files of benchmarks/adaptive.py")
    parser.add_argument("--scene", default="pressure")
    parser.add_argument("--config", type=Path, default=ROOT / "config" / "config.yaml")
    parser.add_argument("--out", type=Path, required=True, help="the benchmark's --out: its sweeps/ cache")
    parser.add_argument("--truth-dataset", type=Path, required=True)
    parser.add_argument("--size", type=int, required=True, help="the design's first SIZE combinations")
    parser.add_argument("--training-seeds", type=int, nargs="+", default=[23, 24, 25])
    parser.add_argument("--reference", default="random", help="the label (or the end of one) to divide by")
    args = parser.parse_args(argv)
    for p in [args.truth_dataset, *args.samples]:
        if not p.exists():
            raise SystemExit(f"{p} does not exist")
    designs = []
    for path in args.samples:
        label, seed = label_and_seed(path)
        samples = pq.read_table(path).to_pandas()
        if len(samples) < args.size:
            raise SystemExit(f"{path}: {len(samples)} combinations, fewer than --size {args.size}")
        designs.append((label, seed, samples.iloc[: args.size]))

    # the scene as the benchmark validates it (the adaptive settings do not enter the dataset or training)
    ns = argparse.Namespace(scene=args.scene, config=args.config, c0_steps=None, initial=50, rounds=1, per_round=50,
                            seed=0, explore=None)
    scene, config = load_scene(ns)
    cache = SweepCache(args.out, scene, solver_args(config))
    truth = read_truth_lines(args.truth_dataset)

    for (label, seed, samples), path in zip(designs, args.samples):
        missing = sum(not cache.has(c) for c in samples.to_dict("records"))
        if missing:
            raise SystemExit(f"{path}: {missing} of its first {args.size} combinations are not solved in {cache.dir}")

    rows = []
    for label, seed, samples in designs:
        frame = dataset(cache, samples, config["split"])
        for t in args.training_seeds:
            training = copy.deepcopy(config["training"])
            training["seed"] = t
            net, = train(frame, scene, training, args.out / "retrain" / f"{scene.name}_{scene.c0_per_nm.steps}_t{t}",
                         ("nn_classifier",))
            score = combos_agreement(truth, omega_given_shape(outcome_probabilities(net, truth)))
            rows.append({"label": label, "seed": seed, "training_seed": t, "size": args.size,
                         "wrong_band": score["wrong_band"], "overall": score["overall"], "band": score["band"]})
            print(rows[-1], flush=True)
    table = pd.DataFrame(rows)
    table.to_csv(args.out / f"retrain_{scene.name}_{args.size}.csv", index=False)

    refs = [lab for lab in table["label"].unique() if lab.endswith(args.reference)]
    if len(refs) != 1:
        raise SystemExit(f"--reference {args.reference} matches {refs or 'no label'}; name one")
    wide = table.pivot_table(index=["training_seed", "seed"], columns="label", values="wrong_band")
    summary = []
    for label in wide.columns.drop(refs[0]):
        for t, part in [*((t, wide.loc[[t]]) for t in args.training_seeds), ("all", wide)]:
            both = part[[label, refs[0]]].dropna()
            ours, ref = both[label].to_numpy(), both[refs[0]].to_numpy()
            low, high = bootstrap_ratio(ours, ref) if len(both) > 1 else (np.nan, np.nan)
            summary.append({"label": label, "training_seed": t, "pairs": len(both), "wrong": int(ours.sum()),
                            "reference": int(ref.sum()), "ratio": ours.sum() / max(ref.sum(), 1), "low": low,
                            "high": high, "worse": int((ours > ref).sum())})
    print(pd.DataFrame(summary).round(2).to_string(index=False))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
