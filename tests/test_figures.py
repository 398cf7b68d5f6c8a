"""Figures render (non-empty, not blank) from synthetic inputs; the truth-slice agreement is right;
the smoke run renders every figure and the report names each one."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import matplotlib.image as mpimg
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT / "workflow" / "scripts") not in sys.path:
    sys.path.insert(0, str(ROOT / "workflow" / "scripts"))

from synthetic_dataset import omega_threshold_per_nm, synthetic_dataset  # noqa: E402
from workflow_helpers import SOLVER_BENCHMARK as BENCHMARK  # noqa: E402

from budmap import truth  # noqa: E402
from budmap.config import Scene, held_parameters  # noqa: E402
from budmap.models.features import FeatureScaler  # noqa: E402
from budmap.plots.common import save  # noqa: E402
from budmap.plots.data_phase_map import plot_data_phase_map  # noqa: E402
from budmap.plots.example_shapes import NECK_RATIO, neck_index, neck_ratio, pick_examples, plot_example_shapes  # noqa: E402
from budmap.plots.model_phase_map import plane_frame, plot_model_phase_map  # noqa: E402
from budmap.plots.regression_errors import plot_regression_errors  # noqa: E402
from budmap.plots.speed_accuracy import plot_speed_accuracy, read_benchmark  # noqa: E402
from budmap.plots.truth_slice import plot_truth_slice  # noqa: E402

FEATURES = ["c0_per_nm", "tension_pN_per_nm", "radius_nm", "pressure_pN_per_nm2"]
AT = {"radius_nm": 96.25, "pressure_pN_per_nm2": 1.5e-4}
HELD = {"pressure_pN_per_nm2": AT["pressure_pN_per_nm2"]}
SCENE = Scene.from_dict(
    {
        "name": "pressure",
        "description": "synthetic",
        "vary": {
            "tension_pN_per_nm": {"min": 0.003, "max": 0.15, "steps": 30},
            "radius_nm": {"min": 25.0, "max": 500.0, "steps": 41},
            "pressure_pN_per_nm2": {"min": 0.0, "max": 3.0e-4, "steps": 30},
        },
        "fixed": {"rigidity_ratio": 1.0, "kappa_pN_nm": 320.0, "edge_steepness": 20.0, "gaussian_modulus_step": 0.0},
        "c0_per_nm": {"min": 0.0, "max": 0.07, "steps": 25},
        "sampling": {},
    }
)


class ThresholdClassifier:
    """The synthetic dataset's own rule as a logistic score (the model contract: name, features,
    predict_proba on physical columns); `shift_per_nm` moves its boundary away from the truth."""

    features = FEATURES

    def __init__(self, name: str, shift_per_nm: float = 0.0):
        self.name, self.shift = name, shift_per_nm
        self.training_ranges = {"c0_per_nm": (0.0, 0.07), "tension_pN_per_nm": (0.003, 0.15), "radius_nm": (25.0, 500.0)}

    def predict_proba(self, frame: pd.DataFrame) -> np.ndarray:
        thr = omega_threshold_per_nm(frame["tension_pN_per_nm"], frame["radius_nm"], frame["pressure_pN_per_nm2"])
        return 1.0 / (1.0 + np.exp(-2000.0 * (frame["c0_per_nm"].to_numpy() - np.asarray(thr) - self.shift)))


FIVE = Scene.from_dict(
    {
        "name": "five",
        "description": "synthetic: the pressure scene's ranges, rigidity ratio and Gaussian-modulus step varied too",
        "vary": {
            **{name: r.as_dict() for name, r in SCENE.vary.items()},
            "rigidity_ratio": {"min": 0.125, "max": 1.25, "steps": 30},
            "gaussian_modulus_step": {"min": -1.0, "max": 1.0, "steps": 21},
        },
        "fixed": {"kappa_pN_nm": 320.0, "edge_steepness": 20.0},
        "c0_per_nm": {"min": 0.0, "max": 0.07, "steps": 25},
        "sampling": {},
    }
)
FIVE_HELD = {"pressure_pN_per_nm2": 1.5e-4, "rigidity_ratio": 0.6, "gaussian_modulus_step": -0.5}
"""Where the five-parameter scene's figures hold its parameters besides tension and radius."""


class FiveClassifier(ThresholdClassifier):
    """The threshold classifier on the five-parameter scene's features (it ignores the two new ones)."""

    features = [*FEATURES, "rigidity_ratio", "gaussian_modulus_step"]


def five_frame(frame: pd.DataFrame) -> pd.DataFrame:
    """The synthetic dataset with each combination's rigidity ratio and Gaussian-modulus step drawn
    from the five-parameter scene's ranges."""
    rng = np.random.default_rng(5)
    combos = frame["combo_id"].to_numpy()
    out = frame.copy()
    out["rigidity_ratio"] = rng.uniform(0.125, 1.25, combos.max() + 1)[combos]
    out["gaussian_modulus_step"] = rng.uniform(-1.0, 1.0, combos.max() + 1)[combos]
    return out


