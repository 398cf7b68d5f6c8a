"""Models on a small synthetic dataset: better than no skill, reload identically, warn outside range."""

from __future__ import annotations

import copy
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT / "workflow" / "scripts") not in sys.path:
    sys.path.insert(0, str(ROOT / "workflow" / "scripts"))

from synthetic_dataset import write_synthetic_dataset  # noqa: E402

from budmap.dataset import read_dataset  # noqa: E402
from budmap.models import metrics, train  # noqa: E402
from budmap.models.features import OutsideTrainingRange  # noqa: E402
from budmap.models.io import load_classifier, load_regressor  # noqa: E402
from budmap.models.portable import outcome_probabilities, sidecar_path  # noqa: E402

FEATURES = ["c0_per_nm", "tension_pN_per_nm", "radius_nm", "pressure_pN_per_nm2"]


@pytest.fixture(scope="module")
def frame(tmp_path_factory):
    """Written and read through the dataset schema, as the workflow's datasets are."""
    path = tmp_path_factory.mktemp("data") / "dataset.parquet"
    write_synthetic_dataset(path, n_combos=80, n_c0=25, seed=0)
    return read_dataset(path)


@pytest.fixture(scope="module")
def training():
    """The shipped config's training section, with the default preset cut short to run in seconds."""
    cfg = copy.deepcopy(yaml.safe_load((ROOT / "config" / "config.yaml").read_text())["training"])
    default = cfg["presets"]["default"]
    default["xgb"]["n_estimators"], default["xgb"]["early_stopping_rounds"] = 1000, 20  # stops early (~310)
    assert default["nn_classifier"]["monitor"] == "none" and default["nn_classifier"]["max_epochs"] == 300  # the preset's own
    for settings in default["regressors"].values():
        settings["max_epochs"], settings["patience"] = 40, 10
    return cfg


@pytest.fixture(scope="module")
def trained(frame, training, tmp_path_factory):
    out = tmp_path_factory.mktemp("models")
    result = {}
    for kind, name in (("xgb", "xgb.ubj"), ("nn_classifier", "nn_classifier.pt")):
        model, scores = train.train_classifier(frame, FEATURES, kind, training, threads=1)
        model.save(out / name)
        result[kind] = (model, scores, out / name)
    for variant in ("paper", "scaled"):
        model, scores = train.train_regressor(frame, FEATURES, variant, training, threads=1)
        model.save(out / f"regressor_{variant}.pt")
        result[variant] = (model, scores, out / f"regressor_{variant}.pt")
    result["dir"] = out
    return result


@pytest.mark.parametrize("kind", ["xgb", "nn_classifier"])
def test_classifier_beats_no_skill(trained, kind):
    """On the paper's binary problem (hill against omega, rows with a shape) and per outcome."""
    _, scores, _ = trained[kind]
    test, no_skill = scores["test"]["binary_hill_omega"], scores["reference"]["no_skill"]["test"]["binary_hill_omega"]
    assert test["positives"] > 0 and test["negatives"] > 0
    assert test["average_precision"] > no_skill["average_precision"] + 0.3
    assert test["auprc"] > no_skill["auprc"]
    for name, cls in scores["test"]["per_class"].items():
        if cls["n"]:
            ref = scores["reference"]["no_skill"]["test"]["per_class"][name]
            assert cls["average_precision"] > ref["average_precision"], name


@pytest.mark.parametrize("kind", ["xgb", "nn_classifier"])
def test_classifier_predicts_every_physical_outcome(trained, frame, kind):
    """Trained on every labelled grid point (unresolved never), the model's classes are the
    synthetic dataset's four physical outcomes; probabilities sum to 1 and P(omega) is the
    binary interface; the most probable outcome recalls some of each class of the test split, and
    XGBoost more than half (the synthetic omega band is two c0 steps wide)."""
    model, scores, path = trained[kind]
    loaded = load_classifier(path)
    assert loaded.classes == model.classes == ("hill", "omega", "closed_neck", "no_equilibrium")
    rows = frame[frame["outcome"] != "unresolved"]
    proba = loaded.predict_outcome_proba(rows)
    assert proba.shape == (len(rows), 4)
    np.testing.assert_allclose(proba.sum(axis=1), 1.0, rtol=1e-5)
    np.testing.assert_allclose(loaded.predict_proba(rows), proba[:, 1])
    table = outcome_probabilities(loaded, rows)
    assert list(table.columns) == list(loaded.classes) and (table.index == rows.index).all()
    assert sum(scores["rows"].values()) == len(rows)  # every labelled grid point, no unresolved one
    tested = {name: cls for name, cls in scores["test"]["per_class"].items() if cls["n"]}
    assert set(tested) >= {"hill", "omega", "closed_neck"}
    for name, cls in tested.items():
        assert cls["recall"] > (0.5 if kind == "xgb" else 0.0), (name, cls)
    cm = np.array(scores["test"]["confusion_matrix"])
    assert cm.shape == (4, 4) and cm.sum() == scores["test"]["n"]


