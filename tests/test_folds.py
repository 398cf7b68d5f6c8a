"""Continuation through snap-through folds (budmap.folds)."""

from __future__ import annotations

import numpy as np
import pytest

from budmap.continuation import sweep
from budmap.folds import choose_primary_records, trace_branches
from budmap.helfrich import PSI, X, Y
from budmap.shapes import crosses_itself
from budmap.params import MembraneParams

GRID = np.linspace(0.0, 0.07, 100)


@pytest.fixture(scope="module")
def hysteresis():
    """Tension 0.02 pN/nm, radius 45 nm: the open U folds back near c0 = 0.018 1/nm."""
    params = MembraneParams(radius_nm=45.0, tension_pN_per_nm=0.02)
    return params, sweep(params, GRID, "balanced", follow_folds=False), trace_branches(params, GRID, "balanced")


def test_plain_sweep_stops_at_the_upper_fold(hysteresis):
    """Natural continuation from the flat membrane reaches max |psi| ~ 80-86 deg near c0 = 0.018 and fails."""
    _, plain, _ = hysteresis
    ok = [r for r in plain if r["converged"]]
    last = ok[-1]
    assert 0.016 < last["c0_per_nm"] < 0.019
    assert 75.0 < last["max_psi_deg"] < 90.0
    assert last["label"] == "hill"
    assert not plain[ok[-1]["step"] + 1]["converged"]


def test_traced_branch_passes_both_folds(hysteresis):
    """The U branch folds back (upper fold), the traced branch comes back as an omega bud, and
    sweeping that omega branch down meets a second fold at a lower c0 (hysteresis: U and omega
    coexist between the two folds)."""
    _, plain, traced = hysteresis
    assert len(traced.folds) >= 2
    upper, lower = traced.folds[0], traced.folds[1]
    last_plain = max(r["c0_per_nm"] for r in plain if r["converged"])
    assert last_plain <= upper.c0_per_nm < last_plain + 0.001
    # the U turns past vertical just below its fold (a window about 7e-6 1/nm wide; the accurate
    # preset finds it at the same c0 within 1e-6 1/nm), located as an event on branch 0
    opens = [e for e in traced.events if e["kind"] == "omega_opens" and e["branch_id"] == 0]
    assert opens and 0 < upper.c0_per_nm - opens[0]["c0_per_nm"] < 1e-4
    assert upper.label_after == "omega"
    assert lower.c0_per_nm < upper.c0_per_nm - 0.001
    assert lower.label_after == "omega"
    assert (upper.branch_before, upper.branch_after, lower.branch_after) == (0, 1, 2)
    # labels on each stable branch
    rows = [r for r in traced.records if r["converged"]]
    assert {r["label"] for r in rows if r["branch_id"] == 0 and r["c0_per_nm"] > 0.01} == {"hill"}
    assert {r["label"] for r in rows if r["branch_id"] == 2} == {"omega"}
    # the omega branch goes on above the upper fold, where the plain sweep found nothing
    assert any(r["branch_id"] == 2 and r["c0_per_nm"] > upper.c0_per_nm for r in rows)


def test_every_fold_is_verified(hysteresis):
    """On both sides of each fold the trace holds converged grid solutions, and the c0 of the
    branch turns back there: solutions on the branches before and after lie below the fold's c0
    for an upper fold (above it for a lower fold)."""
    _, _, traced = hysteresis
    rows = [r for r in traced.records if r["converged"]]
    for k, fold in enumerate(traced.folds[:2]):
        before = [r["c0_per_nm"] for r in rows if r["branch_id"] == fold.branch_before]
        after = [r["c0_per_nm"] for r in rows if r["branch_id"] == fold.branch_after]
        assert before and after
        if k == 0:  # upper fold: both sides below it
            assert max(before) <= fold.c0_per_nm + 1e-9 and max(after) <= fold.c0_per_nm + 1e-9
        else:  # lower fold: both sides above it
            assert min(before) >= fold.c0_per_nm - 1e-9 and min(after) >= fold.c0_per_nm - 1e-9


