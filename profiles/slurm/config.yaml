# Snakemake profile for running budmap on a SLURM cluster through the official executor plugin
# (snakemake-executor-plugin-slurm, pinned in requirements.txt). Copy this folder, replace the two
# placeholders with your cluster's account and partition (`sacctmgr show assoc user=$USER` and
# `sinfo -s` list them), then run:  snakemake --profile profiles/slurm
# Per-rule threads, mem_mb and runtime come from the rules (workflow/rules/*.smk): the solve rule's
# grow with its shard size (config key sharding.combos_per_shard). Everything here can be
# overridden on the command line, e.g. --jobs 50.
executor: slurm

default-resources:
  slurm_account: YOUR_ACCOUNT
  slurm_partition: YOUR_PARTITION
  # Only for rules that declare none (all budmap rules declare both).
  mem_mb: 1000
  runtime: 30 # minutes

# At most this many SLURM jobs queued or running at once.
jobs: 200
# One sbatch call per batch of ready solve shards (array tasks) instead of one per shard.
slurm-array-jobs: solve
# Shared filesystems can show a finished job's outputs to the submit host late.
latency-wait: 60
# One resubmission for transient failures (node failure, preemption); a shard whose solves fail
# is not a failed job: failed solves are rows with their status in the dataset.
retries: 1
# After an interrupted run, redo the jobs whose outputs may be partial.
rerun-incomplete: true
# A failed job does not stop the independent ones (the other shards).
keep-going: true
