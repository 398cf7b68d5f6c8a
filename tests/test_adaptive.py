"""Adaptive sampling and sensitivity: designs, picks, config checks, the round DAG, Sobol' indices.

Fast: tiny designs, and mock classifiers with a known boundary where models are needed. The
workflow test is a dry run (`snakemake -n`) of a smoke-like config with an adaptive scene.
"""

from __future__ import annotations

import copy
import re

import numpy as np
import pandas as pd
import pytest
import yaml

from workflow_helpers import ROOT, copy_repo, snakemake

from budmap.adaptive import acquisition, explore_picks, greedy_spread, next_round_samples, pick_round
from budmap.config import ConfigError, load_config, validate_config
from budmap.sampling import (
    ROUND_SAMPLES_SCHEMA,
    grid_index,
    grid_values,
    initial_design,
    n_combos,
    read_round_samples,
    sample,
    scene_shard_sizes,
    shard_rounds,
    unit_coordinates,
    write_round_samples,
)
from budmap.sensitivity import sobol_table


def _config(sampling: dict) -> dict:
    config = load_config(ROOT / "config" / "smoke.yaml")
    config["scenes"]["pressure"]["sampling"] = sampling
    return config


def _scene(initial=8, rounds=2, per_round=4, seed=3, c0_steps=None):
    config = _config({"adaptive": {"initial": initial, "rounds": rounds, "per_round": per_round, "seed": seed}})
    if c0_steps:
        config["scenes"]["pressure"]["c0_per_nm"]["steps"] = c0_steps
    return validate_config(config, base_dir=ROOT)["pressure"]


class Boundary:
    """A mock classifier with a known omega boundary: P(omega) = logistic((c0 - b) / width) with
    b = 1.5 tension - 0.03 (1/nm; tension in pN/nm), whatever the radius and pressure. The
    boundary lies inside the c0 range [0, 0.07] for 0.02 < tension < 0.0667 only, about a third
    of the scene's tension range 0.003-0.15; `shift` moves it (a second, disagreeing model)."""

    def __init__(self, name="mock", shift=0.0, width=0.003):
        self.name, self.shift, self.width = name, shift, width

    def boundary(self, tension):
        return 1.5 * np.asarray(tension) - 0.03 + self.shift

    def predict_proba(self, frame):
        z = (frame["c0_per_nm"].to_numpy() - self.boundary(frame["tension_pN_per_nm"].to_numpy())) / self.width
        return 1.0 / (1.0 + np.exp(-z))


def test_initial_design_is_seeded_distinct_on_the_grid_and_spread():
    """Same seed, same design; a new seed, another; every point a distinct grid point; and the
    Latin hypercube covers each parameter's range: with n = 8 points every eighth of the unit
    range of every parameter holds exactly one point when its grid has at least 8 values."""
    scene = _scene()
    a, b, c = initial_design(scene, 8, 3), initial_design(scene, 8, 3), initial_design(scene, 8, 4)
    pd.testing.assert_frame_equal(a, b)
    assert not a.equals(c)
    idx = grid_index(scene, a)
    assert len({tuple(i) for i in idx}) == 8
    for name, r in scene.vary.items():
        assert np.isin(a[name].to_numpy(), r.grid()).all()
    strata = np.floor(unit_coordinates(scene, a) * 8 * (1 - 1e-9)).astype(int)
    for j in range(strata.shape[1]):
        assert sorted(strata[:, j]) == list(range(8))


def test_design_on_a_tiny_grid_has_no_duplicates():
    """A 3 x 3 grid with 9 points asked: every grid point exactly once (the snapping walks to
    the nearest free point when a Latin-hypercube cell repeats)."""
    config = _config({"adaptive": {"initial": 9, "rounds": 0, "per_round": 1}})
    for name, steps in (("tension_pN_per_nm", 3), ("radius_nm", 3)):
        config["scenes"]["pressure"]["vary"][name]["steps"] = steps
    config["scenes"]["pressure"]["vary"]["pressure_pN_per_nm2"] = {"min": 0.0, "max": 0.0, "steps": 1}
    scene = validate_config(config, base_dir=ROOT)["pressure"]
    design = initial_design(scene, 9, 0)
    assert len({tuple(i) for i in grid_index(scene, design)}) == 9