def test_outcome_probabilities_of_a_binary_model():
    """A model without .classes (an omega classifier of before) is read as hill/omega, (1 - p, p)."""
    import pandas as pd

    class Binary:
        def predict_proba(self, frame):
            return np.array([0.25, 1.0])

    table = outcome_probabilities(Binary(), pd.DataFrame({"c0_per_nm": [0.0, 0.1]}))
    assert list(table.columns) == ["hill", "omega"]
    np.testing.assert_allclose(table.to_numpy(), [[0.75, 0.25], [0.0, 1.0]])


def test_regressors_train_on_shapes_only(trained, frame):
    """Only hill and omega rows have a profile to fit."""
    _, scores, _ = trained["scaled"]
    shapes = frame[frame["primary"] & frame["outcome"].isin(["hill", "omega"])]
    assert sum(scores["rows"].values()) == len(shapes)


@pytest.mark.filterwarnings("ignore::budmap.models.features.OutsideTrainingRange")
@pytest.mark.parametrize("kind", ["xgb", "nn_classifier"])
def test_classifier_reloads_and_predicts_identically(trained, frame, kind):
    model, _, path = trained[kind]
    loaded = load_classifier(path)
    assert loaded.name == kind and loaded.features == FEATURES
    if kind == "xgb":  # the reloaded booster predicts with the early-stopped best iteration too
        assert model.model.best_iteration < 999 and loaded.model.best_iteration == model.model.best_iteration
    rows = frame[frame["converged"]]
    np.testing.assert_array_equal(loaded.predict_proba(rows), model.predict_proba(rows))
    assert loaded.training_ranges["radius_nm"] == model.training_ranges["radius_nm"]


@pytest.mark.filterwarnings("ignore::budmap.models.features.OutsideTrainingRange")
@pytest.mark.parametrize("variant", ["paper", "scaled"])
def test_regressor_reloads_and_predicts_identically(trained, frame, variant):
    model, _, path = trained[variant]
    loaded = load_regressor(path)
    rows = frame[frame["converged"]]
    r, z = loaded.predict_profiles(rows)
    assert r.shape == z.shape == (len(rows), 50)
    r0, z0 = model.predict_profiles(rows)
    np.testing.assert_array_equal(r, r0)
    np.testing.assert_array_equal(z, z0)


@pytest.mark.filterwarnings("ignore::budmap.models.features.OutsideTrainingRange")
@pytest.mark.parametrize("name", ["xgb", "nn_classifier", "paper", "scaled"])
def test_portable_copy_predicts_as_the_original(trained, frame, name):
    """The numpy-only copy (budmap.models.portable) of each saved model gives the original's outputs:
    outcome probabilities within 1e-5 (XGBoost: the same trees, summed in another order; networks:
    the same float32 layers, softmax in float64), profiles within 1e-3 nm (float32 matrix products
    in another order, times radii of hundreds of nm). The XGBoost copy keeps only the trees of the
    early-stopped best iteration, which is what XGBoost predicts with."""
    from budmap.models.portable import load_portable, portable_path

    model, _, path = trained[name]
    assert portable_path(path).exists()
    copy_ = load_portable(path)
    rows = frame[frame["converged"]]
    assert copy_.features == model.features and copy_.training_ranges == model.training_ranges
    if name in ("xgb", "nn_classifier"):
        assert copy_.classes == model.classes
        np.testing.assert_allclose(copy_.predict_outcome_proba(rows), model.predict_outcome_proba(rows), atol=1e-5)
    else:
        for a, b in zip(copy_.predict_profiles(rows), model.predict_profiles(rows)):
            np.testing.assert_allclose(a, b, atol=1e-3)


