# train: XGBoost and PyTorch (CPU) surrogates and their scikit-learn metrics. Pinned like
# requirements.txt (conda-forge names: py-xgboost-cpu = xgboost-cpu, pytorch-cpu = torch CPU build).
channels:
  - conda-forge
  - nodefaults
dependencies:
  - python==3.11
  - numpy==2.4.6
  - scipy==1.17.1
  - pandas==3.1.2
  - pyarrow==26.0.1
  - scikit-learn==1.9.1
  - py-xgboost-cpu==3.2.0
  - pytorch-cpu==2.13.0
  - jsonschema==4.26.0
  - pyyaml==6.0.4