def test_round_layout_and_samples_table(tmp_path):
    """Round sizes fix the shard layout: each round has shards of its own, in round order; the
    round-0 table is the design with round 0, and it round-trips through Parquet."""
    scene = _scene(initial=8, rounds=2, per_round=4)
    assert n_combos(scene) == 16
    assert scene_shard_sizes(scene, 3).tolist() == [3, 3, 2, 2, 2, 2, 2]
    assert shard_rounds(scene, 3).tolist() == [0, 0, 0, 1, 1, 2, 2]
    table = sample(scene, 3)
    assert (table["round"] == 0).all() and table["combo_id"].tolist() == list(range(8))
    assert table["shard"].tolist() == [0, 0, 0, 1, 1, 1, 2, 2]
    write_round_samples(table, tmp_path / "s.parquet")
    back = read_round_samples(tmp_path / "s.parquet")
    assert list(back.columns) == ROUND_SAMPLES_SCHEMA.names
    pd.testing.assert_frame_equal(back, table[ROUND_SAMPLES_SCHEMA.names], check_dtype=False)


def test_rounds_are_deterministic_and_continue_ids_and_shards():
    """Same samples, models and seed give the same picks; the new combinations continue the
    combo_ids and shards (matching scene_shard_sizes) and record their round; no grid point is
    solved twice."""
    scene = _scene(initial=8, rounds=2, per_round=4)
    models = [Boundary("a"), Boundary("b", shift=0.004)]
    samples = sample(scene, 3)
    one, scored = next_round_samples(scene, samples, models, 1, 3)
    two, _ = next_round_samples(scene, samples, models, 1, 3)
    pd.testing.assert_frame_equal(one, two)
    assert one["combo_id"].tolist() == list(range(12))
    assert one.loc[8:, "round"].eq(1).all() and one.loc[8:, "shard"].tolist() == [3, 3, 4, 4]
    assert scored["picked"].sum() == 4
    three, _ = next_round_samples(scene, one, models, 2, 3)
    assert len({tuple(i) for i in grid_index(scene, three)}) == 16
    assert three.groupby("shard").size().tolist() == scene_shard_sizes(scene, 3).tolist()
    with pytest.raises(ValueError, match="rounds 0..1"):
        next_round_samples(scene, samples, models, 2, 3)


def test_acquisition_scores_uncertain_and_disputed_lines():
    """Exact values: a line at p = 0.5 everywhere scores 1 (equal onsets at 0, unsure weight 1 at
    all 4 points); a line certain of its label, 0; two models at 0 and 1 place the onset at 4
    (none) and 0 and their mean is 0.5 everywhere: 4/4 + 4/4 = 2; one model jumping to 1 at
    point 1, the other at point 3: onsets 0.5 and 2.5 (halfway up each jump), mean 0.5 at the 2
    points between: (2 + 2)/4 = 1; both at p = 0.375 (weight 0.5): 0 + 4 x 0.5 / 4 = 0.5."""
    p = np.zeros((2, 5, 4))
    p[:, 0] = 0.5
    p[:, 4] = 0.375
    p[:, 1] = 1.0
    p[0, 2], p[1, 2] = 0.0, 1.0
    p[0, 3, 1:], p[1, 3, 3:] = 1.0, 1.0
    assert acquisition(p).tolist() == [1.0, 0.0, 2.0, 1.0, 0.5]


def test_acquisition_counts_only_the_c0_a_solve_reaches():
    """reach = 1 on a 4-point line: two models with onsets 0.5 and 2.5 (mean 0.5 at points 1
    and 2) count onsets min(onset, 2) = 0.5 and 2 and the band at point 1 only: (1.5 + 1)/4;
    reach = -1 (no shape expected): nothing counts, 0. The reach of a new line is the mean
    highest shape step of its 3 nearest solved lines."""
    from budmap.adaptive import expected_reach

    p = np.zeros((2, 2, 4))
    p[0, :, 1:], p[1, :, 3:] = 1.0, 1.0
    assert acquisition(p, np.array([1, -1])).tolist() == [0.625, 0.0]
    solved = np.array([[0.0], [0.1], [0.2], [0.9]])
    assert expected_reach(solved, np.array([10, 20, 30, 90]), np.array([[0.05], [1.0]])) == pytest.approx([20.0, 140 / 3])