def test_evaluation_jobs_load_without_torch(trained):
    """The workflow's evaluation jobs (maps, truth slices, sensitivity, error plots) load every
    model through io.load_for_evaluation: the networks as their numpy copies, XGBoost through
    XGBoost (the same booster as load_classifier's); torch is never imported, in a fresh
    interpreter that loads all four models and predicts with each."""
    paths = [str(trained[k][2]) for k in ("xgb", "nn_classifier", "paper", "scaled")]
    code = (
        "import sys, pandas as pd\n"
        "from budmap.models.io import load_for_evaluation\n"
        f"models = [load_for_evaluation(p) for p in {paths!r}]\n"
        f"row = pd.DataFrame({{f: [v] for f, v in zip({FEATURES!r}, [0.02, 0.05, 200.0, 1e-4])}})\n"
        "print([type(m).__name__ for m in models])\n"
        "models[0].predict_outcome_proba(row); models[1].predict_outcome_proba(row)\n"
        "models[2].predict_profiles(row); models[3].predict_profiles(row)\n"
        "print('torch' in sys.modules, 'xgboost' in sys.modules)\n"
    )
    done = subprocess.run([sys.executable, "-W", "ignore", "-c", code], capture_output=True, text=True,
                          env={**os.environ, "PYTHONPATH": str(ROOT / "workflow" / "scripts")}, timeout=120)
    assert done.returncode == 0, done.stderr
    kinds, imported = done.stdout.splitlines()
    assert kinds == str(["XGBoostClassifier", "PortableClassifier", "PortableRegressor", "PortableRegressor"])
    assert imported == "False True"


@pytest.mark.parametrize("activation", ["relu", "silu", "gelu", "tanh"])
def test_portable_network_is_the_torch_network(activation):
    """mlp_forward runs budmap.models.nets.build_mlp's network (dropout included, the identity in
    eval mode) with every activation the settings allow, to float32 rounding."""
    import torch

    from budmap.models.io import _linear_layers
    from budmap.models.nets import ACTIVATIONS, build_mlp, predict
    from budmap.models.portable import _ACTIVATIONS, mlp_forward

    assert set(_ACTIVATIONS) == set(ACTIVATIONS)
    torch.manual_seed(0)
    net = build_mlp(4, [{"dense": 16}, {"dropout": 0.2}, {"dense": 8}], 3, activation).eval()
    x = np.random.default_rng(0).random((64, 4)).astype(np.float32) * 3 - 1
    np.testing.assert_allclose(mlp_forward(_linear_layers(net), activation, x), predict(net, x), atol=1e-5)


def test_feature_scaling_is_sklearns_minmax():
    """FeatureScaler.transform writes out MinMaxScaler's transform (a constant column scales by 1)."""
    import pandas as pd
    from sklearn.preprocessing import MinMaxScaler

    from budmap.models.features import FeatureScaler

    rng = np.random.default_rng(1)
    train_rows = pd.DataFrame({"a": rng.normal(3.0, 2.0, 50), "b": np.full(50, 0.02), "c": rng.random(50) * 1e-4})
    scaler = FeatureScaler.fit(train_rows, ["a", "b", "c"])
    new = pd.DataFrame({"a": rng.normal(3.0, 4.0, 20), "b": rng.random(20), "c": rng.random(20) * 2e-4})
    expected = MinMaxScaler().fit(train_rows.to_numpy()).transform(new.to_numpy()).astype(np.float32)
    np.testing.assert_array_equal(scaler.transform(new, warn=False), expected)


@pytest.mark.filterwarnings("ignore::budmap.models.features.OutsideTrainingRange")
def test_scaled_regressor_keeps_r_nonnegative(trained, frame):
    r, _ = load_regressor(trained["scaled"][2]).predict_profiles(frame[frame["converged"]])
    assert (r >= 0).all()


def test_prediction_outside_training_range_warns(trained, frame):
    loaded = load_classifier(trained["xgb"][2])
    point = frame[frame["converged"]].head(1).copy()
    with warnings_none():
        loaded.predict_proba(point)
    point["radius_nm"], point["pressure_pN_per_nm2"] = 5000.0, 0.0  # no pressure: not past the Laplace bound
    with pytest.warns(OutsideTrainingRange, match="radius_nm"):
        loaded.predict_proba(point)
    with pytest.warns(OutsideTrainingRange, match="radius_nm"):
        load_regressor(trained["paper"][2]).predict_profiles(point)


class warnings_none:
    """Context manager failing on any OutsideTrainingRange warning."""

    def __enter__(self):
        import warnings

        self._ctx = warnings.catch_warnings()
        self._ctx.__enter__()
        warnings.simplefilter("error", OutsideTrainingRange)

    def __exit__(self, *exc):
        return self._ctx.__exit__(*exc)


def test_missing_feature_column_is_named(trained, frame):
    loaded = load_classifier(trained["nn_classifier"][2])
    with pytest.raises(ValueError, match="pressure_pN_per_nm2"):
        loaded.predict_proba(frame.drop(columns=["pressure_pN_per_nm2"]))


