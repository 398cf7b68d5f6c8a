"""Infer the parameter sets that reproduce one observed profile (budmap infer) and write them."""

import logging
from pathlib import Path

from budmap.inverse import infer
from budmap.inverse_report import write_outputs
from budmap.observation import read_profile
from budmap.joblog import run_logged
from budmap.presets import get_preset


def main(smk) -> None:
    models_dir = Path(smk.input.regressor).parent
    result = infer(models_dir, read_profile(smk.input.profile), smk.params.sigma_nm, smk.params.fit_offset,
                   get_preset(smk.params.preset, backend=smk.params.backend), seed=smk.params.seed)
    fit = write_outputs(result, smk.output.fit, smk.output.members, smk.output.figure, None, smk.wildcards.name)
    logging.info("%s: %s (%d consistent, best rms %s nm, %.1f s)", smk.wildcards.name, fit["message"],
                 fit["n_consistent"], fit["rms_nm"], fit["seconds"])


run_logged(main, snakemake)  # noqa: F821 (injected by Snakemake)