def test_stable_branch_energies_compared_over_the_overlap(hysteresis):
    """Between the folds the U (branch 0) and omega (branch 2) shapes coexist: both energies are
    computed (finite, pN nm) and the lowest-energy policy picks the cheaper one at each point."""
    _, _, traced = hysteresis
    rows = [r for r in traced.records if r["converged"]]
    u = {r["step"]: r for r in rows if r["branch_id"] == 0}
    om = {r["step"]: r for r in rows if r["branch_id"] == 2}
    overlap = sorted(set(u) & set(om))
    assert overlap, "U and omega must coexist on some grid points"
    for s in overlap:
        assert np.isfinite(u[s]["energy_pN_nm"]) and np.isfinite(om[s]["energy_pN_nm"])
        assert u[s]["energy_pN_nm"] != om[s]["energy_pN_nm"]
    # the unstable middle branch (between the folds) is the energy barrier: above both stable ones
    mid = {r["step"]: r for r in rows if r["branch_id"] == 1}
    for s in set(mid) & set(overlap):
        assert mid[s]["energy_pN_nm"] > max(u[s]["energy_pN_nm"], om[s]["energy_pN_nm"])
    assert set(mid) & set(overlap)
    # near the upper fold the closed omega is the cheaper shape
    top = overlap[-1]
    assert om[top]["energy_pN_nm"] < u[top]["energy_pN_nm"]
    # policies: 'first' keeps the U, 'lowest_energy' takes the omega there
    records = [dict(r) for r in traced.records]
    first = {r["step"]: r for r in choose_primary_records(records, "first") if r["primary"]}
    assert first[top]["branch_id"] == 0
    low = {r["step"]: r for r in choose_primary_records(records, "lowest_energy") if r["primary"]}
    assert low[top]["branch_id"] == 2


def test_one_primary_row_per_grid_point(hysteresis):
    _, _, traced = hysteresis
    steps = [r["step"] for r in traced.records if r["primary"]]
    assert sorted(steps) == list(range(GRID.size))


def test_fold_passing_covers_more_grid_points(hysteresis):
    _, plain, traced = hysteresis
    covered_plain = {r["step"] for r in plain if r["converged"]}
    covered = {r["step"] for r in traced.records if r["converged"]}
    assert covered_plain < covered


def test_a_narrowing_neck_is_followed_as_far_as_the_plain_sweep():
    """Pressure scene, r = 25 nm, tension 0.0182 pN/nm, 1.24e-4 pN/nm^2: past c0 = 0.036 1/nm the
    omega's neck narrows and each c0 step needs a finer mesh, which the trace's cheap trial steps
    refuse. Arclength steps creep on without c0 turning back (no fold); the trace hands back to c0
    control after FOLD_SEARCH_STEPS of them, every grid point crossed solved, so it covers every grid
    point the plain sweep covers (it used to give up and lose c0 = 0.0375 1/nm)."""
    params = MembraneParams(radius_nm=25.0, tension_pN_per_nm=0.018206896551724137,
                            pressure_pN_per_nm2=0.00012413793103448277)
    plain = {r["step"] for r in sweep(params, GRID, "balanced", follow_folds=False) if r["converged"]}
    traced = trace_branches(params, GRID, "balanced")
    assert not traced.folds
    covered = {r["step"] for r in traced.records if r["converged"]}
    assert plain <= covered and max(plain) >= 53


def test_label_policy_is_validated():
    with pytest.raises(ValueError, match="cheapest"):
        choose_primary_records([], "cheapest")


def _tangent_angle(x, y):
    return np.unwrap(np.arctan2(np.gradient(y), np.gradient(x)))


@pytest.mark.parametrize(
    "name, t, curve, crosses",
    [
        # prolate cycloid x = t - 2 sin t, y = 1 - 2 cos t on [-pi, pi]: x is odd and y even in t,
        # so the curve crosses itself on x = 0 at t = -+1.8955, the root of t = 2 sin t
        ("looped cycloid", np.linspace(-np.pi, np.pi, 2001), lambda t: (t - 2 * np.sin(t), 1 - 2 * np.cos(t)), True),
        # three quarters of a circle: the tangent turns 270 degrees, the curve never meets itself
        ("3/4 circle", np.linspace(0.0, 1.5 * np.pi, 2001), lambda t: (np.sin(t), 1 - np.cos(t)), False),
        # a half circle: within a half-turn, no test needed
        ("half circle", np.linspace(0.0, np.pi, 2001), lambda t: (np.sin(t), 1 - np.cos(t)), False),
    ],
)
def test_crossing_contours_are_found(name, t, curve, crosses):
    """crosses_itself against curves whose crossings are known in closed form."""
    x, y = curve(t)
    assert crosses_itself(x, y, _tangent_angle(x, y)) is crosses, name


def test_a_branch_ends_where_its_contour_crosses_itself():
    """Rigidity scene, r = 416.875 nm, tension 0.0385 pN/nm, rigidity ratio 0.513 (paper index
    9610): past the upper fold the middle branch winds up (max |psi| above 270 deg) until its
    contour crosses itself. The trace stops there: no accepted shape crosses itself."""
    params = MembraneParams(radius_nm=416.875, tension_pN_per_nm=0.038482758620689665, rigidity_ratio=0.5129310344827587)
    traced = trace_branches(params, GRID, "balanced")
    assert traced.folds and traced.folds[0].kind == "upper"
    messages = {r["message"] for r in traced.records if not r["converged"]}
    assert any("self_crossing" in m for m in messages), messages
    for rec, res in zip(traced.records, traced.results):
        if res is not None and rec["converged"]:
            assert not crosses_itself(res.u[X], res.u[Y], res.u[PSI])


