# The workflow's default profile: Snakemake reads profiles/default/ by itself (its
# --workflow-profile default; `--workflow-profile none` skips it), whatever --profile is given.
# After a killed run (`snakemake --unlock` first) the same command then reruns the jobs the kill
# left incomplete instead of stopping with IncompleteFilesException (tests/test_workflow.py).
rerun-incomplete: true