def test_metrics_json_has_the_keys(trained):
    for kind in ("xgb", "nn_classifier"):
        scores = json.loads(json.dumps(trained[kind][1]))  # plain JSON types only
        for split in ("validation", "test"):
            assert set(metrics.OUTCOME_KEYS) <= set(scores[split])
            assert set(metrics.OUTCOME_KEYS) <= set(scores["reference"]["knn_5"][split])
            for cls in scores[split]["per_class"].values():
                assert {"n", "precision", "recall", "auprc", "average_precision"} <= set(cls)
            binary = scores[split]["binary_hill_omega"]
            assert set(metrics.CLASSIFIER_KEYS) <= set(binary)
        binary = scores["test"]["binary_hill_omega"]
        assert np.array(binary["confusion_matrix_at_0.5"]).sum() == binary["n"]
    for variant in ("paper", "scaled"):
        scores = json.loads(json.dumps(trained[variant][1]))
        for split in ("validation", "test"):
            for cls in ("all", "omega", "hill"):
                assert set(metrics.REGRESSOR_KEYS) <= set(scores[split][cls])
                assert set(metrics.REGRESSOR_KEYS) <= set(scores["reference"]["knn_5"][split][cls])


def test_sidecar_holds_scaler_and_ranges(trained):
    meta = json.loads(sidecar_path(trained["scaled"][2]).read_text())
    assert meta["features"] == FEATURES and meta["preset"] == "default"
    assert meta["training_ranges"]["c0_per_nm"][0] == 0.0
    assert meta["target_transform"]["target"] == "radius_standardised"


def test_torch_training_is_deterministic_on_cpu(frame, training):
    runs = [train.train_classifier(frame, FEATURES, "nn_classifier", training, threads=1)[0] for _ in range(2)]
    for a, b in zip(runs[0].net.state_dict().values(), runs[1].net.state_dict().values()):
        assert np.array_equal(a.numpy(), b.numpy())


def test_bad_settings_are_rejected_before_training(frame, training):
    bad = copy.deepcopy(training)
    bad["presets"]["default"]["nn_classifier"]["lerning_rate"] = 0.1
    with pytest.raises(ValueError, match="lerning_rate"):
        train.train_classifier(frame, FEATURES, "nn_classifier", bad, threads=1)
    bad = copy.deepcopy(training)
    bad["presets"]["default"]["nn_classifier"]["monitor"] = "loss"  # early stopping needs a patience
    bad["presets"]["default"]["nn_classifier"].pop("patience", None)
    with pytest.raises(ValueError, match="patience"):
        train.train_classifier(frame, FEATURES, "nn_classifier", bad, threads=1)
    with pytest.raises(ValueError, match="rigidity_ratio"):
        train.train_classifier(frame.drop(columns=["rigidity_ratio"]), [*FEATURES[:3], "rigidity_ratio"], "xgb", training, 1)


def test_normalised_error_is_zero_for_a_perfect_curve_and_grows_with_offset():
    s = np.linspace(0, 1, 50)
    true = np.concatenate([300 * s, 80 * (1 - s) ** 2])[None, :]
    assert metrics.normalised_errors(true, true, 0.01)[0] == pytest.approx(0.0, abs=1e-9)
    shifted = true.copy()
    shifted[0, 50:] += 8.0  # 0.1 of the height
    assert metrics.normalised_errors(true, shifted, 0.01)[0] == pytest.approx(0.1, rel=0.3)


@pytest.mark.filterwarnings("ignore:.*only positive or negative samples:UserWarning")
def test_one_class_train_split_trains_and_says_so(frame, training):
    """Without omega rows the model still separates the other outcomes, says that the paper's
    binary problem has one class, and P(omega) is 0; one outcome alone is refused, naming it."""
    no_omega = frame[frame["outcome"] != "omega"]
    model, scores = train.train_classifier(no_omega, FEATURES, "xgb", training, threads=1)
    assert any("one class" in w for w in scores["warnings"])
    assert "omega" not in model.classes and not model.predict_proba(no_omega).any()
    assert scores["test"]["binary_hill_omega"] is None  # undefined without omega, not a made-up number
    with pytest.raises(ValueError, match="one outcome only .'hill'. below the Laplace bound"):
        train.train_classifier(frame[frame["outcome"] == "hill"], FEATURES, "xgb", training, threads=1)


