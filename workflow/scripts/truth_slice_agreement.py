"""Agreement of each classifier with the solver's own labels on the truth slice -> metrics JSON."""

import json
import logging
import sys
from pathlib import Path

from budmap.models.io import load_classifier
from budmap.truth import agreement, read_slice


def main(smk) -> None:
    logging.basicConfig(filename=smk.log[0], filemode="w", level=logging.INFO, format="%(asctime)s %(message)s")
    sys.stderr = open(smk.log[0], "a")
    frame = read_slice(smk.input.slice)
    models = [path for path in smk.input.models if not path.endswith(".meta.json")]
    scores = {}
    for path in models:
        classifier = load_classifier(path)
        scores[classifier.name] = agreement(
            frame, classifier.predict_proba(frame), smk.params.threshold, smk.params.band_steps
        ) | {"model": path}
        logging.info("%s: %s", classifier.name, scores[classifier.name])
    rated = {name: s["overall"] for name, s in scores.items() if s["overall"] is not None}
    best = max(rated, key=rated.get) if rated else None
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
        "target_overall": smk.params.target,
        "meets_target": None if best is None else bool(rated[best] >= smk.params.target),
    }
    Path(smk.output[0]).write_text(json.dumps(out, indent=2) + "\n")
    logging.info("best %s, meets target %s", best, out["meets_target"])


main(snakemake)  # noqa: F821 (injected by Snakemake)
