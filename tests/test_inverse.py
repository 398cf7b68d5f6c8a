"""`budmap infer`: solver shapes plus noise come back as parameter sets that contain them.

The observations are made by the solver itself (budmap.folds.trace_branches at known
parameters, then budmap.observation.synthetic_profile: cropped to z > 10% of the bud height plus a
skirt, noise N(0, sigma^2) on r and z). At the true parameters chi2 = sum d_i^2 / sigma^2 follows
chi-square with n degrees of freedom (module docstring of budmap.inverse), so the truth is inside
the 95% set with probability 0.95; the seeds below are fixed, so these tests are deterministic.

The proposer here is a nearest-neighbour table of solver shapes (the `primary` rows of one trace),
not a trained regressor: it knows only the hill where a U and an omega coexist, and nothing near
the true c0, so whatever the search finds there it finds with the solver.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT / "workflow" / "scripts") not in sys.path:
    sys.path.insert(0, str(ROOT / "workflow" / "scripts"))

from budmap import inverse  # noqa: E402
from budmap.cli import main as cli_main  # noqa: E402
from budmap.folds import trace_branches  # noqa: E402
from budmap.inverse import Budget, Search, SearchSpace, contour_nm  # noqa: E402
from budmap.observation import ProfileError, check_profile, read_profile, synthetic_profile  # noqa: E402
from budmap.params import MembraneParams  # noqa: E402
from budmap.presets import get_preset  # noqa: E402

NAMES = ("c0_per_nm", "tension_pN_per_nm", "radius_nm", "pressure_pN_per_nm2")
FIXED = {"rigidity_ratio": 1.0, "kappa_pN_nm": 320.0, "edge_steepness": 20.0, "gaussian_modulus_step": 0.0}
SPACE = SearchSpace("pressure", NAMES, np.array([0.0, 0.003, 25.0, 0.0]), np.array([0.07, 0.15, 500.0, 3e-4]),
                    FIXED, np.linspace(0.0, 0.07, 100))
TRUTH = MembraneParams(radius_nm=45.0, tension_pN_per_nm=0.02)  # folds at c0 0.0148 and 0.0189 1/nm
FAST = Budget(seeds=2, rescue_seeds=2, refine_evals=40, walk_solves=8, samples=4)


class TableProposer:
    """A stand-in surrogate from the shapes of one traced combination: for a query it takes the shape
    at the same c0 x radius (shapes of one patch scale with its radius), scaled to the query's radius.
    It knows nothing of tension and pressure, and little of radius: further than 0.1 of their ranges
    from the table's (0.03 for radius), it proposes the flat membrane."""

    def __init__(self, rows):
        self.features = list(NAMES)
        self.radius = rows[0]["radius_nm"]
        self.rest = SPACE.to_unit({n: rows[0][n] for n in NAMES})[1:]
        self.c0 = np.array([r["c0_per_nm"] for r in rows])
        self.r = np.array([r["r_nm"] for r in rows])
        self.z = np.array([r["z_nm"] for r in rows])

    def predict_profiles(self, frame):
        u = (frame[self.features].to_numpy() - SPACE.low) / (SPACE.high - SPACE.low)
        scale = frame["radius_nm"].to_numpy() / self.radius
        j = np.argmin(np.abs(frame["c0_per_nm"].to_numpy()[:, None] * scale[:, None] - self.c0[None]), axis=1)
        r, z = self.r[j] * scale[:, None], self.z[j] * scale[:, None]
        far = np.max(np.abs(u[:, 1:] - self.rest) / [0.1, 0.03, 0.1], axis=1) > 1.0
        r[far] = np.linspace(0.0, 6.0, r.shape[1])[None] * frame["radius_nm"].to_numpy()[far, None]
        z[far] = 0.0
        return r, z


@pytest.fixture(scope="module")
def traced():
    """The truth's combination traced on a grid off the scene's (truth c0 between its points)."""
    grid = np.linspace(0.0, 0.0245, 36)
    return grid, trace_branches(TRUTH, grid, "balanced")


def _observation(traced, branch, c0_near, seed, n=120):
    grid, tr = traced
    pairs = [(rec, res) for rec, res in zip(tr.records, tr.results) if res is not None and rec["branch_id"] == branch]
    rec, res = min(pairs, key=lambda p: abs(p[0]["c0_per_nm"] - c0_near))
    params = TRUTH.with_c0(rec["c0_per_nm"])
    r, z, _ = contour_nm(params, res, get_preset("balanced"))
    frame = synthetic_profile(r, z, 1.0, n, np.random.default_rng(seed))
    return params, rec, frame


