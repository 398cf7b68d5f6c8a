"""The branch first, the grid second (budmap.branch, budmap.events): a combination's branches are
traced in their own steps, its events located on them, and any grid read off the result."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from budmap.events import boundaries
from budmap.folds import event_summary, trace_branches
from budmap.params import MembraneParams
from budmap.presets import get_preset
from budmap.scan import branch_report
from budmap.shapes import max_tangent_angle_deg
from budmap.steps import Point, advance, problem_at

GRID = np.linspace(0.0, 0.07, 100)


def _events(traced, kind):
    return [e for e in traced.events if e["kind"] == kind]


def test_a_window_narrower_than_the_grid_step_is_found():
    """r = 900 nm, 0.0008 pN/nm, no pressure, rigidity 1 (the issue's case): the branch from the
    flat membrane turns past vertical at c0 near 0.00297 1/nm and folds back at 0.00325, where the
    open shapes end. The window is 2.8e-4 1/nm wide, less than half the README grid's step
    (7.07e-4): no grid point lies in it, so every grid point is a hill or has no shape, yet the
    events hold the window, and the report says the grid steps over it. Read off a 400-point grid
    over 0-0.0036 1/nm, the first omega grid point lies within one of its steps above the onset."""
    params = MembraneParams(radius_nm=900.0, tension_pN_per_nm=0.0008)
    traced = trace_branches(params, GRID, "balanced")
    (onset,), (end,) = _events(traced, "onset"), _events(traced, "end")
    assert onset["how"] == "smooth" and 0.00295 < onset["c0_per_nm"] < 0.00300
    # (past the snap-through the branches' fate is not followed to the end within the budget: the
    # shapes end there, but whether the neck closes is unresolved, and said so)
    assert end["how"] in ("closed_neck", "unresolved") and 0.00320 < end["c0_per_nm"] < 0.00330
    assert onset["tolerance_c0_r"] <= 1e-4 and onset["max_psi_deg"] > 90.0 and onset["neck_radius_nm"] > 0
    assert not any((onset["c0_per_nm"] <= GRID) & (GRID <= end["c0_per_nm"]))
    assert "omega" not in {r["outcome"] for r in traced.records if r["primary"]}
    lines = branch_report(traced, GRID, event_summary(params, "balanced"))
    assert any(line.startswith("omega window: from c0 = ") and "steps over it" in line for line in lines), lines
    fine = np.linspace(0.0, 0.0036, 400)
    rows = [r for r in trace_branches(params, fine, "balanced").records if r["primary"]]
    first = min(r["c0_per_nm"] for r in rows if r["outcome"] == "omega")
    assert onset["c0_per_nm"] <= first <= onset["c0_per_nm"] + (fine[1] - fine[0])


def test_adding_grid_points_changes_no_outcome():
    """r = 45 nm, 0.02 pN/nm (the issue: 71 of 100 shared points changed between the 100- and the
    199-point grid, unresolved on one and closed_neck on the other). The trace does not know the
    grid: the shared points' rows and every event are the same on both."""
    params = MembraneParams(radius_nm=45.0, tension_pN_per_nm=0.02)
    coarse, fine = (trace_branches(params, np.linspace(0.0, 0.07, n), "balanced") for n in (100, 199))

    def primary(traced):
        return pd.DataFrame([r for r in traced.records if r["primary"]]).sort_values("step")

    a, b = primary(coarse), primary(fine)
    assert a["outcome"].tolist() == b["outcome"].iloc[::2].tolist()
    np.testing.assert_array_equal(a["height_nm"].to_numpy(), b["height_nm"].iloc[::2].to_numpy())
    assert pd.DataFrame(coarse.events).equals(pd.DataFrame(fine.events))
    assert "unresolved" not in set(a["outcome"])


def test_one_fold_is_reported_once():
    """r = 60 nm, 0.05 pN/nm, 1e-4 pN/nm^2 on 226 points over 0-0.0225 1/nm (the issue: balanced
    reported three folds there, two of them the same fold, 0.021831 and 0.02183, and ended
    unresolved; accurate found two and closed_neck). Traced in its own steps: an upper fold and a
    lower one, each once, and the neck closes past them, on this grid and on the README's, with
    either preset."""
    params = MembraneParams(radius_nm=60.0, tension_pN_per_nm=0.05, pressure_pN_per_nm2=1e-4)
    for grid, preset in ((np.linspace(0.0, 0.0225, 226), "balanced"), (GRID, "balanced"),
                         (np.linspace(0.0, 0.0225, 226), "accurate")):
        traced = trace_branches(params, grid, preset)
        assert [f.kind for f in traced.folds] == ["upper", "lower"], (preset, traced.folds)
        assert _events(traced, "end")[0]["how"] == "closed_neck"
        assert 0.0215 < traced.folds[0].c0_per_nm < 0.0221


def test_an_event_lies_within_its_tolerance_of_a_bisection():
    """r = 200 nm, 0.05 pN/nm: the omega opens on the branch from the flat membrane near c0 =
    0.0242 1/nm. The test bisects it itself: from the traced shapes either side of 90 deg, natural
    continuation (budmap.steps.advance) to the midpoint, max |psi| read as the labels read it,
    30 halvings. The located event lies within its stated tolerance of the bisection's."""
    params = MembraneParams(radius_nm=200.0, tension_pN_per_nm=0.05)
    preset = get_preset("balanced")
    traced = trace_branches(params, GRID, preset)
    (event,) = [e for e in _events(traced, "omega_opens") if e["branch_id"] == 0]
    pts = traced.family.branch(0)
    below = max((p for p in pts if p.max_psi_deg < 90.0), key=lambda p: p.c0_per_nm)
    above = min((p for p in pts if p.max_psi_deg > 90.0 and p.c0_per_nm > below.c0_per_nm), key=lambda p: p.c0_per_nm)
    lo, hi = Point(below.c0_per_nm, below.result), Point(above.c0_per_nm, above.result)
    for _ in range(30):
        mid = 0.5 * (lo.c0_per_nm + hi.c0_per_nm)
        res = advance(params, preset, [lo], mid, np.inf).result
        assert res.converged
        psi = max_tangent_angle_deg(problem_at(params, mid, preset), res.sol, res.a)
        lo, hi = (Point(mid, res), hi) if psi < 90.0 else (lo, Point(mid, res))
    bisected = 0.5 * (lo.c0_per_nm + hi.c0_per_nm)
    assert abs(event["c0_per_nm"] - bisected) * params.radius_nm <= event["tolerance_c0_r"] + 1e-9
    assert event["tolerance_c0_r"] <= 1e-4


@pytest.mark.parametrize("pressure", [0.0, 3e-4])
def test_the_boundary_of_each_combination(pressure):
    """budmap.events.boundaries pivots the events to one row per combination: r = 200 nm at 0.05
    pN/nm, no pressure, over 0-0.028 1/nm has its onset (smooth, c0 r near 4.85) and open shapes up
    to the range's top (the end censored there, how "range"); at 0.02 pN/nm with 3e-4 pN/nm^2, 1.5 times the
    Laplace bound 2 tension / r = 2e-4, there is no shape at all: no onset, the end no_equilibrium
    at c0 = 0."""
    tension = 0.05 if pressure == 0.0 else 0.02
    params = MembraneParams(radius_nm=200.0, tension_pN_per_nm=tension, pressure_pN_per_nm2=pressure)
    traced = trace_branches(params, np.linspace(0.0, 0.028, 15), "balanced")
    frame = pd.DataFrame([{**params.as_dict(), "combo_id": 0, **e} for e in traced.events])
    (row,) = boundaries(frame).to_dict("records")
    if pressure == 0.0:
        assert row["onset_how"] == "smooth" and 4.8 < row["onset_c0_r"] < 4.9
        assert row["end_how"] == "range" and row["end_c0_r"] == pytest.approx(0.028 * 200.0)
    else:
        assert row["onset_how"] == "none" and np.isnan(row["onset_c0_r"])
        assert row["end_how"] == "no_equilibrium" and row["end_c0_r"] == 0.0


@pytest.mark.parametrize("radius_nm, tension_pN_per_nm, rigidity_ratio", [
    (25.0, 0.094241, 1.094828),  # the branch from the flat membrane folds below vertical: a snap-through
    (60.625, 0.018207, 1.211207),  # it passes vertical just below its fold
])  # fmt: skip
def test_a_flat_start_has_its_onset_where_the_window_opens(radius_nm, tension_pN_per_nm, rigidity_ratio):
    """Two default-run combinations (rigidity scene) whose trace once reported its onset
    `at_start`, at c0 = 0, on the flat membrane: the unstable branch's downward crossing of 90
    degrees, met in the arclength step that found the fold, was read as branch 0's, so the window
    looked open from the start. The shape at c0 = 0 is flat (max |psi| = 0), so the onset lies
    where a window opens, at c0 r > 0.8 here, and its shape is an omega."""
    params = MembraneParams(radius_nm=radius_nm, tension_pN_per_nm=tension_pN_per_nm, rigidity_ratio=rigidity_ratio)
    traced = trace_branches(params, GRID, "balanced")
    (onset,) = _events(traced, "onset")
    assert onset["how"] in ("smooth", "snap_through") and onset["c0_r"] > 0.8, onset
    assert onset["max_psi_deg"] >= 90.0 - 1.0, onset  # located to 1e-4 in c0 r: psi within a degree
    flat = min((r for r in traced.records if r["primary"]), key=lambda r: r["c0_per_nm"])
    assert flat["c0_per_nm"] == 0.0 and flat["outcome"] == "hill"
