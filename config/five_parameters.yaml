# Five parameters at once, sampled adaptively (README: "Five parameters"). Run just this scene:
#   snakemake -j2 --configfile config/five_parameters.yaml --replace-workflow-config
# 40 combinations from a Latin-hypercube design, then 3 rounds of 20, half where the classifiers
# are least sure of the omega onset and half where the design is thinnest (explore: 0.5, the
# default); figures hold pressure, rigidity ratio and Gaussian-modulus step at figures.at
# (default: the grid values nearest mid-range).
scenes:
  five:
    description: Tension x radius x pressure x rigidity ratio x Gaussian-modulus step, sampled adaptively.
    vary:
      tension_pN_per_nm: {min: 0.003, max: 0.15, steps: 30}
      radius_nm: {min: 25.0, max: 500.0, steps: 41}
      pressure_pN_per_nm2: {min: 0.0, max: 3.0e-4, steps: 30}
      rigidity_ratio: {min: 0.125, max: 1.25, steps: 30}
      gaussian_modulus_step: {min: -1.0, max: 1.0, steps: 21}
    c0_per_nm: {min: 0.0, max: 0.07, steps: 100}
    sampling: {adaptive: {initial: 40, rounds: 3, per_round: 20, seed: 1}}
