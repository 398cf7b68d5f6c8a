"""envs/*.yaml (for conda users) pin the same versions as requirements.txt (the tested pip path)."""

from __future__ import annotations

import re

import pytest
import yaml

from workflow_helpers import ROOT

CONDA_TO_PIP = {"pytorch": "torch", "pytorch-cpu": "torch", "py-xgboost-cpu": "xgboost-cpu", "py-xgboost": "xgboost-cpu"}
"""conda-forge names whose PyPI name differs."""

ENVS = sorted((ROOT / "envs").glob("*.yaml"))


def _pins(lines, sep: str) -> dict[str, str]:
    pins = {}
    for line in lines:
        line = line.split("#")[0].strip()
        if line:
            match = re.fullmatch(rf"([A-Za-z0-9_.\-]+)\s*{sep}\s*([^\s,;<>=!]+)", line)
            assert match, f"not pinned exactly: {line!r}"
            pins[match.group(1).lower()] = match.group(2)
    return pins


REQUIREMENTS = _pins((ROOT / "requirements.txt").read_text().splitlines(), "==")


def test_there_are_envs():
    assert {"data.yaml", "solve.yaml"} <= {p.name for p in ENVS}


@pytest.mark.parametrize("env", ENVS, ids=[p.name for p in ENVS])
def test_env_agrees_with_requirements(env):
    spec = yaml.safe_load(env.read_text())
    conda = [d for d in spec["dependencies"] if isinstance(d, str)]
    pip = [x for d in spec["dependencies"] if isinstance(d, dict) for x in d.get("pip", [])]
    pins = {CONDA_TO_PIP.get(k, k): v for k, v in _pins(conda, "==?").items()}
    pins.update(_pins(pip, "=="))
    python = pins.pop("python")
    assert python.startswith("3.11")
    for name, version in pins.items():
        assert name in REQUIREMENTS, f"{env.name}: {name} is not in requirements.txt"
        assert version == REQUIREMENTS[name], f"{env.name}: {name} {version} != requirements.txt {REQUIREMENTS[name]}"