def _proposer(traced, avoid_c0):
    _, tr = traced
    rows = [r for r in tr.records if r["converged"] and r["primary"] and abs(r["c0_per_nm"] - avoid_c0) > 0.002]
    return TableProposer(rows)


def _inside(fit, params):
    return {n: fit["intervals"][n][0] <= params.as_dict()[n] <= fit["intervals"][n][1] for n in NAMES}


def test_round_trip_hill(traced):
    """A hill (branch 0) traced as a micrograph gives it: cropped to z above 10% of its height plus
    a skirt, N(0, 1 nm^2) on r and z, the points shuffled. Its parameters lie in the set, the best
    fits within the noise."""
    params, rec, frame = _observation(traced, 0, 0.009, seed=1)
    frame = frame.sample(frac=1.0, random_state=3).reset_index(drop=True)
    assert rec["label"] == "hill"
    search = Search(check_profile(frame, 1.0), SPACE, "balanced", budget=FAST)
    fit = search.run(_proposer(traced, rec["c0_per_nm"])).to_json()
    assert fit["consistent"] and fit["verified"]
    assert fit["rms_nm"] <= 1.5
    assert fit["chi2"] <= fit["chi2_threshold"]
    assert all(_inside(fit, params).values()), (fit["intervals"], params)
    assert fit["label"] == "hill" and fit["branch"] == 0
    assert fit["n_traces"] == FAST.seeds + 1  # the seeds and the best shape's branch: no rescue seeds
    assert all(fit["range_fraction"][n] >= 0.9 for n in fit["not_determined"])
    assert all(fit["range_fraction"][n] < 0.9 for n in NAMES if n not in fit["not_determined"])


def test_omega_on_fold_branch(traced):
    """An omega that exists only past two folds (branch 2, where the U coexists): the proposer knows only
    the hill there, the trace finds the omega, the best shape is located on branch 2, and the truth
    lies inside the reported intervals. (An expected failure until the trace followed branches on
    past a snap-through also where one comes back above the fold and fails higher up: the truth
    then lay outside the c0 and tension intervals.)"""
    params, rec, frame = _observation(traced, 2, 0.0175, seed=2)
    assert rec["label"] == "omega"
    search = Search(check_profile(frame, 1.0), SPACE, "balanced", budget=FAST)
    fit = search.run(_proposer(traced, -1.0)).to_json()
    assert fit["consistent"] and fit["label"] == "omega"
    assert fit["branch"] == 2
    labels = {s["label"] for s in fit["branch_trace"]["shapes_at_best"]}
    assert "hill" in labels  # the U that coexists with it
    assert fit["rms_nm"] <= 1.5
    assert all(_inside(fit, params).values()), (fit["intervals"], params)


def test_refinement_goes_on_while_it_descends(traced):
    """A least squares that ends short of the bound while still descending goes on from its best
    shape (Search.refine's rounds; Search.run asks for them where no seed reached the bound). From
    the hill's trace at a tension 0.3 of the box above the truth's (chi2 929), six evaluations end
    at chi2 239, above the bound of 146.6; the further rounds reach the set (chi2 112, the truth's
    own is 111.6)."""
    params, _, frame = _observation(traced, 0, 0.009, seed=1)
    obs = check_profile(frame, 1.0)
    start_u = SPACE.to_unit({n: params.as_dict()[n] for n in NAMES})
    start_u[1] += 0.3
    ends = {}
    for rounds in (0, 3):
        search = Search(obs, SPACE, "balanced", budget=Budget(refine_evals=6))
        start = min(search.trace(start_u, 0), key=lambda s: s.chi2)
        ends[rounds] = search.refine(start, rounds)[0].chi2
        threshold = search.threshold
    assert ends[0] > threshold  # one run stops outside the set
    assert ends[3] <= threshold < ends[0]


