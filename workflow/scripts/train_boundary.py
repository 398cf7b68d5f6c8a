"""Fit the scene's boundary models on its events (budmap.boundary_fit); write them beside the
classifiers, their cross-validated errors in metrics/boundary.json and every combination's
held-out answer in metrics/boundary_cv.csv."""

import json
import logging
from pathlib import Path

import pandas as pd

from budmap.boundary_fit import FitSettings, fit_boundaries
from budmap.config import Scene
from budmap.joblog import run_logged


def main(smk) -> None:
    scene = Scene.from_dict(smk.params.scene)
    settings = FitSettings.from_config(smk.params.settings, seed=smk.params.seed)
    events = pd.read_parquet(smk.input.events)
    tables = smk.input.edge_table  # [] where training.boundary.edge_table is ""
    tables = [tables] if isinstance(tables, str) else list(tables)
    edge = pd.read_csv(tables[0]) if tables else None
    models, metrics, arrays, held = fit_boundaries(events, list(scene.vary), scene.fixed, settings, edge)
    models.save(smk.output.sidecar, arrays)
    Path(smk.output.metrics).write_text(json.dumps({"scene": smk.wildcards.scene, **metrics}, indent=2,
                                                   allow_nan=False, default=float) + "\n")
    held.to_csv(smk.output.held_out, index=False)
    for what, cv in metrics["boundaries"].items():
        served = cv["served"]
        logging.info("%s: %d combinations, kinds %s, cross-validated median %.3g%%, 90th percentile %.3g%%",
                     what, cv["combinations"], cv["kinds"], served["median_percent"], served["p90_percent"])
    for what, why in metrics["not_fitted"].items():
        logging.info("%s: not fitted (%s)", what, why)
    logging.info("boundary models: %.1f s -> %s", metrics["seconds"], smk.output.sidecar)


run_logged(main, snakemake)  # noqa: F821 (injected by Snakemake)
