"""A workflow job's log file: what its script says, its warnings, and the error that ends it.

Snakemake answers a failed job with "check log file(s) for error details", so the rule's log
must hold the error, and the console should show it too. (Before, some scripts left the
traceback out of their log; others sent stderr to the log, which took it off the console.)
Imports nothing but the standard library: every job script calls it first.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import Any

FORMAT = "%(asctime)s %(message)s"


def run_logged(main: Callable[[Any], None], smk: Any) -> None:
    """Call main(smk) with logging (and Python warnings) going to the job's log, smk.log[0].

    An exception that ends the job is written there with its traceback, then raised on, so that
    Snakemake still sees the job fail and prints it too.
    """
    logging.basicConfig(filename=smk.log[0], filemode="w", level=logging.INFO, format=FORMAT, force=True)
    logging.captureWarnings(True)
    try:
        main(smk)
    except BaseException as error:
        logging.getLogger(__name__).exception("job failed: %s: %s", type(error).__name__, error)
        raise