def test_profile_outside_the_ranges(traced):
    """A cap of a 2 um sphere, 1.5 um high: no patch of the scene (radius <= 500 nm) makes it. The answer
    says so, with the smallest misfit found and where, and reports no set."""
    t = np.linspace(0.0, 1.2, 100)
    frame = pd.DataFrame({"r_nm": 2000.0 * np.sin(t), "z_nm": 2000.0 * np.cos(t) - 2000.0 * np.cos(1.2) + 50})
    search = Search(check_profile(frame, 1.0), SPACE, "balanced", budget=FAST)
    fit = search.run(_proposer(traced, -1.0)).to_json()
    assert not fit["consistent"] and fit["n_consistent"] == 0
    assert fit["best"] is None and fit["intervals"] is None
    assert fit["rms_nm"] > 10.0
    assert set(fit["closest"]) == set(NAMES)
    assert "no parameter set" in fit["message"]
    # what a user needs to tell "nothing fits" from "nothing found", and the noise the data need:
    # chi2 scales as 1 / sigma^2, so the best fit is consistent from sigma sqrt(chi2 / bound)
    per_seed = fit["best_chi2_per_seed"]
    assert per_seed and min(per_seed.values()) == pytest.approx(fit["chi2"]) and fit["n_solves"] > 0
    # before "nothing reproduces", the rescue seeds were traced too (and the best shape's branch)
    assert fit["n_traces"] == FAST.seeds + FAST.rescue_seeds + 1
    assert fit["sigma_consistent_nm"] == pytest.approx(np.sqrt(fit["chi2"] / fit["chi2_threshold"]))
    assert fit["birge_ratio"] == pytest.approx(np.sqrt(fit["chi2"] / 100))
    assert f"becomes consistent at sigma {fit['sigma_consistent_nm']:.3g} nm" in fit["message"]
    # a noise of over a tenth of the profile's height is no trace's noise: then nothing fits
    assert fit["profile_height_nm"] == pytest.approx(np.ptp(frame["z_nm"]))
    assert fit["noise_plausible"] == (fit["birge_ratio"] <= 0.1 * fit["profile_height_nm"])


def test_a_polyline_trace_gets_the_noise_it_needs(traced):
    """The hill clicked at 8 points along its contour and joined by straight chords (rms 0.47 nm off
    the curve), observed at
    sigma 0.25 nm: the chords miss the curved bud by more than the noise, so no set is consistent
    at 0.25 nm and nothing is claimed. The answer gives the noise at which its best fit becomes
    consistent (sigma x sqrt(chi2 / bound)) and the Birge ratio; a second search at the Birge ratio
    x sigma (what `budmap infer` then runs) finds a consistent set whose best fit has a reduced
    chi2 near 1. (That set need not hold the truth: the chords bias the fit, and here the truth's
    c0 and radius lie just outside it; benchmarks/inverse.py counts how often, docs/inverse.md.)"""
    grid, tr = traced
    pairs = [(rec, res) for rec, res in zip(tr.records, tr.results) if res is not None and rec["branch_id"] == 0]
    rec, res = min(pairs, key=lambda p: abs(p[0]["c0_per_nm"] - 0.009))
    params = TRUTH.with_c0(rec["c0_per_nm"])
    r, z, _ = contour_nm(params, res, get_preset("balanced"))
    rng = np.random.default_rng(4)
    clicks = synthetic_profile(r, z, 0.0, 8, rng)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(clicks["r_nm"]), np.diff(clicks["z_nm"])))])
    si = np.linspace(0.0, s[-1], 120)
    frame = pd.DataFrame({"r_nm": np.abs(np.interp(si, s, clicks["r_nm"]) + rng.normal(0.0, 0.25, 120)),
                          "z_nm": np.interp(si, s, clicks["z_nm"]) + rng.normal(0.0, 0.25, 120)})
    proposer = _proposer(traced, rec["c0_per_nm"])
    first = Search(check_profile(frame, 0.25), SPACE, "balanced", budget=FAST).run(proposer).to_json()
    assert not first["consistent"] and first["intervals"] is None
    assert first["sigma_consistent_nm"] > 0.25 and first["birge_ratio"] > 1.0 and first["noise_plausible"]
    needed = first["birge_ratio"] * 0.25
    second = Search(check_profile(frame, needed), SPACE, "balanced", budget=FAST).run(proposer).to_json()
    assert second["consistent"] and second["chi2"] <= second["chi2_threshold"]
    assert second["birge_ratio"] == pytest.approx(1.0, abs=0.25)


