"""Train one shape regressor of the scene (wildcard `variant`); write the model and its metrics."""

import logging

from budmap.dataset import read_dataset
from budmap.joblog import run_logged
from budmap.models.train import train_regressor, write_metrics


def main(smk) -> None:
    model, scores = train_regressor(
        read_dataset(smk.input.dataset), smk.params.features, smk.wildcards.variant, smk.params.training, smk.threads
    )
    model.save(smk.output.model)
    write_metrics(scores, smk.output.metrics, smk.wildcards.scene)
    test = scores["test"]["all"]
    logging.info("regressor_%s: %.1f s, test MAE %s nm, normalised error %s", smk.wildcards.variant, scores["train_seconds"], test["mae_nm"], test["normalised_error"])


run_logged(main, snakemake)  # noqa: F821 (injected by Snakemake)
