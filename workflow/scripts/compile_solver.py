"""Compile the solver kernel, or load it from numba's cache, before any job solves: a solve job
then finds it cached (budmap.compiled). Writes what happened as JSON."""

import json
import logging
from pathlib import Path

from budmap.joblog import run_logged


def main(smk) -> None:
    from budmap import compiled

    info = compiled.warm(logging.getLogger("compile_solver"))
    Path(smk.output[0]).write_text(json.dumps(info, indent=1, sort_keys=True) + "\n")


run_logged(main, snakemake)  # noqa: F821 (injected by Snakemake)
