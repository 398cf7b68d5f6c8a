"""Fixtures shared across test modules."""

from __future__ import annotations

import threading
from pathlib import Path

import pytest
from workflow_helpers import SOLVER_BENCHMARK, copy_repo, snakemake

SMOKE_TIMEOUT_S = 1500
"""A hang guard for the smoke run (about 4 minutes alone; it starts with the session, beside the
SLURM runs and the first test modules)."""


class _SmokeRun:
    """The smoke run in a background thread: one -j2 run of the whole DAG on config/smoke.yaml in
    a copy of the repository, then its report. A stand-in solver benchmark table lets the
    speed/accuracy figure join the targets."""

    def __init__(self, base: Path):
        self.repo = copy_repo(base)
        (self.repo / "benchmarks" / "out").mkdir(parents=True)
        SOLVER_BENCHMARK.to_csv(self.repo / "benchmarks" / "out" / "solver.csv", index=False)
        self.results: dict = {}
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        smoke = ("--configfile", "config/smoke.yaml")
        self.results["run"] = done = snakemake(self.repo, "-j2", *smoke, timeout=SMOKE_TIMEOUT_S)
        if done.returncode == 0:
            self.results["report"] = snakemake(self.repo, *smoke, "--report", "results/report.html")

    def finish(self) -> Path:
        self.thread.join()
        done, report = self.results.get("run"), self.results.get("report")
        assert done is not None, "the smoke run raised (timed out?); see the captured stderr"
        assert done.returncode == 0, done.stderr[-5000:]
        assert report is not None and report.returncode == 0, (report.stderr if report else "")[-5000:]
        return self.repo


_STARTED: dict[str, _SmokeRun] = {}


def _smoke(tmp_path_factory) -> _SmokeRun:
    if "smoke" not in _STARTED:
        _STARTED["smoke"] = _SmokeRun(tmp_path_factory.mktemp("smoke"))
    return _STARTED["smoke"]


@pytest.fixture(scope="session", autouse=True)
def start_long_runs(request, tmp_path_factory):
    """Start the session's long subprocess runs with its first test, when selected tests need
    them: the smoke run (smoke_run) and tests/test_slurm.py's Snakemake runs. They run beside the
    other tests (the SLURM ones mostly wait on sbatch and status checks), and their fixtures then
    wait for them: minutes off the suite on two cores."""
    items = request.session.items
    if any("smoke_run" in item.fixturenames for item in items):
        _smoke(tmp_path_factory)
    slurm = next((item.module for item in items if item.path.name == "test_slurm.py"), None)
    started = slurm.start_runs(tmp_path_factory) if slurm is not None else {}
    yield
    for run in started.values():
        run.stop()


@pytest.fixture(scope="session")
def smoke_run(tmp_path_factory) -> Path:
    """The smoke run's repository copy, for the tests that only read its outputs
    (tests/test_workflow.py, test_figures.py): one run instead of one per module (each takes
    minutes)."""
    return _smoke(tmp_path_factory).finish()