class NoisyRegressor:
    """The true profile plus noise (contract: name, features, scaler, predict_profiles)."""

    name = "regressor_noisy"
    features = FEATURES

    def __init__(self, frame: pd.DataFrame):
        train = frame[frame["converged"].astype(bool) & (frame["split"] == "train")]
        self.scaler = FeatureScaler.fit(train, FEATURES)

    def predict_profiles(self, frame: pd.DataFrame):
        rng = np.random.default_rng(1)
        r, z = (np.stack(frame[c].to_numpy()) for c in ("r_nm", "z_nm"))
        return r + rng.normal(0, 2.0, r.shape), z + rng.normal(0, 2.0, z.shape)




def assert_not_blank(png: Path) -> None:
    """Non-empty, and its pixels vary (a blank or single-colour canvas has zero variance)."""
    assert png.stat().st_size > 5_000, f"{png} is only {png.stat().st_size} bytes"
    pixels = mpimg.imread(png)
    assert pixels.ndim == 3 and min(pixels.shape[:2]) > 200, f"{png}: shape {pixels.shape}"
    assert pixels[..., :3].std() > 0.05, f"{png} looks blank (pixel std {pixels[..., :3].std():.4f})"


@pytest.fixture(scope="module")
def frame():
    return synthetic_dataset(n_combos=40, n_c0=25, seed=3)


def slice_frame(scene=SCENE, tension_steps=12) -> pd.DataFrame:
    """A synthetic slice in the solver's record layout: omega above the synthetic threshold,
    failures past threshold + 0.02 (as a continuation that stops), rows shuffled."""
    rows = []
    for i, t in enumerate(truth.slice_tensions(scene, tension_steps)):
        thr = omega_threshold_per_nm(t, AT["radius_nm"], AT["pressure_pN_per_nm2"])
        for step, c0 in enumerate(scene.c0_per_nm.grid()):
            converged = bool(c0 < thr + 0.02)
            label = ("omega" if c0 > thr else "hill") if converged else None
            rows.append({"combo_id": i, "step": step, "c0_per_nm": c0, "tension_pN_per_nm": t, **AT,
                         **scene.fixed, "converged": converged, "label": label})
    return pd.DataFrame(rows).sample(frac=1.0, random_state=0).reset_index(drop=True)


def render(fig, tmp_path: Path, name: str) -> Path:
    png, pdf = tmp_path / f"{name}.png", tmp_path / f"{name}.pdf"
    save(fig, png, pdf)
    assert pdf.stat().st_size > 1_000
    assert_not_blank(png)
    return png


def draw(fig) -> None:
    """Every artist's drawing code and the layout, without writing files: for the variants of a
    figure whose files test_data_phase_map_renders and the smoke run already check (docs/tests.md)."""
    fig.draw_without_rendering()
    plt.close(fig)


def test_data_phase_map_renders(frame, tmp_path):
    """Saved as PNG and PDF; every marker layer, in the 2-D panels and the 3-D one, is rasterized
    (the default run's PDF held some 23,000 vector squares of the 3-D panel: 2.5 MB, two thirds of
    the figure's save time)."""
    fig = plot_data_phase_map(frame, SCENE, "pressure")
    layers = [c for ax in fig.axes if ax.get_label() != "<colorbar>" for c in ax.collections if c.get_offsets().size]
    assert layers and [c.get_label() for c in layers if not c.get_rasterized()] == []
    render(fig, tmp_path, "data")


def test_data_phase_map_follows_the_label_policy(frame):
    """A grid point with a hill (branch 0) and a cheaper omega (branch 2): 'first' draws the hill,
    'lowest_energy' the omega, and both rings the point whose label the other policy changes."""
    row = frame[frame["converged"] & ~frame["omega"].astype(bool)].iloc[0]
    extra = row.copy()
    extra["branch_id"], extra["primary"], extra["omega"], extra["label"] = 2, False, True, "omega"
    extra["energy_pN_nm"] = row["energy_pN_nm"] - 1.0
    two = pd.concat([frame, extra.to_frame().T.astype(frame.dtypes.to_dict())], ignore_index=True)
    for policy, shown in (("first", "hill"), ("lowest_energy", "omega")):
        fig = plot_data_phase_map(two, SCENE, "pressure", policy=policy)
        draw(fig)
        labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()] + \
                 [t.get_text() for ax in fig.axes[1:3] for t in ax.get_legend().get_texts()]
        assert any("two shapes coexist, the other one labels it otherwise (1)" in t for t in labels), labels
        assert f"where two shapes coexist: the '{policy}' one" in fig._suptitle.get_text()
        assert "1 with two or more shapes at once" in fig._suptitle.get_text()
    with pytest.raises(ValueError, match="cheapest"):
        plot_data_phase_map(two, SCENE, "pressure", policy="cheapest")


