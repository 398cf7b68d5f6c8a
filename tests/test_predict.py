"""`budmap predict` over a c0 grid: onsets from the classifiers (exact on made-up probabilities), the
solver's onset, and every refusal: no profile where the outcome or the solver has no shape, none
that is not a plausible membrane, none from a model failing its own test metrics; fixed parameters
and values far outside the trained range are errors naming the value."""

from __future__ import annotations

import copy
import re
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT / "workflow" / "scripts") not in sys.path:
    sys.path.insert(0, str(ROOT / "workflow" / "scripts"))

from synthetic_dataset import synthetic_dataset  # noqa: E402

from budmap import scan  # noqa: E402
from budmap.cli import main  # noqa: E402
from budmap.dataset import METADATA_KEY, SCHEMA  # noqa: E402
from budmap.models import train  # noqa: E402
from budmap.models.portable import outcome_probabilities  # noqa: E402

FEATURES = ["c0_per_nm", "tension_pN_per_nm", "radius_nm", "pressure_pN_per_nm2"]
FIXED = {"rigidity_ratio": 1.0, "kappa_pN_nm": 320.0, "edge_steepness": 20.0, "gaussian_modulus_step": 0.0}


def membrane_profile(radius_nm: float, height_nm: float, n: int = 50) -> tuple[np.ndarray, np.ndarray]:
    """A hill of the given height from the pole to the clamp at 6 r, 50 points equally spaced in
    arc length (the dataset's layout; budmap.shapes.arc_length_profile's rule)."""
    x = np.linspace(0.0, 6.0 * radius_nm, 2000)
    y = height_nm * np.exp(-(x / (1.5 * radius_nm)) ** 2) * (1 - x / x[-1])
    s = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
    t = np.linspace(0.0, s[-1], n)
    return np.interp(t, s, x), np.interp(t, s, y)


@pytest.fixture(scope="module")
def scene_dir(tmp_path_factory):
    """results/pressure/{dataset.parquet, models/, metrics/}: tiny models trained on the synthetic
    dataset with plausible profiles (clamped at 6 r), the scene's provenance in the dataset."""
    frame = synthetic_dataset(n_combos=60, n_c0=20, seed=2)
    ok = frame["converged"].to_numpy()
    frame.loc[ok, "r_nm"] = pd.Series([membrane_profile(r, h)[0].tolist() for r, h in zip(frame.loc[ok, "radius_nm"], frame.loc[ok, "height_nm"])], index=frame.index[ok])
    frame.loc[ok, "z_nm"] = pd.Series([membrane_profile(r, h)[1].tolist() for r, h in zip(frame.loc[ok, "radius_nm"], frame.loc[ok, "height_nm"])], index=frame.index[ok])
    cfg = copy.deepcopy(yaml.safe_load((ROOT / "config" / "config.yaml").read_text())["training"])
    default = cfg["presets"]["default"]
    default["xgb"]["n_estimators"], default["xgb"]["early_stopping_rounds"] = 100, 10
    default["nn_classifier"]["max_epochs"], default["nn_classifier"]["patience"] = 30, 10
    for settings in default["regressors"].values():
        settings["max_epochs"], settings["patience"] = 30, 10
    root = tmp_path_factory.mktemp("results") / "pressure"
    (root / "models").mkdir(parents=True)
    (root / "metrics").mkdir()
    for kind, file in (("xgb", "xgb.ubj"), ("nn_classifier", "nn_classifier.pt")):
        model, scores = train.train_classifier(frame, FEATURES, kind, cfg, threads=1)
        model.save(root / "models" / file)
        train.write_metrics(scores, root / "metrics" / f"{kind}.json", "pressure")
    model, scores = train.train_regressor(frame, FEATURES, "scaled", cfg, threads=1)
    model.save(root / "models" / "regressor_scaled.pt")
    train.write_metrics(scores, root / "metrics" / "regressor_scaled.json", "pressure")
    table = pa.Table.from_pandas(frame, schema=SCHEMA, preserve_index=False)
    meta = {"scene": {"name": "pressure", "fixed": FIXED, "vary": {}}}
    pq.write_table(table.replace_schema_metadata({METADATA_KEY: json.dumps(meta)}), root / "dataset.parquet")
    return root


def run(scene_dir, capsys, *extra, c0="0:0.07:40", point=("--radius-nm", "200", "--tension-pN-per-nm", "0.05", "--pressure-pN-per-nm2", "0")):
    argv = ["predict", "--models-dir", str(scene_dir / "models"), "--c0-per-nm", c0, *point, *extra]
    rc = main(argv)
    captured = capsys.readouterr()
    return rc, captured.out, captured.err


# --- the grid and the onsets, exact on made-up inputs ----------------------------------------------

