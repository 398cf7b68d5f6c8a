"""The boundary models against the classifiers on the test split's combinations: which answers
the onset and the end better (metrics/boundary_vs_classifiers.json, which budmap predict reads to
decide what it leads with)."""

import json
import logging
from pathlib import Path

import numpy as np
import pandas as pd

from budmap.boundary import load_boundaries
from budmap.boundary_fit import compare_with_classifiers
from budmap.config import Scene
from budmap.joblog import run_logged
from budmap.models.io import load_for_evaluation


def main(smk) -> None:
    scene = Scene.from_dict(smk.params.scene)
    events = pd.read_parquet(smk.input.events)
    splits = pd.read_parquet(smk.input.dataset, columns=["combo_id", "split"]).drop_duplicates("combo_id")
    boundary = load_boundaries(smk.input.sidecar)
    held = pd.read_csv(smk.input.held_out)
    classifiers = [load_for_evaluation(path) for path in smk.input.classifiers]
    result = compare_with_classifiers(events, held, dict(zip(splits["combo_id"], splits["split"])), classifiers,
                                      np.asarray(scene.c0_per_nm.grid()), boundary.inputs, scene.fixed)
    Path(smk.output[0]).write_text(json.dumps({"scene": smk.wildcards.scene, **result}, indent=2) + "\n")
    for what, entry in result["boundaries"].items():
        logging.info("%s on %d test combinations: %s", what, entry["combinations"],
                     {k: v for k, v in entry.items() if isinstance(v, dict)})
    logging.info("boundary models lead: %s", result["leads"])


run_logged(main, snakemake)  # noqa: F821 (injected by Snakemake)