def test_data_phase_map_marks_combinations_past_the_laplace_bound(frame):
    """A combination without any shape whose pressure exceeds 2 tension / radius is drawn as 'no
    equilibrium', not 'failed'; below the bound the same failures stay 'failed'."""
    combo = frame["combo_id"].iloc[0]
    rows = frame["combo_id"] == combo
    n = int(rows.sum())
    # the synthetic dataset's own no_equilibrium combinations (pressure > 2.7e-4 pN/nm^2, above the bound)
    others = int(((frame["outcome"] == "no_equilibrium") & ~rows).sum())
    for factor, expected in ((3.0, n + others), (0.5, others)):
        shapeless = frame.copy()
        shapeless.loc[rows, "converged"] = False
        shapeless.loc[rows, ["omega", "label"]] = [False, None]
        shapeless.loc[rows, "pressure_pN_per_nm2"] = factor * 2.0 * shapeless.loc[rows, "tension_pN_per_nm"] / \
            shapeless.loc[rows, "radius_nm"]
        fig = plot_data_phase_map(shapeless, SCENE, "pressure")
        draw(fig)
        assert f"{expected} with no equilibrium (pressure over 2 x tension / radius)" in fig._suptitle.get_text()
        labels = [t.get_text() for ax in fig.axes[:3] for t in ax.get_legend().get_texts()]
        drawn = sum(int(t.rsplit("(", 1)[1].rstrip(")")) for t in labels if t.startswith("no equilibrium"))
        assert drawn == expected, labels


def test_data_phase_map_marks_grid_points_above_the_snap_through(frame):
    """A combination whose highest shape sits at an upper fold: its failed grid points above the
    fold are drawn as 'no shape: the bud has snapped shut', not 'failed'; without the fold table
    (or with the fold below a higher shape) they stay 'failed'."""
    failed = frame[~frame["converged"].astype(bool)]
    combo = failed["combo_id"].iloc[0]
    rows = frame["combo_id"] == combo
    top = frame.loc[rows & frame["converged"].astype(bool), "c0_per_nm"].max()
    n_failed = int((rows & ~frame["converged"].astype(bool)).sum())
    for fold_c0, expected in ((top + 1e-4, n_failed), (top - 1e-4, 0)):
        folds = pd.DataFrame({"combo_id": [combo], "kind": ["upper"], "c0_per_nm": [fold_c0]})
        fig = plot_data_phase_map(frame, SCENE, "pressure", folds=folds)
        draw(fig)
        assert f"{expected} where the bud has snapped shut" in fig._suptitle.get_text()
        labels = [t.get_text() for ax in fig.axes[:3] for t in ax.get_legend().get_texts()]
        drawn = sum(int(t.rsplit("(", 1)[1].rstrip(")")) for t in labels if t.startswith("no shape: the bud has snapped"))
        assert drawn == expected, labels
    assert "0 where the bud has snapped shut" in plot_data_phase_map(frame, SCENE, "pressure")._suptitle.get_text()


def test_data_phase_map_rejects_bad_bins(frame):
    with pytest.raises(ValueError, match="radius_bins"):
        plot_data_phase_map(frame, SCENE, "pressure", radius_bins=(0.0, 0.5, 0.3, 1.0))


def test_model_phase_map_renders(frame, tmp_path):
    fig = plot_model_phase_map(ThresholdClassifier("threshold"), frame, SCENE, "pressure", held=HELD, points=30)
    render(fig, tmp_path, "model")


def test_model_phase_map_without_test_rows_still_renders(frame, tmp_path):
    fig = plot_model_phase_map(
        ThresholdClassifier("threshold"), frame[frame["split"] != "test"], SCENE, "pressure", held=HELD, points=20
    )
    render(fig, tmp_path, "model_no_test")


def test_plane_frame_holds_the_fixed_values():
    grid = plane_frame(SCENE, 100.0, {"pressure_pN_per_nm2": 2e-4}, points=7)
    assert len(grid) == 49
    assert (grid["radius_nm"] == 100.0).all() and (grid["pressure_pN_per_nm2"] == 2e-4).all()
    assert (grid["rigidity_ratio"] == 1.0).all()
    assert grid["c0_per_nm"].min() == 0.0 and grid["c0_per_nm"].max() == pytest.approx(0.07)
    with pytest.raises(ValueError, match="pressure_pN_per_nm2"):
        plane_frame(SCENE, 100.0, None, points=7)


def test_held_parameters_are_the_others_in_config_order_and_need_the_plane():
    assert held_parameters(SCENE) == ["pressure_pN_per_nm2"]
    assert held_parameters(FIVE) == ["pressure_pN_per_nm2", "rigidity_ratio", "gaussian_modulus_step"]
    spec = FIVE.as_dict()
    del spec["vary"]["radius_nm"]
    spec["fixed"]["radius_nm"] = 100.0
    with pytest.raises(ValueError, match=r"to vary \['radius_nm'\]"):
        held_parameters(Scene.from_dict(spec))


