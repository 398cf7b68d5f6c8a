# sample and merge: tables, config checks, provenance. Pinned like requirements.txt
# (tests/test_envs.py checks that the two agree).
channels:
  - conda-forge
  - nodefaults
dependencies:
  - python==3.11
  - numpy==2.4.6
  - pandas==3.1.2
  - pyarrow==26.0.1
  - scipy==1.17.1
  - jsonschema==4.26.0
  - pyyaml==6.0.4