def test_no_pick_above_the_laplace_bound():
    """With a dataset, a candidate whose pressure exceeds 2 tension / radius is expected to have
    no shape (reach -1): it scores only the floor. Two mock models disagreeing everywhere make
    every other candidate score more, so no pick lies above the bound."""
    from budmap.adaptive import above_laplace_bound

    scene = _scene(initial=8, rounds=1, per_round=6, c0_steps=20)
    samples = sample(scene, 100)
    rows = [{"combo_id": c, "step": k, "primary": True, "converged": True} for c in samples["combo_id"] for k in range(20)]
    picks, scored = pick_round(scene, samples, [Boundary("a"), Boundary("b", shift=0.02)], 6, 3, 1, pd.DataFrame(rows))
    above = above_laplace_bound(scene, scored)
    assert above.any() and (scored.loc[above, "reach"] == -1).all()
    assert not above_laplace_bound(scene, picks).any()


def test_spread_keeps_picks_apart():
    """Equal scores on a dense cluster, half scores on three far corners: after the first pick in
    the cluster, a second pick there (d <= 0.014, damping 1 - exp(-(0.014/0.3)^2) = 0.002) scores
    below the far corners (0.5 x about 1), so the greedy picks keep at least `length` apart."""
    rng = np.random.default_rng(0)
    cluster = 0.5 + 0.01 * rng.random((50, 2))
    far = np.array([[0.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    candidates = np.vstack([cluster, far])
    score = np.r_[np.ones(50), np.full(3, 0.5)]
    picked = greedy_spread(score, candidates, np.zeros((0, 2)), 4, length=0.3)
    assert len(set(picked)) == 4
    assert picked[0] < 50 and set(picked[1:]) == {50, 51, 52}
    points = candidates[picked]
    d = np.sqrt(((points[:, None] - points[None]) ** 2).sum(-1))[np.triu_indices(4, 1)]
    assert d.min() >= 0.3


def test_acquisition_puts_more_points_near_a_known_boundary_than_a_uniform_draw():
    """With the mock boundary, a combination's c0 line crosses it only where 0.02 < tension <
    0.0667 pN/nm (a third of the range). The round's 24 picks cross it far more often than a
    seeded uniform draw of 24 from the same grid: at least 0.8 of them, and 0.3 more than the
    draw's share. (50 c0 steps: the smoke grid's 10 would not resolve the mock's transition.)"""
    scene = _scene(initial=8, rounds=1, per_round=24, c0_steps=50)
    truth = Boundary("truth")
    models = [Boundary("a"), Boundary("b", shift=0.005)]
    picks, _ = pick_round(scene, sample(scene, 100), models, 24, 3, 1)

    def crossing(frame):
        b = truth.boundary(frame["tension_pN_per_nm"].to_numpy())
        return float(((b > scene.c0_per_nm.min) & (b < scene.c0_per_nm.max)).mean())

    steps = [r.steps for r in scene.vary.values()]
    flat = np.random.default_rng(1).choice(int(np.prod(steps)), size=24, replace=False)
    uniform = grid_values(scene, np.column_stack(np.unravel_index(flat, steps)))
    assert crossing(picks) >= 0.8
    assert crossing(picks) > crossing(uniform) + 0.3
    # spread: the picks do not pile onto the single most uncertain tension (4 distinct here)
    assert picks["tension_pN_per_nm"].nunique() >= 3


def test_explore_places_the_rest_of_a_round_by_the_spread_alone():
    """explore = 0.5 with the mock boundary of the test above: the round's first 12 picks are the
    acquisition's (those of explore = 0, in order), and the other 12 fill the space (the
    candidate farthest from every solved and picked combination, one at a time), so they reach
    tensions where no line crosses the boundary."""
    scene = _scene(initial=8, rounds=1, per_round=24, c0_steps=50)
    models = [Boundary("a"), Boundary("b", shift=0.005)]
    solved = sample(scene, 100)
    greedy, _ = pick_round(scene, solved, models, 24, 3, 1)
    hedged, scored = pick_round(scene, solved, models, 24, 3, 1, explore=0.5)
    pd.testing.assert_frame_equal(hedged.iloc[:12], greedy.iloc[:12])
    truth = Boundary("truth")
    b = truth.boundary(hedged["tension_pN_per_nm"].to_numpy())
    crossing = (b > scene.c0_per_nm.min) & (b < scene.c0_per_nm.max)
    assert crossing[:12].mean() >= 0.8 and crossing[12:].mean() < 0.6
    assert int(scored["picked"].sum()) == 24 and not hedged.duplicated().any()
    # each space-filling pick is farther from the solved and earlier picks than most candidates are
    units = unit_coordinates(scene, scored)
    taken = np.vstack([unit_coordinates(scene, solved), unit_coordinates(scene, hedged.iloc[:12])])
    d = np.sqrt(((units[:, None, :] - taken[None, :, :]) ** 2).sum(axis=2)).min(axis=1)
    far = np.sqrt(((unit_coordinates(scene, hedged.iloc[12:13])[:, None, :] - taken[None]) ** 2).sum(axis=2)).min()
    assert far == pytest.approx(d.max())


def test_explore_counts():
    assert [explore_picks(n, 0.5) for n in (1, 2, 5, 24)] == [0, 1, 2, 12]
    assert explore_picks(7, 0.0) == 0 and explore_picks(7, 1.0) == 7 and explore_picks(10, 0.3) == 3


def test_config_validation_names_the_key():
    cases = [
        ({"adaptive": {"initial": 8, "rounds": 2}}, ["scenes.pressure.sampling.adaptive", "per_round"]),
        ({"adaptive": {"initial": 2, "rounds": 1, "per_round": 1}}, ["scenes.pressure.sampling.adaptive.initial", "2"]),
        ({"adaptive": {"initial": 8, "rounds": 1, "per_round": 1, "batch": 3}}, ["scenes.pressure.sampling.adaptive.batch", "unknown key"]),
        ({"adaptive": {"initial": 8, "rounds": 1, "per_round": 1}, "n_combos": 5}, ["scenes.pressure.sampling", "exactly one"]),
        ({"adaptive": {"initial": 8, "rounds": 1, "per_round": 1}, "seed": 5}, ["scenes.pressure.sampling.seed", "adaptive.seed"]),
        ({"adaptive": {"initial": 30000, "rounds": 10, "per_round": 1000}}, ["scenes.pressure.sampling.adaptive", "40000", "36900"]),
        ({"adaptive": {"initial": 8, "rounds": -1, "per_round": 1}}, ["scenes.pressure.sampling.adaptive.rounds", "-1"]),
        ({"adaptive": {"initial": 8, "rounds": 1, "per_round": 1, "explore": 1.5}}, ["scenes.pressure.sampling.adaptive.explore", "1.5"]),
    ]
    for sampling, expected in cases:
        with pytest.raises(ConfigError) as err:
            validate_config(_config(copy.deepcopy(sampling)), base_dir=ROOT)
        for text in expected:
            assert text in str(err.value), (sampling, str(err.value))
    scene = validate_config(_config({"adaptive": {"initial": 8, "rounds": 1, "per_round": 1}}), base_dir=ROOT)["pressure"]
    assert scene.sampling["adaptive"]["seed"] == 0 and scene.sampling["adaptive"]["explore"] == 0.5  # the schema's defaults


def test_sobol_indices_of_the_ishigami_function():
    """Ishigami f = sin x1 + 7 sin^2 x2 + 0.1 x3^4 sin x1 on [-pi, pi]^3 has analytic indices
    S = (0.3139, 0.4424, 0) and ST = (0.5576, 0.4424, 0.2437); 8192 base samples give them to
    within 0.03, each inside (or within 0.01 of) its 95% bootstrap interval."""
    def f(x):
        return np.sin(x[0]) + 7 * np.sin(x[1]) ** 2 + 0.1 * x[2] ** 4 * np.sin(x[0])

    t = sobol_table(f, ["x1", "x2", "x3"], [(-np.pi, np.pi)] * 3, 2**13, seed=0)
    exact_first, exact_total = [0.3139, 0.4424, 0.0], [0.5576, 0.4424, 0.2437]
    assert np.allclose(t["first_order"], exact_first, atol=0.03)
    assert np.allclose(t["total"], exact_total, atol=0.03)
    assert ((t["first_order_low"] - 0.01 <= exact_first) & (np.array(exact_first) <= t["first_order_high"] + 0.01)).all()
    assert ((t["total_low"] - 0.01 <= exact_total) & (np.array(exact_total) <= t["total_high"] + 0.01)).all()
    again = sobol_table(f, ["x1", "x2", "x3"], [(-np.pi, np.pi)] * 3, 2**13, seed=0)
    pd.testing.assert_frame_equal(t, again)


class Window(Boundary):
    """Omega only within 0.003 1/nm (less than one scan pass of a 100-point grid) above the mock
    boundary: P(omega) rises there and falls again, as where omega gives way to a closed neck."""

    def predict_proba(self, frame):
        c0 = frame["c0_per_nm"].to_numpy()
        b = self.boundary(frame["tension_pN_per_nm"].to_numpy())
        return ((c0 >= b) & (c0 < b + 0.003)).astype(float)


@pytest.mark.parametrize("model", [Boundary("a"), Window("w")], ids=["boundary", "window"])
def test_onset_scan_finds_the_first_grid_point_over_the_threshold(model):
    """The onset scan (a line leaves it with the first pass that reaches the threshold) gives
    the definition's onsets: the first grid c0 with P(omega) >= 0.5 on every line's whole grid,
    the grid's top and `none` where no point reaches it; for the mock boundary that is the first
    grid point at or above b = 1.5 tension - 0.03, inside the range for 0.02 < tension < 0.0667."""
    from budmap.adaptive import line_frame
    from budmap.sensitivity import ONSET_CHUNK, onset

    scene = _scene(c0_steps=100)
    c0 = scene.c0_per_nm.grid()
    tension = np.linspace(0.003, 0.15, 301)
    varied = pd.DataFrame({"tension_pN_per_nm": tension, "radius_nm": 100.0, "pressure_pN_per_nm2": 1e-4})
    values, none = onset(scene, varied, model, 0.5)
    above = model.predict_proba(line_frame(scene, varied)).reshape(len(varied), len(c0)) >= 0.5
    np.testing.assert_array_equal(none, ~above.any(axis=1))
    np.testing.assert_array_equal(values, np.where(none, c0[-1], c0[above.argmax(axis=1)]))
    inside = (tension > 0.0201) & (tension < 0.0666)
    assert not none[inside].any() and none[tension > 0.0668].all()
    if isinstance(model, Window):  # windows narrower than a pass: found inside it, not missed
        assert np.diff(c0).max() < 0.003 < ONSET_CHUNK * np.diff(c0).min()
    else:
        b = model.boundary(tension[inside])
        assert ((values[inside] >= b - 1e-12) & (values[inside] - b < np.diff(c0).max())).all()


def test_scene_sensitivity_of_a_known_boundary():
    """The mock boundary depends on c0 and tension only: radius and pressure get total indices
    of 0 (exactly: the mock ignores them), for P(omega) and for the onset c0."""
    from budmap.sensitivity import scene_sensitivity

    scene = _scene()
    table = scene_sensitivity(scene, [Boundary("a")], n_probability=2**10, n_onset=2**8)
    idle = table[table["parameter"].isin(["radius_nm", "pressure_pN_per_nm2"])]
    assert np.allclose(idle["total"], 0.0) and np.allclose(idle["first_order"], 0.0)
    onset = table[(table["quantity"] == "onset_c0_per_nm") & (table["parameter"] == "tension_pN_per_nm")]
    assert float(onset["total"].iloc[0]) > 0.99


@pytest.mark.workflow
def test_round_dag_dry_run(tmp_path):
    """A dry run of a smoke-like config whose pressure scene samples adaptively (4 initial, 2
    rounds of 2, two combinations per shard): each round's pick, merge and models are jobs,
    the solve jobs cover the 4 shards, and the last round's table feeds the ordinary merge."""
    repo = copy_repo(tmp_path / "repo")
    config = yaml.safe_load((repo / "config" / "smoke.yaml").read_text())
    config["scenes"]["pressure"]["sampling"] = {"adaptive": {"initial": 4, "rounds": 2, "per_round": 2, "seed": 3}}
    (repo / "config" / "adaptive.yaml").write_text(yaml.safe_dump(config))
    targets = ("results/pressure/figures/adaptive_rounds.png", "results/pressure/metrics/sensitivity.csv")
    done = snakemake(repo, *targets, "-n", "--replace-workflow-config", "--configfile", "config/adaptive.yaml")
    assert done.returncode == 0, done.stderr[-3000:]
    counts = dict(re.findall(r"^(\w+)\s+(\d+)$", done.stdout, flags=re.M))
    assert counts["adaptive_design"] == "1" and counts["adaptive_pick"] == "2"
    assert counts["adaptive_merge"] == "2" and counts["adaptive_train_xgb"] == "2"
    assert counts["solve"] == "4" and counts["merge"] == "1" and "sample" not in counts
    for k in (1, 2):
        assert f"results/pressure/rounds/{k}/samples.parquet" in done.stdout


@pytest.mark.workflow
def test_round_dag_resumes_after_a_killed_round(tmp_path):
    """A run killed in round 1 (round 0 complete: design, shards, merge, models; round 1's picks
    written; its solve jobs not): the rerun's plan for the final sample table redoes nothing of
    round 0 nor round 1's picks, only round 1's shard (shard 2), round 1's merge and models and
    round 2's picks. Empty files stand in for the outputs, so the plan is judged on their presence and
    age alone (--rerun-triggers mtime: without Snakemake's records of a real run, its code and
    params triggers would call every file stale)."""
    import os

    repo = copy_repo(tmp_path / "repo")
    config = yaml.safe_load((repo / "config" / "smoke.yaml").read_text())
    config["scenes"]["pressure"]["sampling"] = {"adaptive": {"initial": 4, "rounds": 2, "per_round": 2, "seed": 3}}
    (repo / "config" / "adaptive.yaml").write_text(yaml.safe_dump(config))
    done_files = [
        "rounds/0/samples.parquet", "shards/0.parquet", "shards/0.folds.parquet", "shards/0.events.parquet",
        "shards/1.parquet", "shards/1.folds.parquet", "shards/1.events.parquet", "rounds/0/dataset.parquet",
        "rounds/0/folds.parquet", "rounds/0/events.parquet",
        *(f"rounds/0/models/{f}" for f in ("xgb.ubj", "xgb.meta.json", "nn_classifier.pt", "nn_classifier.meta.json")),
        "rounds/0/metrics/xgb.json", "rounds/0/metrics/nn_classifier.json",
        "rounds/1/samples.parquet", "rounds/1/candidates.parquet",
    ]
    for i, name in enumerate(done_files):
        path = repo / "results" / "pressure" / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text("")
        os.utime(path, (1e9 + i, 1e9 + i))  # in the order the jobs would have written them
    done = snakemake(repo, "results/pressure/samples.parquet", "-n", "--rerun-triggers", "mtime",
                     "--replace-workflow-config", "--configfile", "config/adaptive.yaml")
    assert done.returncode == 0, done.stderr[-3000:]
    counts = dict(re.findall(r"^(\w+)\s+(\d+)$", done.stdout, flags=re.M))
    assert "adaptive_design" not in counts
    assert counts["adaptive_pick"] == "1" and counts["solve"] == "1"
    assert counts["adaptive_merge"] == "1" and counts["adaptive_train_nn"] == "1"
    assert "results/pressure/rounds/2/samples.parquet" in done.stdout
    assert sorted(set(re.findall(r"wildcards: scene=pressure, shard=(\d+)", done.stdout))) == ["2"]