def test_paper_preset_is_the_papers_settings():
    paper = yaml.safe_load((ROOT / "config" / "config.yaml").read_text())["training"]["presets"]["paper"]
    assert paper["xgb"] | {"tree_method": None, "max_bin": None} == {
        "objective": "binary:logistic", "learning_rate": 0.01, "max_depth": 100, "min_child_weight": 10,
        "gamma": 1.0, "subsample": 0.2, "colsample_bytree": 0.9, "n_estimators": 700,
        "tree_method": None, "max_bin": None, "early_stopping_rounds": None, "monotone_increasing_in_c0": False,
    }
    nn = paper["nn_classifier"]
    assert nn["layers"] == [{"dense": 10}, {"dense": 100}, {"dense": 100}, {"dropout": 0.5}, {"dense": 10}]
    assert (nn["activation"], nn["learning_rate"], nn["weight_decay"], nn["batch_size"]) == ("relu", 0.001, 0.0, 32)
    assert (nn["max_epochs"], nn["patience"], nn["schedule"], nn["resample_ratio"]) == (4000, 200, "none", 7)
    assert nn["monitor"] == "auprc"
    reg = paper["regressors"]["paper"]
    widths = [20, 20, 100, 0.25, 100, 0.25, 100, 20]
    assert [layer.get("dense", layer.get("dropout")) for layer in reg["layers"]] == widths
    assert (reg["learning_rate"], reg["batch_size"], reg["loss"], reg["target"]) == (0.001, 64, "mae", "nm")
    assert (reg["max_epochs"], reg["patience"], reg["schedule"]) == (4000, 200, "none")


@pytest.mark.parametrize("select_best", [True, False])
def test_fit_keeps_the_best_or_the_last_epoch(select_best):
    """A validation figure that only worsens after epoch 0 (lower is better): early stopping
    restores epoch 0's weights and stops after `patience` more epochs; select_best False
    (monitor: none) runs every epoch and keeps the last weights, whatever the figure says."""
    import torch

    from budmap.models import nets

    rng = np.random.default_rng(0)
    x = rng.normal(size=(64, 2)).astype(np.float32)
    y = (x[:, 0] > 0).astype(np.int64)
    settings = {"layers": [{"dense": 8}], "learning_rate": 0.05, "batch_size": 16, "max_epochs": 12,
                "patience": 3, "schedule": "onecycle"}
    net = nets.build_mlp(2, settings["layers"], 2)
    weights = []

    def score(model):
        weights.append([p.detach().clone() for p in model.parameters()])
        return float(len(weights))  # worse every epoch

    report = nets.fit(net, x, y, score, settings, seed=0, threads=1, device=torch.device("cpu"),
                      loss_fn=torch.nn.CrossEntropyLoss(), higher_is_better=False, select_best=select_best)
    kept = weights[0] if select_best else weights[-1]
    assert report.epochs == (1 + settings["patience"] if select_best else settings["max_epochs"])
    assert report.best_epoch == (0 if select_best else settings["max_epochs"] - 1)
    assert all(torch.equal(a, b) for a, b in zip(net.parameters(), kept))
    assert not all(torch.equal(a, b) for a, b in zip(weights[0], weights[-1]))  # training moved them


@pytest.mark.parametrize("kind", ["xgb", "nn_classifier"])
def test_no_equilibrium_is_the_laplace_rule_not_learned(trained, frame, kind):
    """Past the measured Laplace bound (budmap.groups.past_laplace_bound: P > 2 L + a - b L^c +
    margin) the synthetic dataset has no equilibrium, as the solver has none. The classifier never
    learns those rows (its learned classes lack no_equilibrium, its sidecar holds the rule) and
    answers them with certainty from the rule; every no_equilibrium row of the data is one the
    rule fires on, so its recall is 1."""
    from budmap.groups import past_laplace_bound

    model, scores, path = trained[kind]
    loaded = load_classifier(path)
    assert "no_equilibrium" not in loaded.learned_classes and "no_equilibrium" in loaded.classes
    assert loaded.rule is not None and scores["laplace_rule"]["contradicted_grid_points"] == 0
    assert scores["laplace_rule"]["no_equilibrium_left_to_the_model"] == 0
    fired = past_laplace_bound(frame["pressure_pN_per_nm2"], frame["tension_pN_per_nm"], frame["radius_nm"])
    assert fired.any() and (frame.loc[fired, "outcome"] == "no_equilibrium").all()
    proba = outcome_probabilities(loaded, frame[fired])
    assert (proba["no_equilibrium"] == 1.0).all()
    assert scores["validation"]["per_class"]["no_equilibrium"]["recall"] == 1.0  # (the test split has none)