def test_c0_grid_forms():
    np.testing.assert_allclose(scan.parse_c0_grid("0:0.07:100"), np.linspace(0, 0.07, 100))
    np.testing.assert_allclose(scan.parse_c0_grid("0.01, 0.02,0.03"), [0.01, 0.02, 0.03])
    np.testing.assert_allclose(scan.parse_c0_grid("0.03"), [0.03])
    np.testing.assert_allclose(scan.parse_c0_grid("0.03:0.03:1"), [0.03])
    for bad, why in (("0:0.07", "start:stop:count"), ("0:0.07:2.5", "count must be an integer"), ("0.02,0.01", "increase"),
                     ("-0.01", ">= 0"), ("nan", "finite"), ("0.1:0.05:3", "stop >= start"), ("abc", "abc"),
                     ("0:0.07:1", "one point cannot span 0 .. 0.07")):
        with pytest.raises(ValueError, match=f"--c0-per-nm.*{why}"):
            scan.parse_c0_grid(bad)


def test_onset_interpolates_and_brackets():
    """P(omega) = 0, 0.05, 0.3, 0.7, 0.95, 1 on c0 = 0..0.05: omega most probable from c0 = 0.03;
    the margin 2p - 1 goes -0.4 -> 0.4 between 0.02 and 0.03, so it crosses 0 at 0.025 exactly;
    surely hill (p <= 0.1) up to 0.01, surely omega (p >= 0.9) from 0.04."""
    c0 = np.linspace(0.0, 0.05, 6)
    p = np.array([0.0, 0.05, 0.3, 0.7, 0.95, 1.0])
    onset = scan.classifier_onset(c0, pd.DataFrame({"hill": 1 - p, "omega": p}))
    assert onset.c0_per_nm == pytest.approx(0.025)
    assert (onset.low_per_nm, onset.high_per_nm) == (pytest.approx(0.01), pytest.approx(0.04))
    assert scan.classifier_onset(c0, pd.DataFrame({"hill": np.ones(6), "omega": np.zeros(6)})).c0_per_nm is None
    back = np.array([0.0, 0.0, 0.9, 0.2, 0.9, 1.0])
    assert "not monotone" in scan.classifier_onset(c0, pd.DataFrame({"hill": 1 - back, "omega": back})).note
    # omega giving way to a closed neck is the usual order, not a return: no note
    usual = pd.DataFrame({"hill": [1, 1, 0, 0, 0, 0.0], "omega": [0, 0, 1, 1, 0, 0.0],
                          "closed_neck": [0, 0, 0, 0, 1, 1.0]})
    assert scan.classifier_onset(c0, usual).note == ""


class MultiClass:
    """The outcome branch's contract: .classes and .predict_outcome_proba."""

    name, classes = "multi", ("hill", "omega", "closed_neck", "no_equilibrium")

    def predict_outcome_proba(self, frame):
        c0 = frame["c0_per_nm"].to_numpy()
        omega = (c0 >= 0.02) & (c0 < 0.04)
        gone = c0 >= 0.04
        out = np.full((len(c0), 4), 0.02)
        out[~omega & ~gone, 0] = 0.94
        out[omega, 1] = 0.94
        out[gone, 2] = 0.5
        out[gone, 3] = 0.44
        return out


class Binary:
    name = "binary"

    def predict_proba(self, frame):
        return frame["c0_per_nm"].to_numpy() * 10


def test_outcome_probabilities_adapter_and_no_shape_onset():
    c0 = np.linspace(0.0, 0.06, 7)
    frame = pd.DataFrame({"c0_per_nm": c0})
    binary = outcome_probabilities(Binary(), frame)
    assert list(binary.columns) == ["hill", "omega"]
    np.testing.assert_allclose(binary["omega"], c0 * 10)
    np.testing.assert_allclose(binary.sum(axis=1), 1.0)
    assert "binary" in scan.no_shape_onset(c0, binary).note
    multi = outcome_probabilities(MultiClass(), frame)
    assert list(multi.columns) == list(MultiClass.classes)
    assert scan.classifier_onset(c0, multi).c0_per_nm == pytest.approx(0.015)  # margin -0.92 -> 0.92: midway
    gone = scan.no_shape_onset(c0, multi)
    # margin max(no-shape) - max(shape): 0.02 - 0.94 at 0.03, 0.5 - 0.02 at 0.04: zero at 0.03 + 0.01 x 0.92 / 1.40
    assert gone.c0_per_nm == pytest.approx(0.03 + 0.01 * 0.92 / 1.40) and gone.high_per_nm == pytest.approx(0.04)
    assert list(scan.most_probable(multi)) == ["hill", "hill", "omega", "omega", "closed_neck", "closed_neck", "closed_neck"]