def test_five_parameter_scene_holds_every_other_parameter(frame, tmp_path):
    """Tension x radius x pressure x rigidity ratio x Gaussian-modulus step: the plane frame holds
    the three besides tension and radius at their values, the model phase map names them in its
    panels' titles, and the data phase map's panel in the groups names the three it projects over."""
    grid = plane_frame(FIVE, 100.0, FIVE_HELD, points=7)
    assert len(grid) == 49 and (grid["radius_nm"] == 100.0).all()
    for name, value in FIVE_HELD.items():
        assert (grid[name] == value).all(), name
    with pytest.raises(ValueError, match="gaussian_modulus_step"):
        plane_frame(FIVE, 100.0, {"pressure_pN_per_nm2": 1.5e-4, "rigidity_ratio": 0.6}, points=7)
    data = five_frame(frame)
    fig = plot_model_phase_map(FiveClassifier("threshold"), data, FIVE, "five", held=FIVE_HELD, points=20)
    title = fig.axes[0].get_title()
    assert "p = 0.00015 pN/nm²" in title and "δ = 0.6" in title and "Δκ_G = -0.5 κ" in title, title
    render(fig, tmp_path, "model_five")
    fig = plot_data_phase_map(data, FIVE, "five")
    assert "D) every radius in the groups: c0 r against L; projected over p, δ, Δκ_G" in fig.axes[3].get_title()
    render(fig, tmp_path, "data_five")


def test_regression_errors_render(frame, tmp_path):
    render(plot_regression_errors(NoisyRegressor(frame), frame, "pressure", flat_height_nm=0.01), tmp_path, "reg")


def test_example_shapes_render_and_mark_the_neck(frame, tmp_path):
    hill, omega = pick_examples(frame)
    assert hill["label"] == "hill" and omega["label"] == "omega"
    assert hill["combo_id"] == omega["combo_id"] and hill["step"] < omega["step"]
    omegas = frame[frame["omega"].fillna(False).astype(bool)]
    ratios = [neck_ratio(r, n) for r, n in zip(omegas["r_nm"], omegas["neck_radius_nm"])]
    assert neck_ratio(omega["r_nm"], omega["neck_radius_nm"]) <= max(NECK_RATIO, min(ratios))
    render(plot_example_shapes(frame, "pressure", list(SCENE.vary)), tmp_path, "shapes")


def test_example_omega_has_a_neck_narrower_than_its_bud():
    """Two omegas: a flat mesa (max |psi| 91 deg, 'neck' 0.97 of its widest radius: the median
    angle of the two, picked before) and a bud whose neck is 0.4 of its widest radius."""
    def omega(combo, neck, psi):
        r = np.concatenate([np.linspace(0, 300, 20), np.linspace(295, neck, 10), np.linspace(neck + 10, 1800, 20)])
        z = np.linspace(400, 0, 50)
        return {"combo_id": combo, "step": 5, "c0_per_nm": 0.03, "converged": True, "omega": True, "label": "omega",
                "max_psi_deg": psi, "neck_radius_nm": neck, "r_nm": r, "z_nm": z}
    hill = {"combo_id": 0, "step": 4, "c0_per_nm": 0.02, "converged": True, "omega": False, "label": "hill",
            "max_psi_deg": 60.0, "neck_radius_nm": np.nan, "r_nm": np.linspace(0, 1800, 50), "z_nm": np.linspace(100, 0, 50)}
    frame = pd.DataFrame([hill, omega(0, 291.0, 91.0), omega(1, 120.0, 150.0), omega(2, 292.0, 91.5)])
    assert neck_ratio(frame["r_nm"][1], 291.0) == pytest.approx(0.97)
    _, picked = pick_examples(frame)
    assert picked["neck_radius_nm"] == 120.0


def test_neck_index_finds_the_narrowest_point_past_the_widest():
    t = np.linspace(0, 0.85 * np.pi, 30)
    r = np.concatenate([np.sin(t) * 10, np.linspace(np.sin(t[-1]) * 10, 60, 20)])
    i = neck_index(r, neck_radius_nm=float(np.sin(t[-1]) * 10))
    assert i in (29, 30) and r[i] < 5


def test_example_shapes_without_omega_say_so(frame, tmp_path):
    hills = frame[~frame["omega"].fillna(False).astype(bool)]
    assert pick_examples(hills)[1] is None
    render(plot_example_shapes(hills, "pressure", list(SCENE.vary)), tmp_path, "shapes_no_omega")


