"""Train the scene's PyTorch outcome classifier; write the state_dict, its sidecar and its metrics."""

import logging

from budmap.dataset import read_dataset
from budmap.joblog import run_logged
from budmap.models.train import train_classifier, write_metrics


def main(smk) -> None:
    model, scores = train_classifier(
        read_dataset(smk.input.dataset), smk.params.features, "nn_classifier", smk.params.training, smk.threads
    )
    model.save(smk.output.model)
    write_metrics(scores, smk.output.metrics, smk.wildcards.scene)
    test = scores["test"] or {}
    recall = {c: v["recall"] for c, v in test.get("per_class", {}).items()}
    binary = (test.get("binary_hill_omega") or {}).get("auprc")
    logging.info("nn_classifier: %.1f s, classes %s, test recall %s, hill/omega AUPRC %s -> %s",
                 scores["train_seconds"], scores["classes"], recall, binary, smk.output.model)


run_logged(main, snakemake)  # noqa: F821 (injected by Snakemake)
