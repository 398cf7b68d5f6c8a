"""Run the workflow in a throw-away copy of the repository (tests must not touch results/)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import threading
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT / "workflow" / "scripts") not in sys.path:
    sys.path.insert(0, str(ROOT / "workflow" / "scripts"))

WORKFLOW_PATHS = ("Snakefile", "workflow", "config", "resources", "envs", "profiles")
"""What a run needs: the workflow, its configs, the paper's combinations, the envs and the
profiles (profiles/default is the workflow profile Snakemake reads by itself)."""

SNAKEMAKE_TIMEOUT_S = 600

SOLVER_BENCHMARK = pd.DataFrame(
    {
        "preset": ["fast", "balanced", "reference"],
        "seconds_per_step": [0.02, 0.08, 0.9],
        "max_error_nm": [4.0, 0.6, 0.0],
        "median_error_nm": [0.9, 0.1, 0.0],
        "label_agreement": [0.98, 0.998, 1.0],
        "fraction_converged": [0.9, 0.95, 0.97],
    }
)
"""A made-up solver benchmark table in benchmarks/solver.py's columns (figure tests only)."""


def copy_repo(dest: Path) -> Path:
    dest.mkdir(parents=True, exist_ok=True)
    ignore = shutil.ignore_patterns("__pycache__", "results", ".snakemake")
    for name in WORKFLOW_PATHS:
        src = ROOT / name
        if src.is_dir():
            shutil.copytree(src, dest / name, ignore=ignore)
        else:
            shutil.copy2(src, dest / name)
    return dest


def snakemake_command(*args: str) -> list[str]:
    return [sys.executable, "-m", "snakemake", *args]


def run_env() -> dict[str, str]:
    # One BLAS thread per job, as on the shared 2-core machine; the solve rule sets it too.
    return {**os.environ, "OMP_NUM_THREADS": "1"}


BACKGROUND_NICE = ("nice", "-n", "10")
"""The session's background runs yield the CPU to the test in progress: on two cores the tests
then keep one core while the runs take the other, and the runs, not one test at a time, end the
session (tests/conftest.py orders the tests that read them last)."""


def snakemake(
    cwd: Path, *args: str, timeout: int = SNAKEMAKE_TIMEOUT_S, background: bool = False
) -> subprocess.CompletedProcess:
    command = [*BACKGROUND_NICE, *snakemake_command(*args)] if background else snakemake_command(*args)
    return subprocess.run(command, cwd=cwd, env=run_env(), capture_output=True, text=True, timeout=timeout)


class InBackground:
    """fn() run in a daemon thread from now on (a test's long subprocess runs, started with the
    session by tests/conftest.py); result() waits for it and returns its value, or raises what it
    raised."""

    def __init__(self, fn: Callable[[], object]):
        self._out: dict = {}
        self._thread = threading.Thread(target=self._run, args=(fn,), daemon=True)
        self._thread.start()

    def _run(self, fn) -> None:
        try:
            self._out["value"] = fn()
        except BaseException as exc:  # handed to result()
            self._out["error"] = exc

    def result(self):
        self._thread.join()
        if "error" in self._out:
            raise self._out["error"]
        return self._out["value"]


_BACKGROUND: dict[str, InBackground] = {}


def in_background_once(name: str, make: Callable[[], Callable[[], object]]) -> InBackground:
    """The session's one background run called `name`: started the first time it is asked for,
    with the function make() returns (make runs only then); the same run every time after."""
    if name not in _BACKGROUND:
        _BACKGROUND[name] = InBackground(make())
    return _BACKGROUND[name]


def comparable(frame: pd.DataFrame) -> pd.DataFrame:
    """A dataset without its wall times, profiles flattened into columns, for assert_frame_equal."""
    out = frame.drop(columns=["seconds", "r_nm", "z_nm"]).reset_index(drop=True)
    for column in ("r_nm", "z_nm"):
        profiles = np.stack(frame[column].to_numpy())
        out = pd.concat(
            [out, pd.DataFrame(profiles, columns=[f"{column}_{i}" for i in range(profiles.shape[1])])], axis=1
        )
    return out