def test_truth_slice_agreement_and_band():
    sl = slice_frame()
    perfect = truth.agreement(sl, ThresholdClassifier("exact").predict_proba(sl), 0.5, 2)
    shifted = truth.agreement(sl, ThresholdClassifier("shifted", 0.006).predict_proba(sl), 0.5, 2)
    _, _, converged, omega = truth.label_grid(sl)
    assert perfect["n_points"] == 12 * 25 and perfect["n_converged"] == converged.sum() < 12 * 25
    assert perfect["overall"] == 1.0 and perfect["band"] == 1.0
    assert perfect["n_band"] > 0
    # a boundary shifted by about two c0 steps errs only near the boundary: the band sees it more
    assert shifted["overall"] < 1.0 and shifted["band"] < shifted["overall"]
    always_hill = truth.agreement(sl, np.zeros(len(sl)), 0.5, 2)
    assert always_hill["overall"] == pytest.approx(1 - omega.sum() / converged.sum())


def test_boundary_band_by_hand():
    converged = np.ones((1, 8), dtype=bool)
    converged[0, 7] = False
    omega = np.array([[0, 0, 0, 0, 1, 1, 1, 0]], dtype=bool)
    band = truth.boundary_band(converged, omega, steps=1)
    assert band.tolist() == [[False, False, False, True, True, False, False, False]]
    band2 = truth.boundary_band(converged, omega, steps=2)
    assert np.flatnonzero(band2[0]).tolist() == [2, 3, 4, 5]
    # along c0 only: a neighbouring tension's omega does not put a hill in the band
    two = np.array([[0, 0, 0, 1], [0, 0, 0, 0]], dtype=bool)
    band3 = truth.boundary_band(np.ones((2, 4), dtype=bool), two, steps=1)
    assert band3.tolist() == [[False, False, True, True], [False, False, False, False]]


def test_truth_slice_plot_renders(tmp_path):
    sl = slice_frame()
    classifiers = [ThresholdClassifier("xgb"), ThresholdClassifier("nn_classifier", 0.004)]
    proba = {c.name: c.predict_proba(sl) for c in classifiers}
    agree = {name: truth.agreement(sl, p, 0.5, 2) for name, p in proba.items()}
    render(plot_truth_slice(sl, proba, agree, AT, "pressure", 0.5, 2, "balanced"), tmp_path, "truth")


@pytest.mark.parametrize(
    "fixed, match",
    [
        ({"radius_nm": 96.25}, "must fix exactly"),
        ({"radius_nm": 96.25, "pressure_pN_per_nm2": 1.0}, "pressure_pN_per_nm2 = 1.0 lies outside"),
        ({"radius_nm": 5.0, "pressure_pN_per_nm2": 1e-4}, "radius_nm = 5.0 lies outside"),
    ],
)
def test_bad_slice_settings_are_named(fixed, match):
    with pytest.raises(ValueError, match=match):
        truth.check_slice(SCENE, fixed)


def test_speed_accuracy_renders_and_checks_its_table(tmp_path):
    table = BENCHMARK.copy()
    path = tmp_path / "solver.csv"
    table.to_csv(path, index=False)
    render(plot_speed_accuracy(read_benchmark(path), "balanced"), tmp_path, "speed")
    with pytest.raises(ValueError, match="default preset 'paper'"):
        plot_speed_accuracy(table, "paper")
    table.drop(columns=["max_error_nm"]).to_csv(path, index=False)
    with pytest.raises(ValueError, match="max_error_nm"):
        read_benchmark(path)


def test_tiers_renders_the_committed_table_and_checks_its_columns(tmp_path):
    """The committed tier table (resources/tier_benchmark.csv, benchmarks/tiers.py's output) draws
    one panel per accuracy column, a line per scene, each tier named; a table without a column the
    figure reads is refused with that column's name."""
    from budmap.plots.tiers import PANELS, plot_tiers, read_tiers

    path = Path(__file__).resolve().parents[1] / "resources" / "tier_benchmark.csv"
    table = read_tiers(path)
    assert {"draft", "default", "accurate"} <= set(table["tier"])
    fig = plot_tiers(table)
    assert len(fig.axes) == len(PANELS)
    names = {t.get_text() for t in fig.axes[0].texts}
    assert {"draft", "default", "accurate"} <= names
    render(fig, tmp_path, "tiers")
    table.drop(columns=["agreement_band"]).to_csv(tmp_path / "t.csv", index=False)
    with pytest.raises(ValueError, match="agreement_band"):
        read_tiers(tmp_path / "t.csv")


# --- the smoke run: every figure and the report ------------------------------------------------

SMOKE_FIGURES = [
    f"results/{scene}/figures/{name}.png"
    for scene in ("pressure", "rigidity")
    for name in (
        "data_phase_map_first",
        "data_phase_map_lowest_energy",
        "example_shapes",
        "truth_slice",
        "onset_map",
        "model_phase_map_xgb",
        "model_phase_map_nn_classifier",
        "regression_errors_paper",  # config/smoke.yaml: training.compare_with_paper true
        "regression_errors_scaled",
        "collapse",
        "phase_diagram",
    )
] + ["results/figures/speed_accuracy.png", "results/figures/tiers.png"]