def test_solver_onset_from_primary_rows():
    rows = pd.DataFrame({
        "c0_per_nm": [0.0, 0.01, 0.02, 0.02, 0.03, 0.04], "primary": [True, True, True, False, True, True],
        "converged": [True, True, True, True, True, False], "label": ["hill", "hill", "omega", "hill", "omega", None],
        "height_nm": [0, 10, 50, 20, 80, np.nan], "neck_radius_nm": [np.nan, np.nan, 300.0, np.nan, 250.0, np.nan],
        "max_psi_deg": [0, 40, 95, 60, 120, np.nan], "status": ["converged"] * 5 + ["max_nodes"], "message": [""] * 5 + ["mesh"],
    })
    got = scan.solver_onset(rows)
    assert (got.last_hill_per_nm, got.first_omega_per_nm, got.height_nm, got.neck_radius_nm) == (0.01, 0.02, 50.0, 300.0)
    assert (got.last_shape_per_nm, got.no_shape_per_nm, got.no_shape_reason) == (0.03, 0.04, "max_nodes: mesh")


# --- plausible membranes -------------------------------------------------------------------------

def test_a_membrane_profile_is_plausible_and_each_distortion_is_named():
    r, z = membrane_profile(200.0, 150.0)
    assert scan.implausible(r, z, 200.0) is None
    assert scan.bud_size(r, z) == (pytest.approx(150.0), None)  # a hill: no neck
    cases = {
        "dips far below the clamp": (r, np.where(r > 400, z - 664 * np.sin(np.pi * (r - 400) / 800).clip(0), z)),
        "does not reach the clamped edge": (np.zeros_like(r), z),  # r stuck at 0
        "does not start on the axis": (r + 50.0, z),
        "does not end at the clamp": (r, z + 60.0),
        "non-finite": (np.where(np.arange(50) == 7, np.nan, r), z),
        "doubles back or jumps": (np.concatenate([r[:25], r[25:] + 300.0]).clip(max=1200.0), z),
    }
    for why, (rr, zz) in cases.items():
        assert why in (scan.implausible(rr, zz, 200.0) or ""), why


def test_bud_size_reads_the_neck_off_an_omega_profile():
    """An omega: out from the pole to r = 300 (the bud), back in to r = 120 (the neck), out to 1200."""
    r = np.concatenate([np.linspace(0, 300, 20), np.linspace(290, 120, 10), np.linspace(130, 1200, 20)])
    z = np.concatenate([np.linspace(500, 400, 20), np.linspace(390, 200, 10), np.linspace(190, 0, 20)])
    assert scan.bud_size(r, z) == (pytest.approx(500.0), pytest.approx(120.0))


# --- refusals before any work --------------------------------------------------------------------

@pytest.mark.parametrize("value, ok", [(25.0, False), (0.0705, True), (0.2, True)])
def test_far_outside_is_spans_or_a_factor(value, ok):
    """c0 range [0, 0.07]: 25 (1/um given as 1/nm) is refused, just past the range is not."""
    assert scan.far_outside(value, 0.0, 0.07) is not ok


def test_units_slips_are_refused_unless_extrapolate(scene_dir, capsys):
    """A value no membrane has (budmap.params.PLAUSIBLE: 0.2 um given as nm, c0 in 1/um) is refused
    with the unit probably meant, --extrapolate or not; a plausible value far outside the trained
    range is refused as a likely slip, and --extrapolate insists."""
    rc, _, err = run(scene_dir, capsys, c0="25")
    assert rc == 2 and "--c0-per-nm '25': 25 1/nm is no membrane's preferred curvature" in err
    assert "was it in 1/µm? 25 1/µm = 0.025 1/nm" in err
    slip = ("--radius-nm", "0.2", "--tension-pN-per-nm", "0.05", "--pressure-pN-per-nm2", "0")
    for extra in ((), ("--extrapolate",)):
        rc, _, err = run(scene_dir, capsys, *extra, point=slip)
        assert rc == 2 and "--radius-nm 0.2: 0.2 nm is no membrane's patch radius" in err
        assert "was it in µm? 0.2 µm = 200 nm" in err
    rc, _, err = run(scene_dir, capsys, c0="0.5")
    assert rc == 2 and "--c0-per-nm = 0.5 lies outside the range" in err and "a unit slip?" in err and "--extrapolate" in err
    far = ("--radius-nm", "2", "--tension-pN-per-nm", "0.05", "--pressure-pN-per-nm2", "0")
    rc, _, err = run(scene_dir, capsys, point=far)
    assert rc == 2 and "--radius-nm = 2 lies outside the range" in err  # 12.5x below 25 nm
    assert "a unit slip?" in err and "raise --radius-nm to come inside it" in err
    rc, out, _ = run(scene_dir, capsys, "--extrapolate", point=far)
    assert rc == 0 and "omega onset" in out


