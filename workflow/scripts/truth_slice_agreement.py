"""Agreement of each classifier with the solver's own outcomes on the truth slice -> metrics JSON:
over every slice point with a physical outcome (the target), and on hill/omega points alone. The
best classifier is named by the one rule every output uses (budmap.scan.best_classifier, on the
classifiers' test metrics), and its agreement is what meets the target or not."""

import json
import logging
from pathlib import Path

from budmap.joblog import run_logged
from budmap.models.io import load_for_evaluation
from budmap.models.portable import outcome_probabilities
from budmap.scan import BEST_RULE, best_classifier
from budmap.truth import read_slice, slice_scores


def main(smk) -> None:
    frame = read_slice(smk.input.slice)
    models = [path for path in smk.input.models if not path.endswith(".meta.json")]
    scores = {}
    for path in models:
        classifier = load_for_evaluation(path)
        table = outcome_probabilities(classifier, frame)
        scores[classifier.name] = slice_scores(frame, table, smk.params.threshold, smk.params.band_steps) | {"model": path}
        logging.info("%s: %s", classifier.name, scores[classifier.name])
    rated = {name: s["overall_outcome"] for name, s in scores.items() if s["overall_outcome"] is not None}
    best, why = best_classifier({name: json.loads(Path(m).read_text()) for name, m in
                                 zip(smk.params.classifiers, smk.input.metrics)})
    out = {
        "scene": smk.wildcards.scene,
        "at": dict(smk.params.at),
        "slice": {
            "tension_pN_per_nm": sorted(set(frame["tension_pN_per_nm"].round(12))),
            "c0_steps": int(frame["step"].nunique()),
            "preset": smk.params.preset,
        },
        "threshold": smk.params.threshold,
        "band_steps": smk.params.band_steps,
        "classifiers": scores,
        "best": best,
        "best_rule": BEST_RULE,
        "no_best": why or None,
        "target_overall": smk.params.target,  # on overall_outcome: every point with a physical outcome
        "meets_target": None if best not in rated else bool(rated[best] >= smk.params.target),
    }
    Path(smk.output[0]).write_text(json.dumps(out, indent=2) + "\n")
    logging.info("best %s, meets target %s", best, out["meets_target"])


run_logged(main, snakemake)  # noqa: F821 (injected by Snakemake)
