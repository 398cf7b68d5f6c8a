"""Every bad config stops the workflow before any job: non-zero exit, a message naming the key
and the value, nothing under results/. Good configs resolve as the scenes promise."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest
import yaml

from workflow_helpers import ROOT, copy_repo, snakemake

from budmap.config import ConfigError, fill_defaults, load_config, validate_config
from budmap.truth import check_slice, default_slice
from budmap.sampling import n_shards, sample, shard_sizes

SMOKE = load_config(ROOT / "config" / "smoke.yaml")


def _set(config: dict, dotted: str, value) -> dict:
    config = copy.deepcopy(config)
    *parents, last = dotted.split(".")
    node = config
    for key in parents:
        node = node[key]
    node[last] = value
    return config


def _csv(text: str):
    """A combos file under config/ of the test's repository copy."""

    def write(repo: Path) -> str:
        (repo / "config" / "bad_combos.csv").write_text(text)
        return "config/bad_combos.csv"

    return write


def _profile_in_micrometres(repo: Path) -> dict:
    """An inverse: section whose profile has z in micrometres (a bud 70 nm tall written as 0.07)."""
    r = np.linspace(0.0, 0.1, 30)
    lines = ["r_nm,z_nm"] + [f"{1000 * x:.3f},{0.07 * np.exp(-(x / 0.03) ** 2):.5f}" for x in r]
    (repo / "config" / "bad_profile.csv").write_text("\n".join(lines) + "\n")
    return {"scene": "pressure", "sigma_nm": 1.0, "profiles": {"mine": "config/bad_profile.csv"}}


HEADER = "paper_index,tension_pN_per_nm,radius_nm,pressure_pN_per_nm2,rigidity_ratio\n"

# (id, dotted key, value or CSV writer, substrings the message must hold): every bad config the
# issue lists, each run through Snakemake itself
BAD_CONFIGS = [
    ("unknown-key", "scenes.pressure.colour", "blue", ["scenes.pressure.colour", "'blue'", "unknown key"]),
    ("wrong-type", "scenes.pressure.vary.radius_nm.steps", "forty", ["scenes.pressure.vary.radius_nm.steps", "'forty'"]),
    ("min-above-max", "scenes.pressure.vary.radius_nm.min", 600.0, ["scenes.pressure.vary.radius_nm.min", "600.0", "above"]),
    ("negative-tension", "scenes.pressure.vary.tension_pN_per_nm.min", -0.01, ["scenes.pressure.vary.tension_pN_per_nm.min", "-0.01"]),
    ("negative-radius", "scenes.rigidity.vary.radius_nm.min", -25.0, ["scenes.rigidity.vary.radius_nm.min", "-25.0"]),
    ("zero-steps", "scenes.pressure.c0_per_nm.steps", 0, ["scenes.pressure.c0_per_nm.steps", "= 0"]),
    ("missing-combos-file", "scenes.pressure.sampling.combos_file", "config/nope.csv", ["scenes.pressure.sampling.combos_file", "config/nope.csv", "not found"]),
    (
        "combos-missing-column",
        "scenes.pressure.sampling.combos_file",
        _csv("paper_index,tension_pN_per_nm,pressure_pN_per_nm2\n1,0.01,0.0\n"),
        ["scenes.pressure.sampling.combos_file", "bad_combos.csv", "radius_nm"],
    ),
    (
        "combos-out-of-range",
        "scenes.pressure.sampling.combos_file",
        _csv(HEADER + "1,0.01,100.0,0.0,1.0\n2,0.01,900.0,0.0,1.0\n"),
        ["scenes.pressure.sampling.combos_file", "bad_combos.csv", "radius_nm", "(first: data row 2, 900.0)"],
    ),
    ("fractions-sum", "split.validation", 0.2, ["split", "validation 0.2", "sum to 1"]),
    # YAML's .nan passes a schema `number`; the solve job would die on it
    ("nan-c0-max", "scenes.pressure.c0_per_nm.max", float("nan"), ["scenes.pressure.c0_per_nm.max = nan", "finite"]),
    # a hurried user's radius in micrometres: it once passed, and the truth_slice job failed in the
    # mesh (IndexError) after results/ was written
    (
        "radius-in-micrometres",
        "scenes.pressure.vary.radius_nm",
        {"min": 0.04, "max": 0.08, "steps": 5},
        ["scenes.pressure.vary.radius_nm.min = 0.04", "no membrane's patch radius", "was it in µm? 0.04 µm = 40 nm",
         "scenes.pressure.vary.radius_nm.max = 0.08"],
    ),
    # a traced profile with z in micrometres: refused before any job (it once ran an 8.5 s search)
    ("profile-z-in-micrometres", "inverse", _profile_in_micrometres,
     ["inverse.profiles.mine = 'config/bad_profile.csv'", "under 3 sigma", "is z in micrometres?"]),
]