def test_a_profile_resampled_along_a_polyline_is_warned(traced):
    """Points interpolated between 30 clicked vertices (120 of them, four to a chord, shuffled, as
    a tracing tool that resamples a polyline writes them) lie exactly on straight lines: the
    profile is warned, with the count. The clicked points themselves, the same line with 0.25 nm
    of noise, and a smooth noiseless contour of 400 points (its points and two neighbours off a line
    by a sine of 1.5e-3 at the median, 3.5e-4 at the least, on the flattening skirt) are not."""
    grid, tr = traced
    pairs = [(rec, res) for rec, res in zip(tr.records, tr.results) if res is not None and rec["branch_id"] == 0]
    rec, res = min(pairs, key=lambda p: abs(p[0]["c0_per_nm"] - 0.009))
    r, z, _ = contour_nm(TRUTH.with_c0(rec["c0_per_nm"]), res, get_preset("balanced"))
    rng = np.random.default_rng(5)
    clicks = synthetic_profile(r, z, 0.0, 30, rng)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(clicks["r_nm"]), np.diff(clicks["z_nm"])))])
    si = np.linspace(0.0, s[-1], 120)
    line = pd.DataFrame({"r_nm": np.interp(si, s, clicks["r_nm"]), "z_nm": np.interp(si, s, clicks["z_nm"])})
    line = line.sample(frac=1.0, random_state=1).round(4).reset_index(drop=True)
    warning = check_profile(line, 1.0).resampled_polyline()
    assert warning.startswith("120 of 120 points") and "give the clicked points" in warning
    noisy = line + rng.normal(0.0, 0.25, line.shape)
    noisy["r_nm"] = noisy["r_nm"].abs()
    for frame in (clicks, noisy, synthetic_profile(r, z, 0.0, 400, rng)):
        assert check_profile(frame, 1.0).resampled_polyline() == ""
    tiny = Budget(seeds=1, rescue_seeds=0, refine_evals=4, walk_solves=1, samples=0)
    fit = Search(check_profile(line, 1.0), SPACE, "balanced", budget=tiny).run(_proposer(traced, -1.0))
    assert fit.to_json()["resampled_polyline"] == warning


def test_a_flat_profile_is_refused_or_claims_nothing(traced):
    """A profile 0.8 nm tall at a given sigma of 1 nm (under 3 sigma): a flat membrane fits it, so it
    is refused before any solve, the message saying why; one whose z is in micrometres (0.05 nm
    tall, 300 nm wide) gets the question. With the noise estimated from the data (auto), the first
    search runs at 1 nm and the answer claims no set, saying why."""
    r = np.linspace(0.0, 300.0, 60)
    frame = pd.DataFrame({"r_nm": r, "z_nm": 0.8 * np.exp(-(r / 100.0) ** 2)})
    with pytest.raises(ProfileError, match=r"0.8 nm tall, under 3 sigma \(3 nm at --sigma-nm 1\)"):
        check_profile(frame, 1.0)
    micrometres = pd.DataFrame({"r_nm": r, "z_nm": 0.05 * np.exp(-(r / 100.0) ** 2)})
    with pytest.raises(ProfileError, match=r"is z in micrometres\? \(0.05 µm = 50 nm\)"):
        check_profile(micrometres, 1.0)
    obs = check_profile(frame, 1.0, sigma_given=False)
    assert "less than 3 sigma" in obs.flatness()
    fit = Search(obs, SPACE, "balanced", budget=FAST).run(_proposer(traced, -1.0)).to_json()
    assert fit["flat_profile"] and not fit["consistent"] and fit["intervals"] is None
    assert "no consistent set is claimed" in fit["message"]


def test_a_bad_cell_is_named_as_the_file_has_it(tmp_path):
    path = tmp_path / "obs.csv"
    text = "r_nm,z_nm\n" + "\n".join(f"{r},{z}" for r, z in zip(_good()["r_nm"], _good()["z_nm"]))
    lines = text.split("\n")
    lines[5] = lines[5].split(",")[0] + ",nan"
    lines[8] = lines[8].split(",")[0] + ",1;5"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(ProfileError, match=r"column z_nm has .* \(first at row 4: 'nan'\)"):
        check_profile(read_profile(path), 1.0)


def test_sigma_auto_and_bad_sigma_text():
    from budmap.inverse_cli import _sigma

    assert _sigma("auto") is None and _sigma("1.5") == 1.5
    for bad in ("abc", "0", "-1", "nan"):
        with pytest.raises(ValueError, match="--sigma-nm"):
            _sigma(bad)


# ----------------------------------------------------------------------------- bad input


def _good(n=30):
    s = np.linspace(0.0, 1.0, n)
    return pd.DataFrame({"r_nm": 60.0 * s, "z_nm": 40.0 * (1 - s) ** 2})


