# The accurate tier: the default run with the solver's `accurate` preset (tol 1e-4, a finer
# edge mesh; 0.015 nm median profile error against 0.086 for `balanced`, README's solver table).
# Merged key by key into config/config.yaml:
#   snakemake -j2 --configfile config/accurate.yaml
# Its time and what its models answer, against the draft and the default: docs/tiers.md.

solver:
  preset: accurate
  seconds_per_grid_point: 0.1 # sizes the solve jobs' runtime request only
