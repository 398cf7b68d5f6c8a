"""The dimensionless groups (budmap.groups) and the model features built on them
(budmap.models.features): one point worked by hand, the scale symmetry on the solver itself, and
which groups each kind of scene gives its models."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parents[1]
for path in (ROOT / "workflow" / "scripts", ROOT / "benchmarks"):
    if str(path) not in sys.path:
        sys.path.insert(0, str(path))

from budmap import groups  # noqa: E402
from budmap.models.features import FeatureScaler, feature_inputs, feature_values, scene_features  # noqa: E402

# r = 100 nm, tension 0.02 pN/nm, pressure 1e-4 pN/nm^2, kappa 320 pN nm, c0 0.03 1/nm, g = 20
POINT = {"radius_nm": 100.0, "tension_pN_per_nm": 0.02, "pressure_pN_per_nm2": 1e-4, "kappa_pN_nm": 320.0,
         "c0_per_nm": 0.03, "edge_steepness": 20.0}


def test_groups_of_one_point_worked_by_hand():
    """c0 r = 0.03 x 100 = 3; L = 0.02 x 100^2 / 320 = 0.625; P = 1e-4 x 100^3 / 320 = 0.3125;
    P / 2L = 0.25 (= 1e-4 x 100 / (2 x 0.02), a quarter of the Laplace bound 2 tension / r);
    the edge's width over r = 20^2 / (2 x 20 x 100^2) = 1e-3 (0.1 nm at r = 100 nm); c0 in the
    bending length, c0 sqrt(kappa / tension) = 0.03 x sqrt(16000) = 3 / sqrt(0.625) = 3.7947."""
    p = POINT
    assert groups.curvature_group(p["c0_per_nm"], p["radius_nm"]) == pytest.approx(3.0)
    assert groups.tension_group(p["tension_pN_per_nm"], p["radius_nm"], p["kappa_pN_nm"]) == pytest.approx(0.625)
    assert groups.pressure_group(p["pressure_pN_per_nm2"], p["radius_nm"], p["kappa_pN_nm"]) == pytest.approx(0.3125)
    assert groups.laplace_fraction(p["pressure_pN_per_nm2"], p["tension_pN_per_nm"], p["radius_nm"]) == pytest.approx(0.25)
    assert groups.edge_group(p["edge_steepness"], p["radius_nm"]) == pytest.approx(1e-3)
    assert groups.curvature_bending_length(p["c0_per_nm"], p["tension_pN_per_nm"], p["kappa_pN_nm"]) == pytest.approx(
        3.0 / np.sqrt(0.625))
    frame = pd.DataFrame([p])
    values = feature_values(frame, ["curvature_group", "log10_tension_group", "pressure_group", "laplace_fraction"])
    np.testing.assert_allclose(values[0], [3.0, np.log10(0.625), 0.3125, 0.25])


def test_physical_from_groups_inverts_the_groups():
    """The same groups at r = 1000 nm: tension 0.625 x 320 / 1000^2 = 2e-4 pN/nm, pressure
    0.3125 x 320 / 1000^3 = 1e-7 pN/nm^2, c0 = 3 / 1000 = 0.003 1/nm."""
    back = groups.physical_from_groups({"curvature_group": 3.0, "tension_group": 0.625, "pressure_group": 0.3125,
                                        "rigidity_ratio": 0.5}, 1000.0)
    assert back["tension_pN_per_nm"] == pytest.approx(2e-4)
    assert back["pressure_pN_per_nm2"] == pytest.approx(1e-7)
    assert back["c0_per_nm"] == pytest.approx(0.003)
    assert back["rigidity_ratio"] == 0.5 and back["radius_nm"] == 1000.0


def test_scene_features_model_only_the_groups_a_scene_varies():
    fixed0 = {"pressure_pN_per_nm2": 0.0, "rigidity_ratio": 1.0, "kappa_pN_nm": 320.0}
    pressure = ["tension_pN_per_nm", "radius_nm", "pressure_pN_per_nm2"]
    rigidity = ["tension_pN_per_nm", "radius_nm", "rigidity_ratio"]
    tension = ("curvature_group", "curvature_bending_length", "log10_tension_group")
    assert scene_features(pressure, {"rigidity_ratio": 1.0}) == (*tension, "laplace_fraction")
    assert scene_features(rigidity, fixed0) == (*tension, "rigidity_ratio")
    assert scene_features(rigidity, fixed0, "raw") == ("c0_per_nm", *rigidity)
    # a fixed nonzero pressure still moves P / 2L when the radius or tension varies
    assert "laplace_fraction" in scene_features(["radius_nm"], {"pressure_pN_per_nm2": 1e-4})
    assert scene_features(["gaussian_modulus_step"], fixed0) == ("curvature_group", "gaussian_modulus_step")
    assert "edge_group" in scene_features(["edge_steepness", "radius_nm"], fixed0)
    with pytest.raises(ValueError, match="training.features.*'physical'"):
        scene_features(rigidity, fixed0, "physical")


def test_scaler_keeps_the_fixed_inputs_and_names_a_missing_column():
    """kappa is an input of L but no feature: the scaler records the train split's one value and
    fills it where a frame leaves it out; a missing varied column is named."""
    rng = np.random.default_rng(0)
    train = pd.DataFrame({"c0_per_nm": rng.uniform(0, 0.07, 50), "tension_pN_per_nm": rng.uniform(0.003, 0.15, 50),
                          "radius_nm": rng.uniform(25, 500, 50), "kappa_pN_nm": 320.0})
    features = ("curvature_group", "log10_tension_group")
    assert feature_inputs(features) == ("c0_per_nm", "radius_nm", "tension_pN_per_nm", "kappa_pN_nm")
    scaler = FeatureScaler.fit(train, features)
    assert scaler.fixed == {"kappa_pN_nm": 320.0}
    again = FeatureScaler.from_json(scaler.to_json())
    np.testing.assert_array_equal(again.transform(train.drop(columns="kappa_pN_nm"), warn=False),
                                  scaler.transform(train, warn=False))
    with pytest.raises(ValueError, match="tension_pN_per_nm"):
        scaler.transform(train.drop(columns="tension_pN_per_nm"))


def test_collapse_small_case_same_groups_same_labels():
    """The collapse benchmark's small case: L = 0.78, no pressure, c0 r from 0 to 2 in steps of
    0.1, solved at r = 50 and 400 nm (the edge's width over r is 4e-3 and 6e-5). Every grid point
    has the same label and outcome at both radii: hills up to 1.5, one omega at 1.6 (a window one
    step wide), closed necks above. The shapes agree in z / r to 1e-4 of r at the median and to
    3% at worst, the omega beside the fold (benchmarks/collapse.py, docs/groups.md)."""
    from collapse import compare, omega_onset_c0r, solve_group_point

    grid = np.linspace(0.0, 2.0, 21)
    point = {"tension_group": 0.78, "pressure_group": 0.0, "rigidity_ratio": 1.0}
    small, large = (solve_group_point(point, r, grid) for r in (50.0, 400.0))
    diff = compare(small, large)
    assert diff["shapes_compared"] == 17
    assert diff["labels_differ"] == 0 and diff["outcomes_differ"] == 0 and diff["shape_found_differs"] == 0
    assert diff["median_dz_over_radius"] < 1e-4 and diff["max_dz_over_radius"] < 0.03
    assert omega_onset_c0r(small) == omega_onset_c0r(large) == pytest.approx(1.6)
    assert list(small["outcome"].iloc[16:]) == ["omega"] + ["closed_neck"] * 4


def test_scan_reads_the_groups_names_without_importing_models():
    """budmap.scan sits below the models in the house: it takes C0_FEATURES and GROUP_FEATURES
    from budmap.groups, so importing it loads no budmap.models module (and models.features
    re-exports the very same objects)."""
    import subprocess

    code = ("import sys, budmap.scan; bad = [m for m in sys.modules if m.startswith('budmap.models')]; "
            "print(bad); raise SystemExit(1 if bad else 0)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env={"PYTHONPATH": str(ROOT / "workflow" / "scripts"), "PATH": "/usr/bin:/bin"})
    assert done.returncode == 0, done.stdout + done.stderr
    from budmap.models import features

    assert features.GROUP_FEATURES is groups.GROUP_FEATURES and features.C0_FEATURES is groups.C0_FEATURES


def test_the_onset_law_at_one_L_by_hand():
    """L = 4 (e.g. r = 200 nm at 0.032 pN/nm: 0.032 x 200^2 / 320 = 4), rigidity ratio 1, no
    pressure: c0 r = 2 sqrt(4) - 0.1246 - 0.0654 / sqrt(4) = 4 - 0.1246 - 0.0327 = 3.8427, so c0 =
    0.0192135 1/nm at 200 nm. A patch half as rigid buds as at L / 0.5^1.45 = 4 x 2.73208 = 10.9283:
    2 x 3.30580 - 0.1246 - 0.0654 / 3.30580 = 6.4672. At large L the law's c0 r / (2 sqrt(L)) tends
    to 1 (c0 -> 2 sqrt(tension / kappa)): (89.443 - 0.1246 - 0.0015) / 89.443 = 0.99859 at L = 2,000."""
    L = groups.tension_group(0.032, 200.0, 320.0)
    assert L == pytest.approx(4.0)
    assert groups.onset_law_c0r(L) == pytest.approx(3.8427, abs=1e-4)
    assert groups.onset_law_c0r(L) / 200.0 == pytest.approx(0.0192135, rel=1e-5)
    assert groups.onset_law_c0r(4.0, rigidity_ratio=0.5) == pytest.approx(6.4672, abs=1e-4)
    assert groups.onset_law_c0r(2000.0) / (2 * np.sqrt(2000.0)) == pytest.approx(0.99859, abs=1e-5)