def test_cli_writes_the_folds(tmp_path, capsys):
    """`budmap sweep ... --folds-out` as the README gives it (fold passing is the default): the
    45 nm, 0.02 pN/nm patch's two folds, upper then lower, as Parquet rows; --folds-out with
    --no-follow-folds is refused, naming the flag."""
    import pyarrow.parquet as pq

    from budmap.cli import main

    args = ["sweep", "--radius-nm", "45", "--tension-pN-per-nm", "0.02", "--out", str(tmp_path / "rows.parquet")]
    assert main([*args, "--folds-out", str(tmp_path / "folds.parquet")]) == 0
    folds = pq.read_table(tmp_path / "folds.parquet").to_pandas()
    assert folds["kind"].tolist()[:2] == ["upper", "lower"]
    assert 0.0180 < folds["c0_per_nm"].iloc[0] < 0.0185 and 0.0150 < folds["c0_per_nm"].iloc[1] < 0.0157
    assert (folds["radius_nm"] == 45.0).all()
    assert "upper at c0 = 0.018" in capsys.readouterr().out
    assert main([*args, "--no-follow-folds", "--folds-out", str(tmp_path / "f.parquet")]) == 2
    assert "--folds-out" in capsys.readouterr().err


@pytest.mark.parametrize(
    "params, grid",
    [
        (MembraneParams(radius_nm=45.0, tension_pN_per_nm=0.02), GRID),
        # the smoke run's first pressure combination: its fold pass starts on a grid point, which
        # the first arclength step must not solve again (c0 round-trips through C0 = -R0 c0)
        (MembraneParams(radius_nm=143.75, tension_pN_per_nm=0.01820689655172413, pressure_pN_per_nm2=0.00013448275862068965),
         np.linspace(0.0, 0.07, 10)),
    ],
)
def test_one_row_per_grid_point_and_branch(params, grid):
    traced = trace_branches(params, grid, "balanced")
    keys = [(r["step"], r["branch_id"]) for r in traced.records]
    assert len(keys) == len(set(keys))


def test_failing_steps_stop_where_newton_stalls(monkeypatch):
    """Issue 17's combination (r = 179.375 nm, 0.038483 pN/nm, 6.2e-5 pN/nm^2): natural steps
    fail at each of its three folds. A try stops where its first Jacobian's Newton steps leave
    the step norm^2 above a fraction of its first value (budmap.bvp): 0.5 where a halving follows
    (SolverPreset.newton_stall), 0.8 for the last try before fold passing takes over
    (newton_stall_handover). Counted in solver work (Jacobian evaluations x nodes, deterministic),
    the four failing natural steps cost 3.0, 2.0, 2.0 and 18.4 converged steps (median 545 work);
    with the halving test alone 6.0, 5.0, 9.2 and 18.4; with neither 14.2, 8.0, 12.2 and 18.4 (the
    last fails after the Newton iteration made progress, which neither test stops). The trace is
    otherwise the same: 34 grid points with a shape, 89 shapes, 3 folds, the same outcomes."""
    import budmap.branch as branch
    from budmap.presets import get_preset

    params = MembraneParams(radius_nm=179.375, tension_pN_per_nm=0.038483, pressure_pN_per_nm2=6.2e-05)
    calls, real = [], branch.advance

    def advance(params, preset, history, c0, *args, **kwargs):
        out = real(params, preset, history, c0, *args, **kwargs)
        calls.append((out.result.converged and abs(out.history[-1].c0_per_nm - c0) < 1e-12, out.work))
        return out

    monkeypatch.setattr(branch, "advance", advance)
    runs = {}
    for stalls in ((0.5, 0.8), (0.5, None), (None, None)):
        calls.clear()
        preset = get_preset("balanced", newton_stall=stalls[0], newton_stall_handover=stalls[1])
        traced = trace_branches(params, GRID, preset)
        converged = np.median([w for ok, w in calls if ok])
        runs[stalls] = (np.array([w / converged for ok, w in calls if not ok]), traced)
    (cost, traced), (halving, _), (before, untested) = runs[0.5, 0.8], runs[0.5, None], runs[None, None]
    assert len(cost) == len(halving) == len(before) == 4
    assert np.all(cost <= halving) and np.all(halving <= before) and cost[0] <= before[0] / 2
    # issue 17's target: a failing step at most 5 converged steps' worth (the median of the four)
    assert np.median(cost) <= 5.0 < np.median(halving)
    assert len({r["step"] for r in traced.records if r["converged"]}) == 34
    assert sum(r["converged"] for r in traced.records) == 89 and len(traced.folds) == 3
    assert [r["outcome"] for r in traced.records if r["primary"]] == [r["outcome"] for r in untested.records if r["primary"]]