@pytest.fixture(scope="module")
def smoke_report(smoke_run):
    """The shared smoke run (tests/conftest.py), with its report."""
    return smoke_run


@pytest.mark.workflow
@pytest.mark.parametrize("figure", SMOKE_FIGURES)
def test_smoke_renders_each_figure(smoke_report, figure):
    png = smoke_report / figure
    assert_not_blank(png)
    assert png.with_suffix(".pdf").stat().st_size > 1_000


@pytest.mark.workflow
def test_smoke_report_names_each_figure(smoke_report):
    html = (smoke_report / "results" / "report.html").read_text(errors="replace")
    assert len(html) > 50_000
    for figure in SMOKE_FIGURES:
        assert Path(figure).name in html, f"report does not name {figure}"


@pytest.mark.workflow
@pytest.mark.parametrize("scene", ["pressure", "rigidity"])
def test_smoke_writes_the_agreement(smoke_report, scene):
    out = json.loads((smoke_report / f"results/{scene}/metrics/truth_slice_agreement.json").read_text())
    assert set(out["classifiers"]) == {"xgb", "nn_classifier"}
    for scores in out["classifiers"].values():
        assert scores["n_points"] == 4 * 10  # config/smoke.yaml: 4 tensions x 10 c0 steps
        assert scores["overall"] is None or 0.0 <= scores["overall"] <= 1.0


@pytest.mark.workflow
def test_bad_figure_settings_stop_the_workflow_before_any_job(tmp_path):
    import yaml

    from workflow_helpers import copy_repo, snakemake

    repo = copy_repo(tmp_path / "repo")
    cfg = yaml.safe_load((repo / "config" / "smoke.yaml").read_text())
    cfg["figures"]["at"]["pressure"]["radius_nm"] = 900.0
    del cfg["figures"]["at"]["rigidity"]
    (repo / "config" / "bad.yaml").write_text(yaml.safe_dump(cfg))
    done = snakemake(repo, "-n", "--configfile", "config/bad.yaml", "--replace-workflow-config")
    output = done.stdout + done.stderr
    assert done.returncode != 0
    assert "radius_nm = 900.0 lies outside" in output
    # a scene without figures.at gets budmap.truth.default_slice, inside its ranges: no error
    assert "figures.at.rigidity" not in output
    assert not (repo / "results").exists()


FIVE_SCENE_CONFIG = {
    "description": "Tension x radius x pressure x rigidity ratio x Gaussian-modulus step.",
    "vary": {
        "tension_pN_per_nm": {"min": 0.003, "max": 0.15, "steps": 30},
        "radius_nm": {"min": 25.0, "max": 500.0, "steps": 41},
        "pressure_pN_per_nm2": {"min": 0.0, "max": 3.0e-4, "steps": 30},
        "rigidity_ratio": {"min": 0.125, "max": 1.25, "steps": 30},
        "gaussian_modulus_step": {"min": -1.0, "max": 1.0, "steps": 21},
    },
    "c0_per_nm": {"min": 0.0, "max": 0.07, "steps": 100},
    "sampling": {"n_combos": 20, "seed": 1},
}


@pytest.mark.workflow
def test_figure_settings_accept_any_number_of_parameters_but_need_radius(tmp_path):
    """A scene varying five parameters passes the figure settings (its figures.at default holds
    the three besides tension and radius) and plans its figures; one that fixes radius stops the
    workflow with a message naming radius_nm."""
    import yaml

    from workflow_helpers import copy_repo, snakemake

    repo = copy_repo(tmp_path / "repo")
    (repo / "five.yaml").write_text(yaml.safe_dump({"scenes": {"five": FIVE_SCENE_CONFIG}}))
    done = snakemake(repo, "-n", "--configfile", "five.yaml", "--replace-workflow-config")
    assert done.returncode == 0, done.stdout + done.stderr
    for rule in ("truth_slice", "plot_scene"):
        assert f"rule {rule}:" in done.stdout, rule
    vary = {name: r for name, r in FIVE_SCENE_CONFIG["vary"].items() if name != "radius_nm"}
    flat = {**FIVE_SCENE_CONFIG, "vary": vary, "fixed": {"radius_nm": 100.0}}
    (repo / "flat.yaml").write_text(yaml.safe_dump({"scenes": {"flat": flat}}))
    done = snakemake(repo, "-n", "--configfile", "flat.yaml", "--replace-workflow-config")
    assert done.returncode != 0
    assert "scenes.flat: figures need scene 'flat' to vary ['radius_nm']" in done.stdout + done.stderr
    assert not (repo / "results").exists()