@pytest.mark.parametrize(
    "change, words",
    [
        (lambda f: f.drop(columns="z_nm"), "missing column"),
        (lambda f: f.iloc[:9], "at least 10"),
        (lambda f: f.assign(z_nm=f["z_nm"].where(f.index != 4, np.nan)), "NaN"),
        (lambda f: f.assign(r_nm=f["r_nm"].where(f.index != 7, np.inf)), "inf"),
        (lambda f: f.assign(r_nm=f["r_nm"] - 5.0), "negative"),
        (lambda f: f / 1000.0, "micrometres"),
        (lambda f: f.assign(z_nm=f["z_nm"] / 1000.0), r"0.04 nm tall, under 3 sigma .* is z in micrometres"),
        (lambda f: f.assign(r_nm=f["r_nm"] / 1000.0 + 1.0), r"0.06 nm wide .* is r in micrometres"),
        (lambda f: f * 10_000.0, r"r_nm reaches 6e\+05 nm, larger than any membrane patch"),
    ],
)
def test_bad_profiles_are_refused(change, words):
    with pytest.raises(ProfileError, match=words):
        check_profile(change(_good()), 1.0)


def test_points_in_any_order_are_the_same_observation():
    """A micrograph trace's points come unordered, or clicked from the rim inwards: the misfit is
    each point's distance to the contour, so the order does not matter and is not refused."""
    good = _good()
    for frame in (good.iloc[::-1].reset_index(drop=True), good.sample(frac=1.0, random_state=3).reset_index(drop=True)):
        obs = check_profile(frame, 1.0)
        assert obs.n == len(good) and sorted(obs.r_nm) == sorted(good["r_nm"])


def test_bad_sigma_is_refused():
    with pytest.raises(ProfileError, match="sigma"):
        check_profile(_good(), 0.0)


def test_models_dir_without_the_regressor(tmp_path):
    with pytest.raises(ProfileError, match="regressor_scaled"):
        inverse.search_space(tmp_path)


def test_cli_refuses_before_any_solve(tmp_path, monkeypatch, capsys):
    """Through `budmap infer`: exit code 2, the problem named, nothing solved, nothing written."""
    import budmap.folds
    import budmap.solve

    def boom(*a, **k):
        raise AssertionError("a solve started on bad input")

    monkeypatch.setattr(budmap.folds, "trace_branches", boom)
    monkeypatch.setattr(budmap.solve, "solve_shape", boom)
    monkeypatch.setattr(inverse, "solve_shape", boom)
    profile = tmp_path / "obs.csv"
    _good().assign(r_nm=lambda f: f["r_nm"] - 5.0).to_csv(profile, index=False)
    out = tmp_path / "fit.json"
    rc = cli_main(["infer", "--models-dir", str(tmp_path), "--profile", str(profile), "--sigma-nm", "1", "--out", str(out)])
    assert rc == 2 and not out.exists()
    assert "negative" in capsys.readouterr().err
    # z in micrometres (a 40 nm bud written as 0.04): refused at once, not after a search
    _good().assign(z_nm=lambda f: f["z_nm"] / 1000.0).to_csv(profile, index=False)
    rc = cli_main(["infer", "--models-dir", str(tmp_path), "--profile", str(profile), "--sigma-nm", "1", "--out", str(out)])
    assert rc == 2 and not out.exists()
    assert "0.04 nm tall, under 3 sigma" in capsys.readouterr().err
    _good().to_csv(profile, index=False)
    rc = cli_main(["infer", "--models-dir", str(tmp_path), "--profile", str(profile), "--sigma-nm", "1", "--out", str(out)])
    assert rc == 2 and not out.exists()
    assert "regressor_scaled" in capsys.readouterr().err


def test_truth_file_is_checked(tmp_path):
    bad = tmp_path / "truth.json"
    bad.write_text(json.dumps(["c0"]))
    from budmap.inverse_cli import read_truth

    with pytest.raises(ValueError, match="truth"):
        read_truth(bad)


