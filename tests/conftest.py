"""Fixtures shared across test modules."""

from __future__ import annotations

from pathlib import Path

import pytest
from workflow_helpers import SOLVER_BENCHMARK, copy_repo, snakemake


@pytest.fixture(scope="session")
def smoke_run(tmp_path_factory) -> Path:
    """One -j2 run of the whole DAG on config/smoke.yaml in a copy of the repository, and its
    report, for the tests that only read its outputs (tests/test_workflow.py, test_figures.py):
    one run instead of one per module (each takes minutes). A stand-in solver benchmark table
    lets the speed/accuracy figure join the targets."""
    repo = copy_repo(tmp_path_factory.mktemp("smoke"))
    (repo / "benchmarks" / "out").mkdir(parents=True)
    SOLVER_BENCHMARK.to_csv(repo / "benchmarks" / "out" / "solver.csv", index=False)
    done = snakemake(repo, "-j2", "--configfile", "config/smoke.yaml")
    assert done.returncode == 0, done.stderr[-5000:]
    report = snakemake(repo, "--configfile", "config/smoke.yaml", "--report", "results/report.html")
    assert report.returncode == 0, report.stderr[-5000:]
    return repo