def test_onset_map_reads_the_classifiers_threshold_and_renders(frame, tmp_path):
    """The threshold classifier's P(omega) is a steep logistic in c0 - threshold(t, r, p): its
    onset is the synthetic threshold itself, read on the scene's c0 grid (step 0.07 / 24 = 0.0029)
    by linear interpolation between the grid points that bracket it; the logistic changes within
    one step, so the read-out is within half a step of it. With the boundary moved by 0.005 the
    onsets at the combinations move by 0.005, to the same half step."""
    from budmap.plots.onset_map import classifier_onsets_at, onset_grid, plot_onset_map
    from budmap.scan import solver_onsets

    grid = onset_grid(ThresholdClassifier("exact"), SCENE, HELD, points=12)
    rr, tt = np.meshgrid(grid["radius"], grid["tension"], indexing="ij")
    truth_c0 = omega_threshold_per_nm(tt, rr, AT["pressure_pN_per_nm2"])
    inside = truth_c0 < 0.07 - 0.003
    step = 0.07 / 24
    assert np.nanmax(np.abs(grid["omega"][inside] - truth_c0[inside])) < 0.5 * step
    assert np.isnan(grid["omega"][truth_c0 > 0.07]).all()
    assert grid["no_shape"] is None  # binary: it cannot say
    params = ["tension_pN_per_nm", "radius_nm", "pressure_pN_per_nm2"]
    combos = solver_onsets(frame, params)
    has = combos["onset_per_nm"].notna()
    shifted = classifier_onsets_at(ThresholdClassifier("shifted", 0.005), SCENE, combos.loc[has, params])
    exact = classifier_onsets_at(ThresholdClassifier("exact"), SCENE, combos.loc[has, params])
    np.testing.assert_allclose((shifted - exact)[np.isfinite(shifted)], 0.005, atol=0.5 * step)
    render(plot_onset_map(ThresholdClassifier("exact"), frame, SCENE, "pressure", HELD, points=12),
           tmp_path, "onset_map")


def test_onset_map_of_a_five_parameter_scene_renders(frame, tmp_path):
    """The onset map holds pressure, rigidity ratio and Gaussian-modulus step at their values (its
    title says which); the solver's points are the combinations at their own five parameters."""
    from budmap.plots.onset_map import onset_grid, plot_onset_map

    grid = onset_grid(FiveClassifier("exact"), FIVE, FIVE_HELD, points=12)
    rr, tt = np.meshgrid(grid["radius"], grid["tension"], indexing="ij")
    truth_c0 = omega_threshold_per_nm(tt, rr, FIVE_HELD["pressure_pN_per_nm2"])
    inside = truth_c0 < 0.07 - 0.003
    assert np.nanmax(np.abs(grid["omega"][inside] - truth_c0[inside])) < 0.5 * 0.07 / 24
    fig = plot_onset_map(FiveClassifier("exact"), five_frame(frame), FIVE, "five", FIVE_HELD, points=12)
    assert "p = 0.00015 pN/nm², δ = 0.6, Δκ_G = -0.5 κ" in fig.axes[0].get_title()
    render(fig, tmp_path, "onset_five")


def test_example_shapes_come_from_the_primary_shapes():
    """A primary hill and omega, and on another branch a hill that bends more (an unstable shape
    between folds, such as the rigidity run's hill with a spike at its pole): the primary ones are
    drawn."""
    def row(step, branch, primary, label, psi):
        r = np.linspace(0, 1800, 50)
        return {"combo_id": 0, "step": step, "branch_id": branch, "primary": primary, "c0_per_nm": 0.01 * step,
                "converged": True, "omega": label == "omega", "label": label, "max_psi_deg": psi,
                "neck_radius_nm": 120.0 if label == "omega" else np.nan,
                "r_nm": np.concatenate([np.linspace(0, 300, 20), np.linspace(295, 120, 10), np.linspace(130, 1800, 20)])
                if label == "omega" else r, "z_nm": np.linspace(400, 0, 50)}
    frame = pd.DataFrame([row(1, 0, True, "hill", 40.0), row(2, 0, True, "omega", 120.0), row(1, 3, False, "hill", 75.0)])
    hill, omega = pick_examples(frame)
    assert bool(hill["primary"]) and hill["max_psi_deg"] == 40.0 and bool(omega["primary"])


# --- the boundary models' figures (docs/boundary.md) ------------------------------------------------


@pytest.fixture(scope="module")
def boundary_fit():
    """Boundary models fitted on synthetic events (onset c0 r = sqrt(1/2 + 4 L)(1 - P / 2L), end
    1.4 x onset + 0.3; L 0.05-100, P / 2L 0-0.6: tests/synthetic_dataset.py), and the events."""
    from synthetic_dataset import synthetic_events

    from budmap.boundary_fit import fit_boundaries

    events = synthetic_events(120, seed=9)
    models, _, _, _ = fit_boundaries(events, list(SCENE.vary), SCENE.fixed)
    return models, events


