"""The boundary models (budmap.boundary, budmap.boundary_fit): their numpy evaluation against
scikit-learn's, a held-out event reproduced within its stated uncertainty, the kinds and pieces,
what is left out of a fit, and the classifiers' onsets read finely (budmap.scan)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parents[1]
for path in (ROOT / "workflow" / "scripts", ROOT / "tests"):
    if str(path) not in sys.path:
        sys.path.insert(0, str(path))

from synthetic_dataset import synthetic_events, synthetic_onset_c0r  # noqa: E402

from budmap import groups, scan  # noqa: E402
from budmap.boundary import (  # noqa: E402
    BoundaryModel,
    KindModel,
    boundary_inputs,
    load_boundaries,
    onset_scale,
    polynomial_exponents,
    polynomial_features,
)
from budmap.boundary_fit import (  # noqa: E402
    FitSettings,
    boundary_table,
    fit_boundaries,
    fit_kind_model,
    fit_surface,
    rows_of,
)

VARY = ["tension_pN_per_nm", "radius_nm", "pressure_pN_per_nm2"]
FIXED = {"rigidity_ratio": 1.0, "kappa_pN_nm": 320.0, "edge_steepness": 20.0, "gaussian_modulus_step": 0.0}


def test_inputs_are_the_groups_a_scene_varies_without_c0():
    """Pressure scene: log10 L and P / 2L; rigidity scene: log10 L and the rigidity ratio; a scene
    varying the Gaussian-modulus step too gets it as a third input."""
    assert boundary_inputs(VARY, FIXED) == ("log10_tension_group", "laplace_fraction")
    rigidity = ["tension_pN_per_nm", "radius_nm", "rigidity_ratio"]
    assert boundary_inputs(rigidity, {"pressure_pN_per_nm2": 0.0}) == ("log10_tension_group", "rigidity_ratio")
    assert boundary_inputs([*rigidity, "gaussian_modulus_step"], {})[-1] == "gaussian_modulus_step"


def test_onset_scale_by_hand():
    """sqrt(1/2 + 4 L): 1.5 at L = 0.4375 (sqrt(2.25)); 2 sqrt(L) (1 + 1/(16 L)) to first order at large L."""
    assert onset_scale(0.4375) == pytest.approx(1.5)
    assert onset_scale(100.0) == pytest.approx(20.0 * (1 + 1 / 1600), rel=1e-6)


def test_numpy_gaussian_process_is_scikit_learns():
    """The surface predicts with numpy what scikit-learn's GaussianProcessRegressor predicts with
    the same fitted kernel and noise: mean and standard deviation (white noise included), to
    rounding, at points inside and outside the events."""
    from sklearn.gaussian_process import GaussianProcessRegressor

    table = boundary_table(synthetic_events(60, seed=1), boundary_inputs(VARY, FIXED), FIXED)
    x = table[["log10_tension_group", "laplace_fraction"]].to_numpy()
    y, tol, L = table["onset_c0_r"].to_numpy(), table["onset_tolerance_c0_r"].to_numpy(), table["tension_group"].to_numpy()
    surface, kernel = fit_surface(x, y, tol, L, "scaled", 0, FitSettings())
    target = y / onset_scale(L)
    noise = ((np.abs((y + tol) / onset_scale(L) - target)) ** 2 / 3) / np.std(target) ** 2 + 1e-10
    gp = GaussianProcessRegressor(kernel, alpha=noise, normalize_y=True, optimizer=None).fit(x, target)
    probe = np.array([[0.3, 0.2], [1.5, 0.55], [-1.0, 0.05], [2.5, 0.9]])
    mean, sd = gp.predict(probe, return_std=True)
    got, got_sd = surface.predict(probe)
    scale = onset_scale(10.0 ** probe[:, 0])
    np.testing.assert_allclose(got, mean * scale, rtol=1e-8)
    np.testing.assert_allclose(got_sd, sd * scale, rtol=1e-6)


def test_numpy_kind_model_is_scikit_learns():
    """Three kinds in the plane: softmax of the stored polynomial logits = LogisticRegression's
    predict_proba on the same standardised monomials; two kinds: the sigmoid as a softmax."""
    from sklearn.linear_model import LogisticRegression

    rng = np.random.default_rng(3)
    x = rng.uniform(-1, 1, (200, 2))
    kinds = np.where(x[:, 0] + x[:, 1] ** 2 > 0.5, "at_start", np.where(x[:, 0] < -0.4, "none", "smooth"))
    settings = FitSettings(degree=2, regularisation=5.0)
    for labels in (kinds, np.where(kinds == "none", "none", "smooth")):
        model = fit_kind_model(x, labels, ("smooth", "snap_through", "at_start", "none"), settings)
        z = polynomial_features(x, model.mean, model.scale, model.exponents)
        sk = LogisticRegression(C=5.0, max_iter=5000).fit(z, labels)
        expected = sk.predict_proba(z)[:, [list(sk.classes_).index(k) for k in model.kinds]]
        np.testing.assert_allclose(model.probabilities(x), expected, atol=1e-6)
    assert polynomial_exponents(2, 2).tolist() == [[1, 0], [0, 1], [2, 0], [1, 1], [0, 2]]


def test_a_held_out_event_is_reproduced_within_its_stated_uncertainty():
    """Fitted on 115 of 120 synthetic combinations (onset sqrt(1/2 + 4 L)(1 - P / 2L), 0.2% noise),
    the onset and the end at each of the 5 held out lie within the stated 95% interval of the
    event, and the interval is a few tenths of a percent, not a blanket."""
    events = synthetic_events(120, seed=4)
    held = [3, 17, 42, 77, 101]
    models, metrics, _, _ = fit_boundaries(events[~events["combo_id"].isin(held)], VARY, FIXED)
    truth = events[events["combo_id"].isin(held)]
    for what in ("onset", "end"):
        rows = truth[truth["kind"] == what].sort_values("combo_id")
        answers = models.answer(rows)[what]
        for answer, (_, event) in zip(answers, rows.iterrows()):
            assert answer.kind == ("smooth" if what == "onset" else "neck_contact")  # no fold among the events
            assert abs(answer.c0_r - event["c0_r"]) <= answer.uncertainty_c0_r, (what, event["combo_id"])
            assert answer.uncertainty_c0_r < 0.03 * event["c0_r"]
            assert answer.c0_per_nm == pytest.approx(answer.c0_r / event["radius_nm"])
    cv = metrics["boundaries"]["onset"]
    assert cv["served"]["median_percent"] < 0.5 and cv["kind_accuracy"] == 1.0
    assert 0.9 <= cv["coverage_stated"] <= 1.0
    assert metrics["not_fitted"] == {"close": "0 events with a value, at least 10 needed"}


def test_saved_models_answer_as_the_fitted_ones(tmp_path):
    """Sidecar + arrays, loaded with numpy alone, give the same answers at a radius outside the
    events' (r = 1,000 nm: the groups decide)."""
    models, _, arrays, _ = fit_boundaries(synthetic_events(80, seed=5), VARY, FIXED)
    models.save(tmp_path / "boundary.meta.json", arrays)
    loaded = load_boundaries(tmp_path / "boundary.meta.json")
    point = pd.DataFrame([{"radius_nm": 1000.0, "tension_pN_per_nm": 10 * 320 / 1000**2,
                           "pressure_pN_per_nm2": 0.2 * 2 * 10 * 320 / 1000**3, **FIXED}])
    for what in ("onset", "end"):
        a, b = models.answer(point)[what][0], loaded.answer(point)[what][0]
        assert (a.kind, a.c0_r, a.uncertainty_c0_r) == (b.kind, pytest.approx(b.c0_r), pytest.approx(b.uncertainty_c0_r))
    # L = 10, P / 2L = 0.2: sqrt(40.5) x 0.8 = 5.091 in c0 r
    assert loaded.answer(point)["onset"][0].c0_r == pytest.approx(synthetic_onset_c0r(10.0, 0.2), rel=0.01)
    assert loaded.outside(loaded.values(point)) == []
    far = point.assign(tension_pN_per_nm=1000 * 320 / 1000**2)  # L = 1000, past the events' 100
    assert loaded.outside(loaded.values(far)) == ["log10_tension_group"]