def test_a_parameter_the_scene_fixes_is_an_error_naming_its_value(scene_dir, capsys):
    rc, _, err = run(scene_dir, capsys, "--rigidity-ratio", "0.5")
    assert rc == 2 and "--rigidity-ratio 0.5: scene 'pressure' fixes rigidity_ratio at 1" in err
    rc, _, _ = run(scene_dir, capsys, "--rigidity-ratio", "1")
    assert rc == 0


# --- the summary and the profiles ----------------------------------------------------------------

def test_summary_is_short_and_profiles_go_to_out(scene_dir, capsys, tmp_path):
    rc, out, err = run(scene_dir, capsys, "--pressure-pN-per-nm2", "0")
    assert rc == 0 and len(out.splitlines()) < 15  # a summary, not a row per c0
    assert "xgb" in out and "nn_classifier" in out and "domain radius 1200 nm" in out
    assert "unsure over" not in out  # internals behind --verbose
    rc, verbose, _ = run(scene_dir, capsys, "--pressure-pN-per-nm2", "0", "--verbose")
    assert rc == 0 and "unsure over" in verbose
    csv = tmp_path / "p.csv"
    probs = tmp_path / "probs.csv"
    # the tiny fixture regressor (30 epochs) need not beat its kNN reference; the metrics gate has
    # its own test below, this one is about what --out holds
    rc, out, _ = run(scene_dir, capsys, "--pressure-pN-per-nm2", "0", "--out", str(csv), "--probabilities-out", str(probs),
                     "--include-failing-models")
    table = pd.read_csv(csv)
    assert set(table.columns) == {"model", "c0_per_nm", "point", "r_nm", "z_nm"}
    assert (table.groupby(["model", "c0_per_nm"]).size() == 50).all()
    for (_, c0), one in table.groupby(["model", "c0_per_nm"]):  # everything written passed the rule
        assert scan.implausible(one["r_nm"].to_numpy(), one["z_nm"].to_numpy(), 200.0) is None
    p = pd.read_csv(probs)
    assert len(p) == 2 * 40 and {"hill", "omega", "model", "c0_per_nm"} <= set(p.columns)


def test_a_model_failing_its_metrics_is_not_served_silently(scene_dir, capsys, tmp_path):
    path = scene_dir / "metrics" / "regressor_scaled.json"
    good = path.read_text()
    bad = json.loads(good)
    bad["test"]["all"]["normalised_error"] = 0.57
    bad["reference"]["knn_5"]["test"]["all"]["normalised_error"] = 0.06
    path.write_text(json.dumps(bad))
    try:
        csv = tmp_path / "p.csv"
        rc, out, err = run(scene_dir, capsys, "--out", str(csv))
        assert rc == 0 and "regressor_scaled fails its test metrics: test normalised error 0.570" in err
        assert not csv.exists() or "regressor_scaled" not in set(pd.read_csv(csv)["model"])
        rc, out, err = run(scene_dir, capsys, "--out", str(csv), "--include-failing-models")
        assert "written anyway" in err and "regressor_scaled" in set(pd.read_csv(csv)["model"])
    finally:
        path.write_text(good)


def test_metrics_rules_by_hand():
    cls = {"test": {"average_precision": 0.15}, "reference": {"no_skill": {"test": {"average_precision": 0.1}}}}
    assert scan.metrics_problem(cls, classifier=True)[0] == "fails"
    cls["test"]["average_precision"] = 0.9
    assert scan.metrics_problem(cls, classifier=True) is None
    assert scan.metrics_problem(None, classifier=False)[0] == "unchecked"
    # a multi-class (outcome) model is judged, and ranked, by its hill/omega scores
    multi = {"test": {"binary_hill_omega": {"average_precision": 0.97}},
             "reference": {"no_skill": {"test": {"binary_hill_omega": {"average_precision": 0.14}}}}}
    assert scan.metrics_problem(multi, classifier=True) is None and scan.classifier_score(multi) == 0.97
    multi["test"]["binary_hill_omega"]["average_precision"] = 0.2
    assert scan.metrics_problem(multi, classifier=True)[0] == "fails"


def test_the_trained_outcome_classifiers_are_checked_against_their_metrics(scene_dir):
    """The fixture's classifiers are multi-class, as the workflow trains them: their metrics files
    score them (neither is 'unchecked') and rank them."""
    for name in ("xgb", "nn_classifier"):
        metrics = json.loads((scene_dir / "metrics" / f"{name}.json").read_text())
        assert "classes" in metrics and scan.metrics_problem(metrics, classifier=True) is None, name
        assert 0.0 < scan.classifier_score(metrics) <= 1.0