# More checks, through the same validation the Snakefile calls (budmap.config.validate_config)
MORE_BAD_CONFIGS = [
    ("unknown-top-key", "solvr", {"preset": "fast"}, ["solvr", "unknown key"]),
    ("negative-fixed-kappa", "scenes.pressure.fixed", {"kappa_pN_nm": -320.0}, ["scenes.pressure.fixed.kappa_pN_nm", "-320.0"]),
    (
        "combos-fixed-mismatch",
        "scenes.pressure.sampling.combos_file",
        _csv(HEADER + "1,0.01,100.0,0.0,0.5\n"),
        ["scenes.pressure.sampling.combos_file", "rigidity_ratio", "0.5"],
    ),
    ("unknown-preset", "solver.preset", "turbo", ["solver.preset", "'turbo'"]),
    ("unknown-label-policy", "solver.label_policy", "cheapest", ["solver.label_policy", "'cheapest'"]),
    ("unknown-backend", "solver.backend", "fortran", ["solver.backend", "'fortran'"]),
    ("zero-fold-budget", "solver.fold_work_budget", 0, ["solver.fold_work_budget", "0"]),
    (
        "file-and-draw",
        "scenes.pressure.sampling",
        {"combos_file": "config/smoke_combos_pressure.csv", "n_combos": 5},
        ["scenes.pressure.sampling", "n_combos", "exactly one"],
    ),
    ("too-many-draws", "scenes.pressure.sampling", {"n_combos": 40000}, ["scenes.pressure.sampling.n_combos", "40000"]),
    ("vary-and-fix", "scenes.pressure.fixed.radius_nm", 100.0, ["scenes.pressure.fixed.radius_nm", "100.0", "also varied"]),
    ("inf-range", "scenes.rigidity.vary.tension_pN_per_nm.max", float("inf"), ["scenes.rigidity.vary.tension_pN_per_nm.max = inf", "finite"]),
    ("nan-in-a-list", "figures.radius_bins", [0.0, float("nan"), 0.5, 1.0], ["figures.radius_bins.1 = nan"]),
    ("nan-training", "training.presets.smoke.xgb.learning_rate", float("nan"), ["training.presets.smoke.xgb.learning_rate = nan"]),
    ("nan-figures-at", "figures.at.pressure.radius_nm", float("-inf"), ["figures.at.pressure.radius_nm = -inf"]),
    # lengths and tensions no membrane has (budmap.params.PLAUSIBLE), each with the unit probably meant
    ("tension-in-uN-per-m", "scenes.rigidity.vary.tension_pN_per_nm.max", 30.0,
     ["scenes.rigidity.vary.tension_pN_per_nm.max = 30.0", "no membrane's tension", "was it in µN/m? 30 µN/m = 0.03 pN/nm"]),
    ("pressure-in-pascal", "scenes.rigidity.fixed.pressure_pN_per_nm2", 50.0,
     ["scenes.rigidity.fixed.pressure_pN_per_nm2 = 50.0", "was it in Pa? 50 Pa = 5e-05 pN/nm²"]),
    ("c0-per-micrometre", "scenes.pressure.c0_per_nm.max", 70.0,
     ["scenes.pressure.c0_per_nm.max = 70.0", "was it in 1/µm? 70 1/µm = 0.07 1/nm"]),
    ("kappa-in-joule", "scenes.pressure.fixed.kappa_pN_nm", 3.2e-19,
     ["scenes.pressure.fixed.kappa_pN_nm = 3.2e-19", "was it in J? 3.2e-19 J = 320 pN nm"]),
    ("radius-over-100-um", "scenes.pressure.vary.radius_nm.max", 2e6,
     ["scenes.pressure.vary.radius_nm.max = 2000000.0", "no membrane's patch radius", "100 µm"]),
]