def _cli_infer(traced, params, rec, frame, sigma_nm: str, search: str, tmp_path, monkeypatch, capsys):
    """`budmap infer --truth` on `frame` through the real search (Search.run, one search, or
    Search.answer, both; the traced hill's stand-in proposer and a small budget in place of a models
    dir). Returns the exit code, the console's output, fit.json's path and the truth file's."""
    proposer = _proposer(traced, rec["c0_per_nm"])

    def fake_infer(models_dir, profile, sigma_nm, fit_offset=False, preset="balanced", seed=0):
        return getattr(Search(check_profile(profile, sigma_nm), SPACE, preset, fit_offset, FAST, seed), search)(proposer)

    monkeypatch.setattr(inverse, "infer", fake_infer)
    profile, truth, out = tmp_path / "obs.csv", tmp_path / "truth.json", tmp_path / "fit.json"
    frame.to_csv(profile, index=False)
    truth.write_text(json.dumps({n: params.as_dict()[n] for n in NAMES}))
    rc = cli_main(["infer", "--models-dir", str(tmp_path), "--profile", str(profile), "--sigma-nm", sigma_nm,
                   "--truth", str(truth), "--out", str(out)])
    return rc, capsys.readouterr().out, out, truth


def test_cli_prints_the_truth_check(traced, tmp_path, monkeypatch, capsys):
    """`budmap infer --truth` says on the console, per parameter, whether the truth lies inside the
    reported interval, and writes the same check into fit.json. The search itself is the real one
    (the traced hill, the stand-in proposer and a small budget in place of a models dir)."""
    params, rec, frame = _observation(traced, 0, 0.009, seed=1)
    rc, printed, out, truth = _cli_infer(traced, params, rec, frame, "1", "run", tmp_path, monkeypatch, capsys)
    assert rc == 0
    assert f"truth ({truth}): inside the intervals for 4 of 4 parameter(s)" in printed
    assert "; radius_nm = 45 inside" in printed
    assert json.loads(out.read_text())["truth_inside"] == {n: True for n in NAMES}


# ----------------------------------------------------------------------------- the answer, as a user reads it


def _polyline(traced, sigma=0.25, clicks=8, seed=4):
    """The hill clicked at `clicks` points and joined by straight chords, with noise sigma: no set
    fits at sigma (test_a_polyline_trace_gets_the_noise_it_needs)."""
    grid, tr = traced
    pairs = [(rec, res) for rec, res in zip(tr.records, tr.results) if res is not None and rec["branch_id"] == 0]
    rec, res = min(pairs, key=lambda p: abs(p[0]["c0_per_nm"] - 0.009))
    params = TRUTH.with_c0(rec["c0_per_nm"])
    r, z, _ = contour_nm(params, res, get_preset("balanced"))
    rng = np.random.default_rng(seed)
    pts = synthetic_profile(r, z, 0.0, clicks, rng)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(pts["r_nm"]), np.diff(pts["z_nm"])))])
    si = np.linspace(0.0, s[-1], 120)
    frame = pd.DataFrame({"r_nm": np.abs(np.interp(si, s, pts["r_nm"]) + rng.normal(0.0, sigma, 120)),
                          "z_nm": np.interp(si, s, pts["z_nm"]) + rng.normal(0.0, sigma, 120)})
    return params, rec, frame


def test_the_second_search_reuses_the_first(traced):
    """Where nothing fits at the given noise, Search.answer scores every shape the first search
    solved again at the noise the data need (the Birge ratio x sigma; chi2 scales as 1 / sigma^2)
    and explores the set there: no proposal, seed trace or least squares is repeated (the fit's
    optimum does not depend on sigma), only the walks, samples and the trace that locates the
    best shape's branch run. Both searches are in fit.json: their sigma, Birge ratio, set size and
    seconds; the reported one is the second."""
    _, rec, frame = _polyline(traced)
    search = Search(check_profile(frame, 0.25), SPACE, "balanced", budget=FAST)
    fit = search.answer(_proposer(traced, rec["c0_per_nm"])).to_json()
    first, second = fit["searches"]
    assert (first["why"], second["why"]) == ("given", "needed")
    assert first["n_consistent"] == 0 and second["n_consistent"] == fit["n_consistent"] > 0
    assert second["sigma_nm"] == pytest.approx(first["birge_ratio"] * 0.25) == fit["sigma_nm"]
    assert second["reused"] == first["n_solved"] > 0
    assert set(second["solves"]) <= {"walk", "sample", "locate"}  # nothing traced or refined again
    assert second["birge_ratio"] == pytest.approx(1.0)  # the same best shape: chi2 = dof there
    assert fit["sigma_given_nm"] == 0.25 and "not the given sigma" in fit["sigma_note"]
    assert fit["seconds"] == pytest.approx(first["seconds"] + second["seconds"])