def test_what_a_fit_leaves_out_and_where_kinds_sit_at_zero():
    """No omega where the open shapes reach the range's top: unknown (an omega may lie above),
    left out of the onset's rows; an end censored at the range's top or unresolved is left out of
    the end's; an omega at c0 = 0 is an onset at c0 r = 0; past the Laplace bound, an end at 0."""
    events = synthetic_events(4, seed=6)
    b = events.copy()
    b.loc[(b["combo_id"] == 0) & (b["kind"] == "onset"), "how"] = "at_start"
    b = b[~((b["combo_id"] == 1) & (b["kind"] == "onset"))]  # no omega ...
    b.loc[(b["combo_id"] == 1) & (b["kind"] == "end"), "how"] = "range"  # ... up to the range's top
    b.loc[(b["combo_id"] == 2) & (b["kind"] == "end"), "how"] = "unresolved"
    b.loc[(b["combo_id"] == 3) & (b["kind"] == "end"), "how"] = "no_equilibrium"
    table = boundary_table(b, boundary_inputs(VARY, FIXED), FIXED)
    onset = rows_of(table, "onset").set_index("combo_id")
    assert 1 not in onset.index and onset.loc[0, "kind"] == "at_start" and onset.loc[0, "c0_r"] == 0.0
    end = rows_of(table, "end").set_index("combo_id")
    assert sorted(end.index) == [0, 3] and end.loc[3, "c0_r"] == 0.0