@pytest.fixture(scope="module")
def repo(tmp_path_factory) -> Path:
    return copy_repo(tmp_path_factory.mktemp("repo"))


@pytest.mark.parametrize("key, value, expected", [c[1:] for c in BAD_CONFIGS], ids=[c[0] for c in BAD_CONFIGS])
def test_bad_config_stops_snakemake(repo: Path, key, value, expected):
    if callable(value):
        value = value(repo)
    bad = _set(SMOKE, key, value)
    (repo / "config" / "bad.yaml").write_text(yaml.safe_dump(bad))
    # A real run (not -n): were the config accepted, the sample jobs would write results/.
    done = snakemake(
        repo, "-j1", "--configfile", "config/bad.yaml", "--replace-workflow-config", "--until", "sample", timeout=120
    )
    assert done.returncode != 0, done.stdout + done.stderr
    message = done.stdout + done.stderr
    for text in expected:
        assert text in message, f"{text!r} not in:\n{message}"
    assert not (repo / "results").exists()


@pytest.mark.parametrize("key, value, expected", [c[1:] for c in MORE_BAD_CONFIGS], ids=[c[0] for c in MORE_BAD_CONFIGS])
def test_bad_config_is_rejected(repo: Path, key, value, expected):
    if callable(value):
        value = value(repo)
    with pytest.raises(ConfigError) as info:
        validate_config(_set(SMOKE, key, value), repo)
    for text in expected:
        assert text in str(info.value), f"{text!r} not in:\n{info.value}"


def test_errors_are_all_reported_at_once():
    bad = _set(_set(SMOKE, "scenes.pressure.vary.radius_nm.min", 600.0), "split.test", 0.3)
    with pytest.raises(ConfigError) as info:
        validate_config(bad, ROOT)
    assert len(info.value.problems) == 2


@pytest.mark.parametrize("name", ["config.yaml", "smoke.yaml"])
def test_shipped_configs_are_valid(name):
    config = load_config(ROOT / "config" / name)
    scenes = validate_config(config, ROOT)
    assert set(scenes) == {"pressure", "rigidity"}
    assert scenes["pressure"].features == ("c0_per_nm", "tension_pN_per_nm", "radius_nm", "pressure_pN_per_nm2")
    assert scenes["rigidity"].features == ("c0_per_nm", "tension_pN_per_nm", "radius_nm", "rigidity_ratio")
    assert scenes["rigidity"].fixed == {"pressure_pN_per_nm2": 0.0, "kappa_pN_nm": 320.0, "edge_steepness": 20.0, "gaussian_modulus_step": 0.0}


def test_defaults_are_filled_from_the_schema():
    config = {"scenes": copy.deepcopy(SMOKE["scenes"])}
    del config["scenes"]["pressure"]["fixed"]
    scenes = validate_config(config, ROOT)
    assert config["solver"]["preset"] == "balanced"
    assert config["sharding"]["combos_per_shard"] == 20
    assert config["split"] == {"train": 0.8, "validation": 0.1, "test": 0.1, "seed": 23}
    assert isinstance(config["training"], dict) and isinstance(config["figures"], dict)
    # unvaried, unfixed parameters take MembraneParams' defaults
    assert scenes["pressure"].fixed == {"rigidity_ratio": 1.0, "kappa_pN_nm": 320.0, "edge_steepness": 20.0, "gaussian_modulus_step": 0.0}


def test_paper_combos_sample_into_shards(monkeypatch):
    monkeypatch.chdir(ROOT)
    scenes = validate_config(load_config(ROOT / "config" / "config.yaml"), ROOT)
    pressure = sample(scenes["pressure"], 20)
    rigidity = sample(scenes["rigidity"], 20)
    assert (len(pressure), len(rigidity)) == (445, 385)
    assert pressure["paper_index"].iloc[0] == 4003 and pressure["paper_index"].notna().all()
    assert (pressure["rigidity_ratio"] == 1.0).all() and (rigidity["pressure_pN_per_nm2"] == 0.0).all()
    sizes = pressure.groupby("shard").size()
    assert len(sizes) == n_shards(445, 20) == 23 and sizes.max() <= 20 and sizes.max() - sizes.min() <= 1
    assert sizes.tolist() == shard_sizes(445, 20).tolist()