def _numbers(text: str) -> list[str]:
    import re

    return re.findall(r"(?<![\w.])[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?%?", text)


def _json_numbers(value) -> list[float]:
    if isinstance(value, bool) or value is None:
        return []
    if isinstance(value, (int, float)):
        return [float(value)]
    if isinstance(value, dict):
        return [x for v in value.values() for x in _json_numbers(v)]
    if isinstance(value, list):
        return [x for v in value for x in _json_numbers(v)]
    return []


def _printed_as(token: str, value: float) -> bool:
    """Whether `value` prints as `token` at the token's precision (a percentage: value x 100)."""
    percent = token.endswith("%")
    t = token.rstrip("%")
    v = 100.0 * value if percent else value
    mantissa = t.split("e")[0]
    decimals = len(mantissa.split(".")[1]) if "." in mantissa else 0
    exponent = int(t.split("e")[1]) if "e" in t else 0
    unit = 10.0 ** (exponent - decimals)
    return abs(v - float(t)) <= 0.5 * unit * (1 + 1e-9) + 1e-12 * abs(v)


def test_console_and_fit_json_agree_on_every_number(traced, tmp_path, monkeypatch, capsys):
    """`budmap infer` on a profile that fits only at the noise it needs (two searches): every number
    the console prints is one fit.json holds, at the printed precision (the console's lines are
    made from fit.json alone); the Birge ratio quoted for the given sigma is the first search's
    (the console once quoted 1.62 where fit.json's birge_ratio, the second search's, was 1.02);
    the set's size and sigma are the reported search's; the seconds are the whole command's:
    no fewer than both searches'. Exempt: the truth check's counts of parameters."""
    params, rec, frame = _polyline(traced)
    rc, printed, out, _ = _cli_infer(traced, params, rec, frame, "0.25", "answer", tmp_path, monkeypatch, capsys)
    fit = json.loads(out.read_text())
    assert rc == 0 and len(fit["searches"]) == 2
    lines = [line for line in printed.splitlines() if not line.startswith(("wrote", "truth ("))]
    values = _json_numbers(fit)
    for line in lines:
        for token in _numbers(line.replace(str(tmp_path / "obs.csv"), "")):
            assert any(_printed_as(token, v) for v in values), f"{token!r} of {line!r} is not in fit.json"
    first, second = fit["searches"]
    at_given = next(line for line in lines if line.startswith("at the given sigma"))
    assert f"the Birge ratio {first['birge_ratio']:.3g})" in at_given
    assert f"{fit['n_consistent']} consistent parameter set(s) at sigma {fit['sigma_nm']:.3g} nm" in printed
    assert printed.splitlines()[-2] == f"{fit['seconds']:.1f} s in all"
    assert fit["seconds"] >= first["seconds"] + second["seconds"]
    assert f"best rms {fit['rms_nm']:.3g} nm ({fit['label']}, branch {fit['branch']}" in printed


def test_the_best_shapes_branch_is_always_stated():
    """Where the trace at the best shape's own parameters does not find it again, the answer still
    names a branch: the seed trace's it was reached from, saying so."""
    from budmap.inverse_report import branch_words

    assert branch_words({"branch": 2, "branch_located": True}) == "branch 2"
    words = branch_words({"branch": 1, "branch_located": False})
    assert words.startswith("branch 1 of the trace it was reached from") and "did not find it again" in words


def _record(values: list[dict], names=NAMES):
    from budmap.inverse_report import InverseResult, Member, Observed, SceneBox, SearchRecord

    r = np.linspace(0.0, 60.0, 50)
    members = [Member(v, 100.0 + i, 1.0, "hill", 0, 0, 0.0, "walk", r, 10 * np.exp(-r / 20), np.zeros(40))
               for i, v in enumerate(values)]
    rec = SearchRecord(1.0, "given", 146.6, members, members[0], {"0": 100.0}, len(members), 10, 0, 1, {}, {}, {}, 1.0,
                       interval_ends={n: ["region", "budget"] for n in names})
    obs = Observed(r[:40], np.exp(-r[:40] / 20) * 10, 40, False, 10.0, "", "")
    return InverseResult(SceneBox("pressure", names, SPACE.low, SPACE.high, FIXED), obs, [rec], 0.95)


