# budmap: Helfrich bud shapes over parameter samples -> Parquet datasets -> surrogates -> phase maps.
# Data flow and file layout: DESIGN.md. Every config key: workflow/schemas/config.schema.yaml.
from snakemake.utils import min_version

min_version("9.0")


configfile: "config/config.yaml"


# common.smk validates the config (and stops with the key and value of any problem) before
# any rule is defined, so a bad config runs no job and writes nothing under results/.
include: "workflow/rules/common.smk"
include: "workflow/rules/sample.smk"
include: "workflow/rules/solve.smk"
include: "workflow/rules/dataset.smk"
include: "workflow/rules/train.smk"
include: "workflow/rules/figures.smk"
include: "workflow/rules/inverse.smk"
include: "workflow/rules/adaptive.smk"


# Later stages: add their include: lines above and their targets to final_targets() in common.smk.


rule all:
    default_target: True
    input:
        final_targets() + inverse_targets(),
