# budmap infer in the workflow: the shipped example profile (a solver shape with 1 nm noise, see its
# header) against the pressure scene's models. Merged into config/config.yaml:
#   snakemake -j2 --configfile config/inverse_example.yaml
# adds results/pressure/inverse/example.{json,parquet,png} to the targets.
inverse:
  scene: pressure
  sigma_nm: 1.0
  profiles:
    example: resources/inverse_example_profile.csv