def test_at_the_ranges_edge_only_at_the_ranges_edge():
    """A best radius of 28.7 nm in a 25-500 nm range is not "at the range's edge" (1% of the range
    once called it so); 25.0 nm is, and a pressure of 3e-4 (the range's top). A walk that spent its
    solves inside the region makes the answer say the set may extend beyond that end."""
    base = {"c0_per_nm": 0.01, "tension_pN_per_nm": 0.02, "pressure_pN_per_nm2": 1e-4}
    fit = _record([base | {"radius_nm": 28.7}, base | {"radius_nm": 30.0}]).to_json()
    assert fit["best_at_range_edge"] == []
    fit = _record([base | {"radius_nm": 25.0, "pressure_pN_per_nm2": 3e-4}, base | {"radius_nm": 30.0}]).to_json()
    assert sorted(fit["best_at_range_edge"]) == ["pressure_pN_per_nm2", "radius_nm"]
    assert fit["may_extend"] == list(NAMES)
    from budmap.inverse_report import console_lines

    assert "    the set may extend beyond: above this interval (its walks' solves ran out inside the noise)" in \
        console_lines(fit)
    from budmap.plots.inverse import headline

    assert headline(fit) == "2 parameter sets fit the points within the noise, σ = 1 nm"


def test_an_offset_far_field_is_named_with_the_option_that_fits_it():
    """A hill at a tension whose tail is flat well inside its domain (0.1 pN/nm: decay length
    sqrt(kappa / tension) = 57 nm), traced out to its clamped edge 12 nm above z = 0 (a tomogram
    slice's baseline): the answer names the far field's level and --fit-offset; with --fit-offset
    the fitted offset is about 12 nm and nothing is named. Tilted by 0.02 nm per nm, the far field
    rises, which no clamped membrane does: named as a tilt. The same hill cropped as a micrograph
    (its outer points are the skirt, which falls): nothing named."""
    truth = MembraneParams(radius_nm=45.0, tension_pN_per_nm=0.1)
    tr = trace_branches(truth, np.linspace(0.0, 0.02, 11), "balanced")
    rows = [r for r in tr.records if r["converged"] and r["primary"]]
    rec, res = next((rec, res) for rec, res in zip(tr.records, tr.results) if res is not None and rec["step"] == 8)
    r, z, _ = contour_nm(truth.with_c0(rec["c0_per_nm"]), res, get_preset("balanced"))
    assert rec["label"] == "hill" and z.max() > 20.0
    proposer = TableProposer([row for row in rows if row["step"] != 8])
    frame = synthetic_profile(r, z, 1.0, 80, np.random.default_rng(7), crop_fraction=0.0, skirt_fraction=0.0)
    raised = frame.assign(z_nm=lambda f: f["z_nm"] + 12.0)

    def far(profile, offset=False):
        return Search(check_profile(profile, 1.0), SPACE, "balanced", offset, FAST).run(proposer).to_json()

    plain = far(raised)
    assert plain["far_field"]["offset_significant"] and not plain["far_field"]["slope_significant"]
    assert plain["far_field"]["level_nm"] == pytest.approx(12.0, abs=1.0) and "--fit-offset" in plain["far_field"]["message"]
    fitted = far(raised, offset=True)
    assert fitted["consistent"] and fitted["offset_nm"] == pytest.approx(12.0, abs=1.0)
    assert not fitted["far_field"]["offset_significant"] and "message" not in fitted["far_field"]
    tilted = far(frame.assign(z_nm=lambda f: f["z_nm"] + 0.06 * f["r_nm"]))["far_field"]
    assert tilted["slope_significant"] and tilted["slope"] > 0.04
    assert "tilted" in tilted["message"]
    cropped = far(synthetic_profile(r, z, 1.0, 120, np.random.default_rng(8)))
    assert cropped["consistent"] and cropped["far_field"] is not None and "message" not in cropped["far_field"]


def test_the_searchs_modules_import_one_way():
    """budmap.inverse imports its phases and its answer; none of them imports it back, not even for
    types (a type-only import made a circle): they take plain data (points with u, chi2, signed,
    family; the report's records)."""
    import ast

    lib = ROOT / "workflow" / "scripts" / "budmap"
    for path in (lib / "inverse_explore.py", lib / "inverse_report.py", lib / "inverse_propose.py",
                 lib / "plots" / "inverse.py"):
        tree = ast.parse(path.read_text())
        imported = {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom) and node.module} | \
            {alias.name for node in ast.walk(tree) if isinstance(node, ast.Import) for alias in node.names}
        assert not {m for m in imported if m in ("inverse", "budmap.inverse")}, (path.name, imported)