def test_verify_refuses_where_the_solver_finds_no_shape(scene_dir, capsys, tmp_path):
    """Pressure 3e-4 pN/nm^2 on r = 200 nm at 0.02 pN/nm is 1.5 times the Laplace bound (2e-4):
    the solver has no shape at any c0, so no profile is written, whatever the regressor says."""
    csv = tmp_path / "p.csv"
    rc, out, err = run(scene_dir, capsys, "--pressure-pN-per-nm2", "3e-4", "--verify", "--out", str(csv), c0="0:0.02:3",
                       point=("--radius-nm", "200", "--tension-pN-per-nm", "0.02"))
    assert rc == 0
    assert "solver (--verify" in out and "no shape at any c0: no_equilibrium" in out and "exceeds 2 tension / radius" in out
    assert "no open shape here" in err
    assert not csv.exists()


def test_verify_reports_the_solvers_onset_and_writes_its_shapes(scene_dir, capsys, tmp_path):
    """r = 200 nm, 0.05 pN/nm, no pressure: the solver's first omega lies between 0.0242 and
    0.0245 1/nm (a fine sweep). On the grid 0.02, 0.022, ..., 0.028 (after c0 = 0) the first
    omega grid point is 0.026, but the onset is located on the traced branch, not on the grid:
    inside the fine sweep's bracket, with the bud there, and the window open to the range's top."""
    csv = tmp_path / "p.csv"
    rc, out, _ = run(scene_dir, capsys, "--verify", "--out", str(csv), c0="0,0.02,0.022,0.024,0.026,0.028")
    assert rc == 0
    lines = out.splitlines()
    solver = lines.index(next(line for line in lines if line.startswith("solver (--verify")))
    onset = re.fullmatch(r"omega onset: c0 = ([0-9.]+) 1/nm \(c0 r = [0-9.]+ \+- 0\.0001\): the branch from the flat "
                         r"membrane turns past vertical", lines[solver + 1].strip())
    assert onset and 0.0242 < float(onset.group(1)) < 0.0245
    assert lines[solver + 2].strip().startswith("the bud there: height")
    assert lines[solver + 3].strip().startswith(f"omega window: from c0 = {onset.group(1)} to 0.028 1/nm (and on past the range's top)")
    table = pd.read_csv(csv)
    assert "solver" in set(table["model"])


def test_a_missing_feature_and_a_bad_c0_are_named(scene_dir, capsys):
    """(Moved from test_models.py with the old single-c0 predict test.)"""
    rc, _, err = run(scene_dir, capsys, point=("--radius-nm", "200", "--tension-pN-per-nm", "0.05"))
    assert rc == 2 and "needs ['--pressure-pN-per-nm2']" in err
    rc, _, err = run(scene_dir, capsys, c0="-1")
    assert rc == 2 and "--c0-per-nm '-1'" in err


def test_models_only_predict_loads_no_torch_xgboost_or_sklearn(scene_dir, tmp_path):
    """From the models' portable copies, a fresh interpreter answers without importing torch,
    XGBoost or scikit-learn (7 s of imports on the 2-core machine), with both classifiers' onsets.
    (That the copies predict what the originals do: tests/test_models.py.)"""
    import os
    import subprocess

    argv = ["predict", "--models-dir", str(scene_dir / "models"), "--c0-per-nm", "0:0.07:40", "--radius-nm", "200",
            "--tension-pN-per-nm", "0.05", "--pressure-pN-per-nm2", "0"]
    code = ("import sys; from budmap.cli import main; rc = main(sys.argv[1:]); "
            "print('HEAVY', [m for m in ('torch', 'xgboost', 'sklearn') if m in sys.modules]); sys.exit(rc)")
    env = os.environ | {"PYTHONPATH": str(ROOT / "workflow" / "scripts")}
    done = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True, env=env)
    assert done.returncode == 0, done.stderr
    assert "HEAVY []" in done.stdout
    onset_lines = [line for line in done.stdout.splitlines() if line.strip().startswith(("xgb", "nn_classifier"))]
    assert len(onset_lines) == 2


# --- models on the groups: answers and refusals in group space (docs/groups.md) ---------------------


@pytest.fixture(scope="module")
def group_scene_dir(tmp_path_factory, scene_dir):
    """The same synthetic scene's xgb and regressor_scaled, trained on the groups the pressure
    scene varies (c0 r, c0 sqrt(kappa / tension), log10 L, P / 2L) instead of its parameters."""
    from budmap.models.features import scene_features

    features = list(scene_features(["tension_pN_per_nm", "radius_nm", "pressure_pN_per_nm2"], FIXED, "groups"))
    frame = pd.read_parquet(scene_dir / "dataset.parquet")
    cfg = copy.deepcopy(yaml.safe_load((ROOT / "config" / "config.yaml").read_text())["training"])
    default = cfg["presets"]["default"]
    default["xgb"]["n_estimators"], default["xgb"]["early_stopping_rounds"] = 100, 10
    default["regressors"]["scaled"]["max_epochs"] = 30
    root = tmp_path_factory.mktemp("group_results") / "pressure"
    (root / "models").mkdir(parents=True)
    (root / "metrics").mkdir()
    model, scores = train.train_classifier(frame, features, "xgb", cfg, threads=1)
    model.save(root / "models" / "xgb.ubj")
    train.write_metrics(scores, root / "metrics" / "xgb.json", "pressure")
    model, scores = train.train_regressor(frame, features, "scaled", cfg, threads=1)
    model.save(root / "models" / "regressor_scaled.pt")
    train.write_metrics(scores, root / "metrics" / "regressor_scaled.json", "pressure")
    (root / "dataset.parquet").write_bytes((scene_dir / "dataset.parquet").read_bytes())
    return root


