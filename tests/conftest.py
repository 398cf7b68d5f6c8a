"""Fixtures shared across test modules, and the start of the session's long runs."""

from __future__ import annotations

from functools import partial
from pathlib import Path

import pytest
from workflow_helpers import SOLVER_BENCHMARK, InBackground, copy_repo, in_background_once, snakemake

SMOKE_TIMEOUT_S = 1500
"""A hang guard for the smoke run (about 4 minutes alone; it starts with the session, beside the
other long runs and the first test modules)."""

def _smoke_run(base: Path) -> tuple[Path, object, object]:
    """One -j2 run of the whole DAG on config/smoke.yaml in a copy of the repository, then its
    report. A stand-in solver benchmark table lets the speed/accuracy figure join the targets."""
    repo = copy_repo(base)
    (repo / "benchmarks" / "out").mkdir(parents=True)
    SOLVER_BENCHMARK.to_csv(repo / "benchmarks" / "out" / "solver.csv", index=False)
    smoke = ("--configfile", "config/smoke.yaml")
    done = snakemake(repo, "-j2", *smoke, timeout=SMOKE_TIMEOUT_S, background=True)
    report = snakemake(repo, *smoke, "--report", "results/report.html", background=True) if done.returncode == 0 else None
    return repo, done, report


def _start_smoke(tmp_path_factory) -> InBackground:
    return in_background_once("smoke", lambda: partial(_smoke_run, tmp_path_factory.mktemp("smoke")))


LONG_RUN_FIXTURES = frozenset({"smoke_run", "runs"})
"""The fixtures that wait for a background run: conftest's smoke run, tests/test_slurm.py's runs."""


def pytest_collection_modifyitems(config, items):
    """The tests that wait for a background run go last, in their order: the others run first,
    on one core, while the runs (at a lower priority) take the other. Run in module order
    instead, the session waited for the smoke run in test_figures.py and then ran its last
    modules on one core with the other idle."""
    def waits(item) -> bool:
        return bool(LONG_RUN_FIXTURES & set(getattr(item, "fixturenames", ()))) or \
            item.get_closest_marker("reads_background_run") is not None
    items[:] = [i for i in items if not waits(i)] + [i for i in items if waits(i)]


@pytest.fixture(scope="session", autouse=True)
def start_long_runs(request, tmp_path_factory):
    """Start the session's long subprocess runs with its first test, where selected tests need
    them: the smoke run (smoke_run), and whatever a selected test module starts in its own
    `start_long_runs(tmp_path_factory, items)` (tests/test_slurm.py's SLURM runs,
    tests/test_workflow.py's README scene). They run beside the other tests (the SLURM ones mostly
    wait on sbatch), and the fixtures that read them wait for them: minutes off the suite on two
    cores. Whatever is still running at the end is stopped."""
    items = request.session.items
    starts = any("smoke_run" in item.fixturenames for item in items) or any(
        hasattr(item.module, "start_long_runs") for item in items)
    if starts:
        # The solver kernel first (compiled once, or loaded from numba's cache): the runs' jobs
        # import this install's budmap and load it, instead of compiling it beside the tests.
        from budmap import compiled

        compiled.warm()
    if any("smoke_run" in item.fixturenames for item in items):
        _start_smoke(tmp_path_factory)
    modules = {item.module: [i for i in items if i.module is item.module] for item in items}
    started = []
    for module, selected in modules.items():
        if hasattr(module, "start_long_runs"):
            started += module.start_long_runs(tmp_path_factory, selected)
    yield
    for run in started:
        run.stop()


@pytest.fixture(scope="session")
def smoke_run(tmp_path_factory) -> Path:
    """The smoke run's repository copy, for the tests that only read its outputs
    (tests/test_workflow.py, test_figures.py): one run instead of one per module (each takes
    minutes)."""
    repo, done, report = _start_smoke(tmp_path_factory).result()
    assert done.returncode == 0, done.stderr[-5000:]
    assert report is not None and report.returncode == 0, (report.stderr if report else "")[-5000:]
    return repo
