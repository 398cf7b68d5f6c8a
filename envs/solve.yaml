# solve: the Helfrich BVP continuation (scipy) into Parquet shards. Pinned like requirements.txt
# (tests/test_envs.py checks that the two agree).
channels:
  - conda-forge
  - nodefaults
dependencies:
  - python==3.11
  - numpy==2.4.6
  - scipy==1.17.1
  - numba==0.68.1
  - llvmlite==0.50.0
  - pandas==3.1.2
  - pyarrow==26.0.1
  - jsonschema==4.26.0
  - pyyaml==6.0.4
  - tqdm==4.70.1
  - threadpoolctl==3.8.0
