"""The command line: start-up loads no heavy package; `budmap sweep` has the library's one fold-passing
default, rejects options that need fold passing without it, and says why nothing converged."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT / "workflow" / "scripts") not in sys.path:
    sys.path.insert(0, str(ROOT / "workflow" / "scripts"))

from budmap import cli  # noqa: E402
from budmap.continuation import default_follow_folds  # noqa: E402
from budmap.dataset import LABEL_POLICIES  # noqa: E402

HEAVY = ("numpy", "pandas", "pyarrow", "scipy", "torch", "sklearn", "xgboost")


def test_start_up_loads_no_heavy_package():
    """`budmap --help` builds the whole parser: a fresh interpreter must not load any of HEAVY."""
    code = f"import sys, budmap.cli as c; c.build_parser(); print([m for m in {HEAVY!r} if m in sys.modules])"
    env = os.environ | {"PYTHONPATH": str(ROOT / "workflow" / "scripts")}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    assert done.stdout.strip() == "[]"
    helped = subprocess.run([sys.executable, "-m", "budmap.cli", "predict", "--help"], capture_output=True, text=True, env=env)
    assert helped.returncode == 0 and "--verify" in helped.stdout and "6r" in helped.stdout


def test_sweep_backends_write_the_same_rows(tmp_path, capsys):
    """budmap sweep --backend numpy and the default (compiled) write the same rows (shapes
    included), and budmap compile reports the kernel ready."""
    import pandas as pd
    import pyarrow.parquet as pq

    tables = {}
    for backend in ("numpy", None):
        out = tmp_path / f"{backend}.parquet"
        argv = ["sweep", "--radius-nm", "50", "--tension-pN-per-nm", "0.02", "--c0-per-nm", "0:0.03:4", "--out", str(out)]
        assert cli.main(argv + (["--backend", backend] if backend else [])) == 0
        tables[backend] = pq.read_table(out).drop(["seconds"]).to_pandas()
    pd.testing.assert_frame_equal(tables["numpy"], tables[None])
    assert cli.main(["compile"]) == 0
    assert "solver kernel" in capsys.readouterr().out


def test_label_policies_spelled_out_agree_with_the_library():
    assert cli.LABEL_POLICIES == LABEL_POLICIES


def test_follow_folds_defaults_to_the_librarys_rule():
    parse = cli.build_parser().parse_args
    base = ["sweep", "--radius-nm", "50", "--tension-pN-per-nm", "0.02", "--out", "x.parquet"]
    assert parse(base).follow_folds is None and parse(base).label_policy is None
    assert parse([*base, "--follow-folds"]).follow_folds is True
    assert parse([*base, "--no-follow-folds"]).follow_folds is False
    assert default_follow_folds("balanced") and not default_follow_folds("paper")


@pytest.mark.parametrize(
    "extra, match",
    [
        (["--no-follow-folds", "--label-policy", "lowest_energy"], "--label-policy lowest_energy needs fold passing; it is off with --no-follow-folds"),
        (["--preset", "paper", "--label-policy", "first"], "needs fold passing; it is off with --preset paper"),
        (["--no-follow-folds", "--folds-out", "f.parquet"], "--folds-out f.parquet needs fold passing"),
    ],
)
def test_options_that_need_fold_passing_are_errors_without_it(tmp_path, capsys, extra, match):
    out = tmp_path / "rows.parquet"
    argv = ["sweep", "--radius-nm", "50", "--tension-pN-per-nm", "0.02", "--c0-per-nm", "0:0.07:2", "--out", str(out), *extra]
    assert cli.main(argv) == 2
    assert match in capsys.readouterr().err
    assert not out.exists()  # refused before any work


def test_sweep_console_says_why_nothing_converged(tmp_path, capsys):
    """1e-3 pN/nm^2 exceeds the Laplace bound 2 x 0.05 / 200 = 5e-4: no shape at c0 = 0, and the
    console line says so (before, only the Parquet message column did)."""
    out = tmp_path / "rows.parquet"
    argv = ["sweep", "--radius-nm", "200", "--tension-pN-per-nm", "0.05", "--pressure-pN-per-nm2", "1e-3",
            "--c0-per-nm", "0:0.07:3", "--out", str(out)]
    assert cli.main(argv) == 0
    printed = capsys.readouterr().out
    first = printed.splitlines()[0]
    assert first.startswith("0/3 grid points converged (0 omega); no shape from c0 = 0 1/nm")
    assert "exceeds 2 tension / radius = 0.0005" in first
    assert printed.splitlines()[1] == "0 folds"  # fold passing on by default; no dangling colon


def test_summaries_by_hand():
    class Fold:
        kind, c0_per_nm = "upper", 0.0304

    assert cli.folds_summary([]) == "0 folds"
    assert cli.folds_summary([Fold()]) == "1 fold(s): upper at c0 = 0.0304 1/nm"
    rows = [{"c0_per_nm": c, "converged": c < 0.02, "omega": (c > 0.01) if c < 0.02 else None,
             "label": ("omega" if c > 0.01 else "hill") if c < 0.02 else None, "height_nm": 10.0, "neck_radius_nm": 5.0,
             "max_psi_deg": 95.0, "status": "converged" if c < 0.02 else "max_nodes",
             "message": "" if c < 0.02 else "mesh limit"} for c in (0.0, 0.01, 0.015, 0.02, 0.03)]
    assert cli.sweep_summary(rows) == "3/5 grid points converged (1 omega); no shape from c0 = 0.02 1/nm: max_nodes: mesh limit"
    # with outcomes (a real sweep's rows), the end reads as predict --verify reads it; verbose adds the solver's words
    for r in rows:
        r["outcome"] = "closed_neck" if not r["converged"] else r["label"]
    assert cli.sweep_summary(rows).endswith("no shape from c0 = 0.02 1/nm: closed_neck, the neck closes past the snap-through")
    assert cli.sweep_summary(rows, verbose=True).endswith("the neck closes past the snap-through: max_nodes: mesh limit")


def test_sweep_table_prints_a_row_per_grid_point(tmp_path, capsys):
    out = tmp_path / "rows.parquet"
    argv = ["sweep", "--radius-nm", "50", "--tension-pN-per-nm", "0.02", "--c0-per-nm", "0:0.06:4", "--table",
            "--out", str(out)]
    assert cli.main(argv) == 0
    lines = capsys.readouterr().out.splitlines()
    header = next(i for i, line in enumerate(lines) if line.split()[:2] == ["c0_per_nm", "outcome"])
    rows = lines[header + 1:header + 5]
    assert len(rows) == 4 and float(rows[0].split()[0]) == 0.0 and rows[0].split()[1] == "hill"
    assert "other_branches" in lines[header]


# A hurried user's slips: each ends in exit 2 with the value, its unit and what was probably meant,
# before any work (no solve: budmap.steps.initial_shape would be the first) and with nothing written.
SLIPS = [
    (["sweep", "--radius-nm", "0.06", "--tension-pN-per-nm", "0.02"], ["--radius-nm 0.06", "no membrane's patch radius",
                                                                       "was it in µm? 0.06 µm = 60 nm"]),
    (["sweep", "--radius-nm", "45", "--tension-pN-per-nm", "20"], ["--tension-pN-per-nm 20", "was it in µN/m? 20 µN/m = 0.02 pN/nm"]),
    (["sweep", "--radius-nm", "45", "--tension-pN-per-nm", "0.02", "--pressure-pN-per-nm2", "100"],
     ["--pressure-pN-per-nm2 100", "was it in Pa?"]),
    (["sweep", "--radius-nm", "2e6", "--tension-pN-per-nm", "0.02"], ["--radius-nm 2e+06", "100 µm"]),
    (["sweep", "--radius-nm", "45", "--tension-pN-per-nm", "0.02", "--c0-per-nm", "0:30:5"],
     ["--c0-per-nm '0:30:5'", "was it in 1/µm? 30 1/µm = 0.03 1/nm"]),
    (["predict", "--models-dir", "MODELS", "--radius-nm", "0.06", "--tension-pN-per-nm", "0.02", "--c0-per-nm",
      "0:0.07:10"], ["--radius-nm 0.06", "was it in µm? 0.06 µm = 60 nm"]),
]


@pytest.mark.parametrize("argv, words", SLIPS, ids=[" ".join(a[:3]) + "..." + a[-1] for a, _ in SLIPS])
def test_slips_are_refused_before_any_work(tmp_path, monkeypatch, capsys, argv, words):
    import budmap.steps

    def boom(*a, **k):
        raise AssertionError("a solve started on a slip")

    monkeypatch.setattr(budmap.steps, "initial_shape", boom)
    out = tmp_path / "rows.parquet"
    argv = [a.replace("MODELS", str(tmp_path)) for a in argv]
    argv += ["--out", str(out)] if argv[0] == "sweep" else []
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    for text in words:
        assert text in err, err
    assert not out.exists() and list(tmp_path.iterdir()) == []
