"""Adaptive against random sampling over seeds: paired ratios of band disagreements, the random
arm's learning curve, and the random size an adaptive run is worth.

    python benchmarks/adaptive_summary.py benchmarks/out/adaptive/results_*.csv

Reads the results CSVs of benchmarks/adaptive.py (one per scene x seed x explore share; a file
without the `explore` column takes it from its name, `_explore<E>`, and is skipped without one).
For one classifier (--model, default the network) and one truth (--truth, default `combos`, the
default run's paper combinations), the band points wrong (within 2 c0 steps of a label change):

- `ratios`: per scene, adaptive schedule (`initial+rounds x per_round`, and the acquisition
  where it is not the classifiers', e.g. ` oracle`), explore share and size,
  the band points wrong of adaptive over those of random of the same seeds and size, both summed
  over the seeds, with a 95% percentile bootstrap interval over the seeds (a seed's two arms
  drawn together; folds.bootstrap_ratio). "At most half the band disagreements" is a ratio of
  0.5 or less.
- `curve`: per scene, the random arm's learning curve, the band points wrong summed over the seeds
  that have every size ~ n^b (least squares on log-log), with the same interval; 2^b is what
  doubling a random design leaves of its band disagreements. A resampled sum of 0 (the slice's
  few band points) counts as 1, as in the ratios' denominators.
- `worth`: the random size the adaptive runs are worth on that curve, n ratio^(1/b); "half" at
  size n asks for n 2^(-1/b). Past the curve's largest size both extrapolate the power law.
- `picks`: how much of the network's error each round's new lines hold: their band points wrong
  per line under the network trained before them, over that network's per line on the truth
  (a uniform draw of lines: 1 is what random picks hold), summed over seeds and, in `all`,
  over the rounds (network and `combos` only).

Random rows repeat across files of one seed (the random arm does not depend on explore); they
are kept once, and files that disagree on them are an error.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))

from folds import bootstrap_ratio  # noqa: E402

KEY = ["scene", "seed", "design", "explore", "arm", "size"]
PICKS = ["new_lines_wrong", "wrong_per_line"]
"""Columns of the picks table (results written since 18 Dec 2026; older files leave them empty)."""


def read(paths: list[Path], model: str, truth: str) -> pd.DataFrame:
    parts = []
    for path in paths:
        frame = pd.read_csv(path)
        if "explore" not in frame:
            found = re.search(r"_explore([0-9.]+?)(?:_|\.csv$)", path.name)
            if not found:
                print(f"skipped {path}: no explore column or _explore<E> in its name", file=sys.stderr)
                continue
            frame["explore"] = float(found.group(1))
        frame["design"] = design(frame)
        parts.append(frame[(frame["model"] == model) & (frame["truth"] == truth)])
    if not parts:
        raise SystemExit("no results with an explore share among the files given")
    rows = pd.concat(parts, ignore_index=True).reindex(columns=KEY + ["round", "wrong_band", *PICKS])
    rows.loc[rows["arm"] == "random", ["design", "explore"]] = [None, np.nan]  # one random arm per seed
    dup = rows.groupby(KEY, dropna=False)["wrong_band"].nunique()
    if (dup > 1).any():
        raise SystemExit(f"files disagree on {dup[dup > 1].index.tolist()}")
    return rows.drop_duplicates(KEY).reset_index(drop=True)


def design(frame: pd.DataFrame) -> str:
    """The adaptive arm's schedule, `initial+rounds x per_round`, from its rows' sizes and rounds."""
    sizes = frame[frame["arm"] == "adaptive"].groupby("round")["size"].first().sort_index()
    per_round = int(sizes.iloc[1] - sizes.iloc[0]) if len(sizes) > 1 else 0
    plan = f"{int(sizes.iloc[0])}+{len(sizes) - 1}x{per_round}"
    # another acquisition on the same schedule (adaptive.py --oracle-pool-seeds: `oracle`) is another design
    acquisition = set(frame.loc[frame["arm"] == "adaptive", "acquisition"]) if "acquisition" in frame else set()
    return plan + "".join(f" {a}" for a in sorted(acquisition - {"classifiers"}))


def learning_curve(rows: pd.DataFrame) -> pd.DataFrame:
    out = []
    for scene, g in rows[rows["arm"] == "random"].groupby("scene"):
        table = g.pivot_table(index="seed", columns="size", values="wrong_band").dropna()  # seeds with every size
        if table.shape[1] < 3 or len(table) < 2:
            continue
        logn = np.log(table.columns.to_numpy(dtype=float))
        counts = table.to_numpy(dtype=float)
        b = np.polyfit(logn, np.log(counts.sum(axis=0)), 1)[0]
        # the seeds drawn with replacement, as bootstrap_ratio draws its pairs (a sum of 0 counts as 1)
        idx = np.random.default_rng(0).integers(0, len(counts), size=(10000, len(counts)))
        slopes = np.polyfit(logn, np.log(np.maximum(counts[idx].sum(axis=1), 1)).T, 1)[0]
        lo, hi = np.percentile(slopes, [2.5, 97.5])
        out.append({"scene": scene, "seeds": len(table), "sizes": " ".join(map(str, table.columns)),
                    "b": b, "b_low": lo, "b_high": hi, "doubling": 2**b})
    return pd.DataFrame(out)


def ratios(rows: pd.DataFrame, curve: pd.DataFrame) -> pd.DataFrame:
    random = rows[rows["arm"] == "random"].set_index(["scene", "seed", "size"])["wrong_band"]
    slope = curve.set_index("scene")["b"] if len(curve) else pd.Series(dtype=float)
    out = []
    for (scene, plan, explore, size), g in rows[rows["arm"] == "adaptive"].groupby(["scene", "design", "explore", "size"]):
        paired = g[[(scene, s, size) in random.index for s in g["seed"]]]
        if paired.empty:
            continue
        a = paired["wrong_band"].to_numpy(dtype=float)
        r = random.loc[[(scene, s, size) for s in paired["seed"]]].to_numpy(dtype=float)
        ratio = a.sum() / r.sum()
        lo, hi = bootstrap_ratio(a, r) if len(a) > 1 else (np.nan, np.nan)
        row = {"scene": scene, "design": plan, "explore": explore, "size": size, "seeds": len(a),
               "adaptive": int(a.sum()), "random": int(r.sum()), "ratio": ratio, "ratio_low": lo, "ratio_high": hi,
               "worse_than_random": int((a > r).sum())}
        if scene in slope.index:
            b = slope[scene]
            row["worth"] = size * ratio ** (1 / b)
            row["half_needs"] = size * 2 ** (-1 / b)
        out.append(row)
    return pd.DataFrame(out)


def picks(rows: pd.DataFrame) -> pd.DataFrame:
    """Per scene, arm (design, explore) and size: the network's band points wrong per newly added
    line, under the network trained before it, over the same network's per truth line (a uniform
    draw), both summed over the seeds that have them. 1 is what random lines hold."""
    out = []
    for (scene, arm, plan, explore), g in rows.groupby(["scene", "arm", "design", "explore"], dropna=False):
        g = g.sort_values("size")
        before = g.groupby("seed")["wrong_per_line"].shift()
        g = g.assign(before=before).dropna(subset=["new_lines_wrong", "before"])
        if g.empty:  # results written before the columns
            continue
        label = arm if arm == "random" else f"{plan} explore {explore:g}"
        for size, h in [*g.groupby("size"), ("all", g)]:
            out.append({"scene": scene, "arm": label, "size": size, "seeds": h["seed"].nunique(),
                        "new_lines_wrong": h["new_lines_wrong"].mean(), "truth_lines_wrong": h["before"].mean(),
                        "held": h["new_lines_wrong"].sum() / h["before"].sum()})
    return pd.DataFrame(out)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("results", type=Path, nargs="+", help="results_*.csv of benchmarks/adaptive.py")
    parser.add_argument("--model", default="nn_classifier", help="classifier scored (xgb or nn_classifier)")
    parser.add_argument("--truth", default="combos", help="truth scored (combos or slice)")
    args = parser.parse_args(argv)
    rows = read(args.results, args.model, args.truth)
    label = rows["design"].fillna("") + " explore " + rows["explore"].map("{:g}".format)
    wide = rows.assign(arm=np.where(rows["arm"] == "random", "random", label))
    print(f"band points wrong, {args.model} on {args.truth} (scene x seed; columns arm, size):")
    print(wide.pivot_table(index=["scene", "seed"], columns=["arm", "size"], values="wrong_band").to_string(
        float_format="{:.0f}".format))
    curve = learning_curve(rows)
    print("\ncurve: random arm, band wrong summed over seeds ~ n^b (95% bootstrap interval over seeds):")
    print(curve.to_string(index=False, float_format="{:.3f}".format) if len(curve) else "  (no seed with 3 random sizes)")
    table = ratios(rows, curve)
    print("\nratios: adaptive / random at equal size, summed over seeds (95% bootstrap interval);"
          " worth: the random size on the curve; half_needs: the random size with half of random's disagreements:")
    print(table.to_string(index=False, float_format="{:.2f}".format))
    held = picks(rows) if (args.model, args.truth) == ("nn_classifier", "combos") else []  # new_lines_wrong: the network's
    if len(held):
        print("\npicks: band points wrong per new line under the network before it, over that network's per truth line"
              " (held; 1: a random line's share):")
        print(held.to_string(index=False, float_format="{:.2f}".format))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