def test_a_new_scene_is_a_config_edit():
    """Tension x radius x Gaussian-modulus step, drawn from its grid with a seed."""
    scene = {
        "vary": {
            "tension_pN_per_nm": {"min": 0.003, "max": 0.15, "steps": 30},
            "radius_nm": {"min": 25.0, "max": 500.0, "steps": 41},
            "gaussian_modulus_step": {"min": -1.0, "max": 1.0, "steps": 21},
        },
        "c0_per_nm": {"min": 0.0, "max": 0.07, "steps": 100},
        "sampling": {"n_combos": 50, "seed": 7},
    }
    scenes = validate_config({"scenes": {"gauss": scene}}, ROOT)
    first, again = sample(scenes["gauss"], 20), sample(scenes["gauss"], 20)
    assert first.equals(again) and len(first) == 50 and first["paper_index"].isna().all()
    assert not first.duplicated(["tension_pN_per_nm", "radius_nm", "gaussian_modulus_step"]).any()
    grid = scenes["gauss"].vary["gaussian_modulus_step"].grid()
    assert first["gaussian_modulus_step"].isin(grid).all()
    assert scenes["gauss"].features[-1] == "gaussian_modulus_step"
    other_seed = copy.deepcopy(scene)
    other_seed["sampling"]["seed"] = 8
    assert not sample(validate_config({"scenes": {"gauss": other_seed}}, ROOT)["gauss"], 20).equals(first)


def test_a_scene_file_alone_takes_every_other_key_from_the_default_config():
    """With --replace-workflow-config Snakemake reads only the user's file; the workflow fills the
    keys it leaves out from config/config.yaml (budmap.config.fill_defaults), but not the paper's
    scenes nor their figures.at entries: the file's scene runs alone."""
    defaults = load_config(ROOT / "config" / "config.yaml")
    scene = copy.deepcopy(defaults["scenes"]["rigidity"])
    scene["sampling"] = {"n_combos": 5, "seed": 1}
    config = fill_defaults({"scenes": {"mine": scene}, "solver": {"preset": "fast"}}, defaults)
    assert set(config["scenes"]) == {"mine"} and config["figures"]["at"] == {}
    assert config["solver"] == {**defaults["solver"], "preset": "fast"}  # the user's value wins
    assert config["training"]["presets"] == defaults["training"]["presets"]
    config["training"]["presets"]["default"]["xgb"]["max_depth"] = 99  # a copy, not shared
    assert defaults["training"]["presets"]["default"]["xgb"]["max_depth"] == 6
    assert set(validate_config(config, ROOT)) == {"mine"}


def test_the_five_parameter_scene_file_runs_alone_and_holds_three_parameters_in_its_figures():
    """config/five_parameters.yaml (the five-parameter scene), filled as the workflow
    fills a user's file: one scene varying five parameters, adaptive sampling, and a figure slice
    that fixes every parameter but tension, on the grid."""
    from budmap.config import held_parameters

    defaults = load_config(ROOT / "config" / "config.yaml")
    config = fill_defaults(load_config(ROOT / "config" / "five_parameters.yaml"), defaults)
    scene = validate_config(config, ROOT)["five"]
    assert set(validate_config(config, ROOT)) == {"five"}
    assert scene.features == ("c0_per_nm", "tension_pN_per_nm", "radius_nm", "pressure_pN_per_nm2",
                              "rigidity_ratio", "gaussian_modulus_step")
    assert scene.sampling["adaptive"] == {"initial": 40, "rounds": 3, "per_round": 20, "seed": 1, "explore": 0.5}
    assert held_parameters(scene) == ["pressure_pN_per_nm2", "rigidity_ratio", "gaussian_modulus_step"]
    at = check_slice(scene, default_slice(scene))
    assert set(at) == {"radius_nm", *held_parameters(scene)}
    assert all(np.isclose(scene.vary[k].grid(), v).any() for k, v in at.items())


def test_default_slice_is_on_the_grid_inside_the_ranges():
    """Without figures.at a scene's slice sits at the radius grid value nearest normalised 0.15
    (96.25 nm on the paper's 25-500 nm, 41-step grid) and the other parameter mid-range."""
    scenes = validate_config(load_config(ROOT / "config" / "config.yaml"), ROOT)
    at = default_slice(scenes["pressure"])
    assert at == {"radius_nm": 96.25, "pressure_pN_per_nm2": pytest.approx(14 * 3e-4 / 29)}
    assert check_slice(scenes["pressure"], at) == at
