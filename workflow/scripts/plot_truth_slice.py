"""Draw each classifier's predicted outcome regions over the solver's outcomes on the truth slice."""

import json
import logging

from budmap.joblog import run_logged
from budmap.models.io import load_for_evaluation
from budmap.models.portable import outcome_probabilities
from budmap.plots.common import save
from budmap.plots.truth_slice import plot_truth_slice
from budmap.truth import read_slice


def main(smk) -> None:
    frame = read_slice(smk.input.slice)
    summary = json.loads(open(smk.input.agreement).read())
    probabilities = {}
    for path in (p for p in smk.input.models if not p.endswith(".meta.json")):
        classifier = load_for_evaluation(path)
        probabilities[classifier.name] = outcome_probabilities(classifier, frame)
    fig = plot_truth_slice(
        frame, probabilities, summary["classifiers"], summary["at"], smk.wildcards.scene,
        smk.params.threshold, smk.params.band_steps, summary["slice"]["preset"],
    )
    save(fig, smk.output.png, smk.output.pdf)
    logging.info("wrote %s and %s", smk.output.png, smk.output.pdf)


run_logged(main, snakemake)  # noqa: F821 (injected by Snakemake)