def test_a_radius_outside_the_box_at_trained_groups_is_answered(scene_dir, group_scene_dir, capsys):
    """r = 1000 nm (the box is 25-500 nm) at 0.002 pN/nm: L = 0.002 x 1000^2 / 320 = 6.25, inside the
    trained L range (0.006-117), and c0 up to 0.02 (c0 r <= 20, c0 sqrt(kappa / tension) <= 8, inside
    the trained 0-34 and 0-9). The group models answer; the raw models refuse the radius."""
    point = ("--radius-nm", "1000", "--tension-pN-per-nm", "0.002", "--pressure-pN-per-nm2", "0")
    rc, out, err = run(group_scene_dir, capsys, c0="0:0.02:21", point=point)
    assert rc == 0, err
    assert "lies outside" not in err and "xgb" in out and "omega onset" in out
    rc, _, err = run(scene_dir, capsys, c0="0:0.02:21", point=point)
    assert rc == 2 and "--radius-nm = 1000 lies outside the range" in err


def test_groups_outside_the_trained_range_are_refused_by_name(group_scene_dir, capsys):
    """r = 1000 nm at 0.15 pN/nm: L = 0.15 x 1000^2 / 320 = 468.75 (printed 468.7), far past the trained L range;
    the message names L by its formula, its value, and the flags that move it."""
    point = ("--radius-nm", "1000", "--tension-pN-per-nm", "0.15", "--pressure-pN-per-nm2", "0")
    rc, _, err = run(group_scene_dir, capsys, c0="0:0.03:31", point=point)
    assert rc == 2
    assert "L = tension r^2 / kappa = 468.7 lies outside the range xgb was trained on" in err
    assert "lower --tension-pN-per-nm or --radius-nm" in err and "--extrapolate" in err


def test_past_the_laplace_bound_the_rule_answers_not_a_model(group_scene_dir, capsys, tmp_path):
    """r = 200 nm, 0.01 pN/nm, 3e-4 pN/nm^2: P / 2L = 3e-4 x 200 / (2 x 0.01) = 3, three times the
    Laplace bound (L = 1.25, P = 7.5 against P_max = 2.5 + 0.25 - 0.35 x 1.25^0.35 = 2.37): no
    equilibrium at any c0, stated with the bound's numbers, every probability the rule's."""
    point = ("--radius-nm", "200", "--tension-pN-per-nm", "0.01", "--pressure-pN-per-nm2", "3e-4")
    table = tmp_path / "p.csv"
    rc, out, err = run(group_scene_dir, capsys, "--probabilities-out", str(table), point=point)
    assert rc == 0, err
    assert "no equilibrium at any c0" in out and "2 tension / r = 1e-4" in out.replace("0.0001", "1e-4")
    proba = pd.read_csv(table)
    assert (proba["no_equilibrium"] == 1.0).all()


def test_disagreeing_classifiers_are_said_so():
    """Onsets 0.0145 and 0.0152 on a grid of step 0.0007 differ by one step: no warning; 0.0145
    against 0.0160 (two steps) or against none: a warning naming both."""
    from budmap.models.predict import classifiers_disagree

    grid = np.linspace(0.0, 0.0693, 100)  # step 0.0007
    on = lambda v: (scan.Onset(v), None)  # noqa: E731
    assert classifiers_disagree({"xgb": on(0.0145), "nn_classifier": on(0.0151)}, grid) == ""
    assert "differ by more than one grid step" in classifiers_disagree({"xgb": on(0.0145), "nn_classifier": on(0.0160)}, grid)
    text = classifiers_disagree({"xgb": on(None), "nn_classifier": on(0.0145)}, grid)
    assert "nn_classifier finds the omega onset at 0.0145" in text and "xgb no omega" in text
    assert classifiers_disagree({"xgb": on(0.0145)}, grid) == ""