def test_phase_diagram_draws_the_fitted_lines_and_the_events_at_the_same_groups(boundary_fit, tmp_path):
    """At r = 50 nm and 1,000 nm with p = 2e-5 pN/nm^2 (P / 2L = p r^3 / (2 kappa L)): the onset line
    is the synthetic surface's c0 = c0 r / r within 2% wherever drawn; at 1,000 nm only tensions
    with P / 2L <= 0.6 (L >= 52) are inside the fitted groups; events at the same groups are drawn."""
    from synthetic_dataset import synthetic_onset_c0r

    from budmap.plots.phase_diagram import diagram_lines, plot_phase_diagram

    models, events = boundary_fit
    base = {**SCENE.fixed, "pressure_pN_per_nm2": 2e-5}
    for radius in (50.0, 1000.0):
        lines = diagram_lines(models, base, radius, 200)
        inside = lines["inside"] & np.isfinite(lines["onset"][0])
        assert inside.sum() > 10
        L = lines["tension"] * radius**2 / 320.0
        f = 2e-5 * radius / (2 * lines["tension"])
        expected = synthetic_onset_c0r(L, f) / radius
        np.testing.assert_allclose(lines["onset"][0][inside], expected[inside], rtol=0.02)
        assert (lines["onset"][1][inside] <= lines["onset"][0][inside]).all()
        if radius == 1000.0:
            assert (f[lines["inside"]] <= 0.6 * 1.05).all()
    fig = plot_phase_diagram(models, events, SCENE, "pressure", {"pressure_pN_per_nm2": 2e-5}, [50.0, 1000.0], 80)
    labels = [t for ax in fig.axes for t in ax.get_legend_handles_labels()[1]]
    assert any(t.startswith("solver's onset") for t in labels)
    render(fig, tmp_path, "phase_diagram")


def test_onset_map_and_collapse_draw_the_fitted_surfaces_with_the_events(boundary_fit, frame, tmp_path):
    """The onset map's surface at p = 1.5e-4 pN/nm^2 is the synthetic onset over tension x radius
    (within 2% where drawn); the collapse draws the events and five fitted lines per panel."""
    from synthetic_dataset import synthetic_onset_c0r

    from budmap.plots.collapse import plot_collapse
    from budmap.plots.onset_map import boundary_grid, plot_onset_map

    models, events = boundary_fit
    grid = boundary_grid(models, SCENE, HELD, 12)
    rr, tt = np.meshgrid(grid["radius"], grid["tension"], indexing="ij")
    L, f = tt * rr**2 / 320.0, HELD["pressure_pN_per_nm2"] * rr / (2 * tt)
    drawn = np.isfinite(grid["onset"])
    assert drawn.sum() > 20
    np.testing.assert_allclose(grid["onset"][drawn], (synthetic_onset_c0r(L, f) / rr)[drawn], rtol=0.02)
    render(plot_onset_map(ThresholdClassifier("exact"), frame, SCENE, "pressure", HELD, 12, models, events),
           tmp_path, "onset_map_boundary")
    fig = plot_collapse(frame, SCENE, "pressure", models, events)
    assert sum(len(ax.get_lines()) for ax in fig.axes) >= 2 * 5
    render(fig, tmp_path, "collapse_boundary")


def test_a_small_scene_draws_no_map_from_an_unscored_classifier(tmp_path):
    """A 12-combination scene (train / validation / test 0.8 / 0.1 / 0.1: one test combination, all
    hills) cannot score a classifier: its test split has one class (its metrics hold no average
    precision, as metrics_problem reads them). The one rule
    (budmap.scan.best_classifier) names none, and the onset map draws no filled map, only the
    solver's own onsets, saying why on each panel. With a scored, skilled classifier the rule names
    it, whichever the file lists first; a scored one without skill is passed over."""
    from budmap.plots.onset_map import plot_onset_map
    from budmap.scan import best_classifier

    small = synthetic_dataset(n_combos=12, n_c0=25, seed=5)
    unscored = {"test": {"hill": {"precision": 1.0}}, "reference": {"no_skill": {"test": {}}}}
    best, why = best_classifier({"xgb": unscored, "nn_classifier": unscored})
    assert best is None and "xgb: unchecked its test split cannot score it" in why
    fig = plot_onset_map(None, small, SCENE, "twelve", HELD, points=12, why_none=why)
    assert all(not ax.collections or all(type(c).__name__ != "QuadContourSet" for c in ax.collections)
               for ax in fig.axes)
    texts = [t.get_text() for ax in fig.axes for t in ax.texts]
    assert sum("no map: no classifier could be trusted here" in t for t in texts) == 2
    assert "the solver's own answers only" in fig._suptitle.get_text()
    render(fig, tmp_path, "onset_unscored")
    skilled = {"test": {"average_precision": 0.9}, "reference": {"no_skill": {"test": {"average_precision": 0.3}}}}
    no_skill = {"test": {"average_precision": 0.95}, "reference": {"no_skill": {"test": {"average_precision": 0.9}}}}
    assert best_classifier({"xgb": no_skill, "nn_classifier": skilled}) == ("nn_classifier", "")
    assert best_classifier({"xgb": skilled, "nn_classifier": skilled})[0] == "xgb"  # ties: the first listed
