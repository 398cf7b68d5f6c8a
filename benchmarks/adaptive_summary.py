"""Adaptive against random sampling over seeds: paired ratios of band disagreements, the random
arm's learning curve, and the random size an adaptive run is worth.

    python benchmarks/adaptive_summary.py benchmarks/out/adaptive/results_*.csv

Reads the results CSVs of benchmarks/adaptive.py (one per scene x seed x explore share; a file
without the `explore` column takes it from its name, `_explore<E>`, and is skipped without one).
For one classifier (--model, default the network) and one truth (--truth, default `combos`, the
default run's paper combinations), the band points wrong (within 2 c0 steps of a label change):

- `ratios`: per scene, adaptive schedule (`initial+rounds x per_round`), explore share and size,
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
    rows = pd.concat(parts, ignore_index=True)[KEY + ["wrong_band"]]
    rows.loc[rows["arm"] == "random", ["design", "explore"]] = [None, np.nan]  # one random arm per seed
    dup = rows.groupby(KEY, dropna=False)["wrong_band"].nunique()
    if (dup > 1).any():
        raise SystemExit(f"files disagree on {dup[dup > 1].index.tolist()}")
    return rows.drop_duplicates(KEY).reset_index(drop=True)


def design(frame: pd.DataFrame) -> str:
    """The adaptive arm's schedule, `initial+rounds x per_round`, from its rows' sizes and rounds."""
    sizes = frame[frame["arm"] == "adaptive"].groupby("round")["size"].first().sort_index()
    per_round = int(sizes.iloc[1] - sizes.iloc[0]) if len(sizes) > 1 else 0
    return f"{int(sizes.iloc[0])}+{len(sizes) - 1}x{per_round}"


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
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