def test_the_best_classifier_leads_and_the_preview_has_no_word_of_its_own(scene_dir, capsys):
    rc, out, _ = run(scene_dir, capsys)
    assert rc == 0
    lines = [line.strip() for line in out.splitlines() if line.strip().startswith(("xgb", "nn_classifier"))]
    assert len(lines) == 2 and "(best by test scores)" in lines[0] and "best" not in lines[1]
    preview = [line for line in out.splitlines() if "preview of the shape at the onset" in line]
    assert all("hill" not in line and "omega" not in line for line in preview)


def test_sweep_and_verify_answer_the_newcomers_question_in_the_same_words(scene_dir, capsys, tmp_path):
    """A 150 nm particle at 0.02 pN/nm, no pressure, patch as rigid as the membrane, c0 0..0.07 in
    100 points (the issue's question): the grid's last hill is 0.0141414 and its first omega
    0.0148485 1/nm; on the branch the omega opens between them, and the open shapes end at the
    upper fold just below 0.0155556 (the grid point past it: closed_neck, the neck closes). Branch
    2, the stable omega branch reached past two folds, holds buds from its lower fold near 0.00998
    1/nm at a higher energy than the primary hill there. budmap sweep prints it without pandas,
    and predict --verify reads it in the same words."""
    point = ["--radius-nm", "150", "--tension-pN-per-nm", "0.02", "--pressure-pN-per-nm2", "0"]
    assert main(["sweep", *point, "--c0-per-nm", "0:0.07:100", "--out", str(tmp_path / "rows.parquet")]) == 0
    swept = capsys.readouterr().out.splitlines()
    onset = next(line for line in swept if line.startswith("omega onset: c0 = "))
    assert 0.0141414 < float(onset.split()[4]) < 0.0148485
    end = next(line for line in swept if line.startswith("no open shape above c0 = "))
    assert 0.0148485 < float(end.split()[6]) < 0.0155556
    assert end.endswith("closed_neck, the neck closes past the snap-through")
    branch = next(line for line in swept if line.strip().startswith("branch 2: omega from c0 = 0.00998"))
    energy, primary = (float(v) for v in re.findall(r"energy (\d+) pN nm against the primary shape's (\d+)", branch)[0])
    assert energy > primary
    rc, out, _ = run(scene_dir, capsys, "--verify", c0="0:0.07:100", point=tuple(point))
    assert rc == 0
    lines = [line.strip() for line in out.splitlines()]
    assert onset in lines and end in lines and branch.strip() in lines


def test_tension_zero_is_refused_by_the_models_with_the_reason(group_scene_dir, capsys):
    rc, _, err = run(group_scene_dir, capsys, point=("--radius-nm", "100", "--tension-pN-per-nm", "0",
                                                     "--pressure-pN-per-nm2", "0"))
    assert rc == 2
    assert "a tensionless membrane has L = tension r^2 / kappa = 0, outside the range" in err
    assert "budmap sweep --tension-pN-per-nm 0" in err


# --- the boundary models lead (docs/boundary.md) -----------------------------------------------------


@pytest.fixture(scope="module")
def boundary_scene_dir(tmp_path_factory, group_scene_dir):
    """The group models' scene with boundary models fitted on synthetic events (onset c0 r =
    sqrt(1/2 + 4 L)(1 - P / 2L), L from 0.05 to 100, P / 2L from 0 to 0.6; tests/synthetic_dataset.py)."""
    import shutil

    from synthetic_dataset import synthetic_events

    from budmap.boundary_fit import fit_boundaries

    root = tmp_path_factory.mktemp("boundary_results") / "pressure"
    shutil.copytree(group_scene_dir, root)
    models, _, arrays, _ = fit_boundaries(synthetic_events(120, seed=4), ["tension_pN_per_nm", "radius_nm",
                                                                          "pressure_pN_per_nm2"], FIXED)
    models.save(root / "models" / "boundary.meta.json", arrays)
    return root


def test_predict_at_1000_nm_leads_with_the_boundary_models_onset(boundary_scene_dir, capsys):
    """r = 1,000 nm, 0.0032 pN/nm, no pressure: L = 0.0032 x 1000^2 / 320 = 10 (trained: 0.05-100),
    P / 2L = 0. The synthetic onset is c0 r = sqrt(0.5 + 40) = 6.364, c0 = 0.006364 1/nm: predict
    prints it first, with its 95% interval, before the classifiers' readings; the end too."""
    point = ("--radius-nm", "1000", "--tension-pN-per-nm", "0.0032", "--pressure-pN-per-nm2", "0")
    rc, out, err = run(boundary_scene_dir, capsys, c0="0:0.02:21", point=point)
    assert rc == 0, err
    lines = out.splitlines()
    first = next(i for i, line in enumerate(lines) if line.strip().startswith("omega onset:"))
    assert first < next(i for i, line in enumerate(lines) if line.strip().startswith("xgb"))
    found = re.search(r"omega onset: +c0 = ([0-9.]+) ± ([0-9.e-]+) 1/nm \(c0 r = ([0-9.]+)", lines[first])
    assert found, lines[first]
    c0, u, c0r = (float(v) for v in found.groups())
    assert c0 == pytest.approx(0.006364, rel=0.01) and 0 < u < 0.0002 and c0r == pytest.approx(c0 * 1000, rel=1e-3)
    assert "open shapes end:" in out and "window closes:" in out and "not modelled" in out