def test_a_seam_between_kinds_is_found_from_the_events_how():
    """Two kinds of onset: smooth below P / 2L = 0.3, and past it a second kind ("snap_through")
    whose onset follows another law (0.6 x the first, a jump at the seam). With pieces, the kind
    model finds the seam from the events' how and each piece its own law: the held-out errors stay
    small; one pooled surface smears the jump."""
    events = synthetic_events(160, seed=7)
    combos = events.groupby("combo_id").first()
    f = groups.laplace_fraction(combos["pressure_pN_per_nm2"], combos["tension_pN_per_nm"], combos["radius_nm"])
    past = set(combos.index[f.to_numpy() > 0.3])
    jump = events["combo_id"].isin(past) & (events["kind"] == "onset")
    events.loc[jump, "how"] = "snap_through"
    events.loc[jump, "c0_r"] *= 0.6
    events.loc[jump, "c0_per_nm"] *= 0.6
    _, pieces, _, _ = fit_boundaries(events, VARY, FIXED, FitSettings(pieces=True))
    _, pooled, _, _ = fit_boundaries(events, VARY, FIXED, FitSettings(pieces=False))
    a, b = pieces["boundaries"]["onset"], pooled["boundaries"]["onset"]
    assert a["kind_accuracy"] >= 0.95
    assert a["served"]["median_percent"] < 1.0 and a["surface"]["median_percent"] < b["surface"]["median_percent"]


def test_seam_answer_spans_both_pieces():
    """Where the kind model is unsure (P < SURE), the answer names the runner-up and its interval
    spans both pieces' values."""
    from budmap.boundary import Surface

    def flat(value):  # a surface that answers `value` with deviation 0.01 everywhere (scaled at L = 1: x sqrt(4.5))
        return Surface("log", np.ones(1), 1.0, np.zeros((1, 1)), np.zeros(1), np.ones((1, 1)), float(np.log(value)),
                       1.0, None, calibration=1.0, white=0.0)

    kinds = KindModel(("smooth", "snap_through"), np.zeros(1), np.ones(1), np.array([[1]]),
                      np.array([[0.0], [1.0]]), np.array([0.0, 0.0]))
    model = BoundaryModel("onset", kinds, {"smooth": flat(2.0), "snap_through": flat(3.0)}, {})
    answer = model.answer(np.array([[0.1]]), 100.0)[0]  # P(snap_through) = sigmoid(0.1) = 0.525
    assert answer.kind == "snap_through" and answer.runner_up == "smooth"
    assert answer.c0_r == pytest.approx(3.0) and answer.uncertainty_c0_r >= 1.0
    assert "near a seam" in answer.describe()


# --- the classifiers' onsets, read finely ---------------------------------------------------------

def _window_classifier(start: float, stop: float, width: float = 2e-5):
    """P(omega) rising over `width` at c0 = start and falling at stop: an omega window [start, stop]
    (1/nm) as a smooth classifier would hold it."""
    def evaluate(c0):
        c0 = np.asarray(c0, dtype=float)
        with np.errstate(over="ignore"):
            p = 1.0 / (1.0 + np.exp(-(c0 - start) / width)) / (1.0 + np.exp((c0 - stop) / width))
        return pd.DataFrame({"hill": 1.0 - p, "omega": p})
    return evaluate


def test_an_onset_is_read_to_the_fine_step_whatever_the_grid():
    """A window from 0.002977 to 0.00325 1/nm at r = 900 nm (the issue's case: c0 r 2.679 to
    2.925) on the README grid 0:0.07:100 (step 0.000707: c0 r 0.64, wider than the window): the
    grid alone shows no omega; refined, the onset is read within FINE_C0R (1e-3 in c0 r) of 0.002977."""
    evaluate = _window_classifier(0.002977, 0.00325)
    grid = np.linspace(0, 0.07, 100)
    assert scan.classifier_onset(grid, evaluate(grid)).c0_per_nm is None
    c0, proba = scan.refined_probabilities(evaluate, grid, 900.0)
    onset = scan.classifier_onset(c0, proba)
    assert onset.c0_per_nm == pytest.approx(0.002977, abs=scan.FINE_C0R / 900.0)
    assert len(c0) < 1400  # the base grid (c0 r step 0.05 up to 63) and the brackets, not everywhere finely


