"""The paper's parameter combinations (resources/paper_combos_{scene}.csv) as the benchmarks pick them,
and where their tables go."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

RESOURCES = Path(__file__).resolve().parents[1] / "resources"
COLUMNS = ["radius_nm", "tension_pN_per_nm", "pressure_pN_per_nm2", "rigidity_ratio"]
SCENES = ("pressure", "rigidity")


def paper_combinations(combos: int = 0, seed: int = 11, tables: list[Path] | None = None):
    """(scene, paper_index, {column: value}) per combination: those of earlier benchmark tables
    (their scene and paper_index columns) if given, else `combos` sampled (half per scene, with
    `seed`), else all 830."""
    wanted = None
    if tables:
        wanted = pd.DataFrame(paper_combination_keys(tables), columns=["scene", "paper_index"])
    out = []
    for scene in SCENES:
        df = pd.read_csv(RESOURCES / f"paper_combos_{scene}.csv")
        if wanted is not None:
            df = df[df["paper_index"].isin(wanted.loc[wanted["scene"] == scene, "paper_index"])]
        elif combos:
            df = df.sample(n=min(len(df), combos // 2), random_state=seed)
        out += [(scene, int(r["paper_index"]), {k: float(r[k]) for k in COLUMNS}) for _, r in df.iterrows()]
    return out


def paper_combination_keys(tables: list[Path]) -> list[tuple[str, int]]:
    """(scene, paper_index) of every combination in earlier benchmark tables, once each."""
    keys = pd.concat([pd.read_csv(p)[["scene", "paper_index"]] for p in tables]).drop_duplicates()
    return [(str(s), int(i)) for s, i in keys.itertuples(index=False)]


def write_table(df: pd.DataFrame, out: Path | None) -> None:
    if out:
        out.parent.mkdir(parents=True, exist_ok=True)
        df.to_csv(out, index=False)