def test_boundary_models_outside_their_groups_are_not_asked(boundary_scene_dir, capsys, tmp_path):
    """Boundary models fitted on events with L from 2 to 100 only, asked at L = 0.004 x 200^2 / 320 = 0.5
    (inside the classifiers' range): they say they are not asked, naming L by its formula, and the
    classifiers still answer."""
    import shutil

    from synthetic_dataset import synthetic_events

    from budmap.boundary_fit import fit_boundaries

    root = tmp_path / "pressure"
    shutil.copytree(boundary_scene_dir, root)
    models, _, arrays, _ = fit_boundaries(synthetic_events(40, seed=8, tension_groups=(2.0, 100.0)),
                                          ["tension_pN_per_nm", "radius_nm", "pressure_pN_per_nm2"], FIXED)
    models.save(root / "models" / "boundary.meta.json", arrays)
    point = ("--radius-nm", "200", "--tension-pN-per-nm", "0.004", "--pressure-pN-per-nm2", "0")
    rc, out, err = run(root, capsys, point=point)
    assert rc == 0, err
    assert "not asked: L = tension r^2 / kappa lies outside the range they were fitted on" in out
    assert "xgb" in out


def test_boundary_and_classifier_disagreement_is_said():
    """A classifier onset at 0.0100 (unsure over 0.0098 .. 0.0102) against a boundary onset of
    0.0090 ± 0.0001: the intervals do not meet, and the warning says so; at 0.0099 ± 0.0002 they do."""
    from budmap.boundary import Answer
    from budmap.models.predict import boundary_disagreements

    onset = scan.Onset(0.0100, 0.0098, 0.0102)
    far = {"onset": Answer("onset", "smooth", 1.0, 0.9, 0.01, 100.0)}
    near = {"onset": Answer("onset", "smooth", 1.0, 0.99, 0.02, 100.0)}
    said = boundary_disagreements(far, {"xgb": (onset, None)}, {}, (0.0, 0.07))
    assert len(said) == 1 and "differ by more than their stated uncertainties" in said[0]
    assert boundary_disagreements(near, {"xgb": (onset, None)}, {}, (0.0, 0.07)) == []
    none = {"onset": Answer("onset", "none", 0.97, None, None, 100.0)}
    assert "finds no omega onset" in boundary_disagreements(none, {"xgb": (onset, None)}, {}, (0.0, 0.07))[0]


def test_without_a_c0_grid_the_default_is_uniform_in_c0_r(group_scene_dir, capsys):
    """No --c0-per-nm at r = 1,000 nm: 100 points from 0 to the largest c0 r every model was trained
    on at this point (c0 r <= its top, c0 sqrt(kappa / tension) <= its top): uniform in c0 r, so
    c0 steps of top / 99 / 1000, and no grid point cut."""
    argv = ["predict", "--models-dir", str(group_scene_dir / "models"), "--radius-nm", "1000",
            "--tension-pN-per-nm", "0.002", "--pressure-pN-per-nm2", "0"]
    rc = main(argv)
    out, err = capsys.readouterr()
    assert rc == 0, err
    header = re.search(r"c0 0 \.\. ([0-9.e-]+) 1/nm, 100 point\(s\) \(step ([0-9.e-]+)\)", out)
    assert header, out
    top, step = (float(v) for v in header.groups())
    assert step == pytest.approx(top / 99, rel=1e-2) and "is not answered" not in err


def test_the_boundary_models_load_without_scikit_learn(boundary_scene_dir):
    """A fresh interpreter answers with the boundary models (their Gaussian processes as arrays)
    without importing scikit-learn, torch or XGBoost."""
    import os
    import subprocess

    argv = ["predict", "--models-dir", str(boundary_scene_dir / "models"), "--c0-per-nm", "0:0.02:21", "--radius-nm",
            "1000", "--tension-pN-per-nm", "0.0032", "--pressure-pN-per-nm2", "0"]
    code = ("import sys; from budmap.cli import main; rc = main(sys.argv[1:]); "
            "print('HEAVY', [m for m in ('torch', 'xgboost', 'sklearn') if m in sys.modules]); sys.exit(rc)")
    env = os.environ | {"PYTHONPATH": str(ROOT / "workflow" / "scripts")}
    done = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True, env=env)
    assert done.returncode == 0, done.stderr
    assert "HEAVY []" in done.stdout and "omega onset:" in done.stdout