def test_refinement_finds_a_peak_between_grid_points():
    """A window from 0.0050 to 0.0056 1/nm seen by the grid 0, 0.0025, 0.0049, 0.0060, 0.0080 only as
    P(omega) peaking at 0.27 at 0.0049 (< 0.5: not omega there; no base grid, to test the peak
    rule alone): the steps beside the peak are refined and the onset appears at 0.0050."""
    evaluate = _window_classifier(0.0050, 0.0056, width=1e-4)
    grid = np.array([0.0, 0.0025, 0.0049, 0.0060, 0.0080])
    p = evaluate(grid)["omega"].to_numpy()
    assert p.max() < 0.5 and p[2] >= scan.RISING and p.argmax() == 2
    c0, proba = scan.refined_probabilities(evaluate, grid, 500.0, base_c0r=0.0)
    assert scan.classifier_onset(c0, proba).c0_per_nm == pytest.approx(0.0050, abs=2 * scan.FINE_C0R / 500.0)


def test_default_grid_is_uniform_in_c0_r():
    """100 points from c0 r = 0 to 20 at r = 1000 nm: c0 from 0 to 0.02 in steps of 0.02 / 99."""
    grid = scan.c0r_grid(1000.0, 20.0)
    assert len(grid) == 100 and grid[-1] == pytest.approx(0.02)
    np.testing.assert_allclose(np.diff(grid * 1000.0), 20.0 / 99)
    with pytest.raises(ValueError, match="finite and > 0"):
        scan.c0r_grid(1000.0, 0.0)


def test_the_patch_edge_shifts_the_answer_at_small_radii():
    """An edge table whose onset slope is 0.7 everywhere (the measured order: docs/boundary.md):
    at r = 15 nm and L = 10, u = R0^2 / (2 g r) / sqrt(kappa / tension) = 400 / 600 x sqrt(10) / 15
    = 0.1405 (budmap.groups.edge_over_bending_length), so the onset is 1 + 0.7 x 0.1405 = 1.098
    times the one at r = 1,000 nm (u = 3.2e-5), at the same groups; without the table, the same at
    both radii. (The synthetic events have no edge shift of their own, so the surface with the table,
    which takes one out of them, sits a little lower: within 1%.)"""
    from budmap.boundary_fit import fit_edge_shifts

    rng = np.random.default_rng(10)
    n = 40
    table = pd.DataFrame({"L": 10 ** rng.uniform(0, 2, n), "P/2L": rng.uniform(0, 0.6, n), "delta": np.ones(n),
                          "radius_nm": 20.0, "u": rng.uniform(0.02, 0.4, n)})
    table["onset_slope"] = 0.7
    shifts = fit_edge_shifts(table, FitSettings())
    assert set(shifts) == {"onset"}
    assert groups.edge_over_bending_length(20.0, 15.0, 10 * 320 / 15**2) == pytest.approx(0.1405, abs=1e-4)
    events = synthetic_events(80, seed=11)
    with_edge, _, arrays, _ = fit_boundaries(events, VARY, FIXED, edge_table=table)
    plain, _, _, _ = fit_boundaries(events, VARY, FIXED)
    points = pd.DataFrame([{"radius_nm": r, "tension_pN_per_nm": 10 * 320 / r**2, "pressure_pN_per_nm2": 0.0, **FIXED}
                           for r in (15.0, 1000.0)])
    small, large = (a.c0_r for a in with_edge.answer(points)["onset"])
    assert small / large == pytest.approx(1 + 0.7 * 0.1405, rel=2e-3)
    at_15, at_1000 = (a.c0_r for a in plain.answer(points)["onset"])
    assert at_15 == pytest.approx(at_1000, rel=1e-12) and large == pytest.approx(at_1000, rel=0.01)
    assert "onset.edge_shift.x" in arrays


def test_past_the_laplace_bound_no_shape_whatever_the_kind_model():
    """r = 200 nm, 0.01 pN/nm, 3e-4 pN/nm^2: P / 2L = 3 (L = 1.25, P = 7.5 against the measured
    P_max = 2.37): the boundary models answer no omega and no shape at any c0 (end at c0 = 0), as
    the classifiers' rule does, even though their events reach P / 2L 0.6 only."""
    models, _, _, _ = fit_boundaries(synthetic_events(60, seed=12), VARY, FIXED)
    point = pd.DataFrame([{"radius_nm": 200.0, "tension_pN_per_nm": 0.01, "pressure_pN_per_nm2": 3e-4, **FIXED}])
    answers = models.answer(point)
    assert answers["onset"][0].kind == "none" and answers["onset"][0].c0_r is None
    assert answers["end"][0].kind == "no_equilibrium" and answers["end"][0].c0_r == 0.0

