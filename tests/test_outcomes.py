"""The physical outcome of every grid point (budmap.outcomes) and the fate past a snap-through
(budmap.folds follows the branch until its neck closes)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from budmap.continuation import sweep
from budmap.branch import NECK_CLOSING_FRACTION, NECK_SAFETY, NECK_WINDOW, neck_closing
from budmap.folds import trace_branches
from budmap.outcomes import OUTCOMES, TraceEnd, assign_outcomes, grid_outcomes
from budmap.params import MembraneParams

GRID = np.linspace(0.0, 0.07, 100)
C0 = [0.0, 0.01, 0.02, 0.03, 0.04]


@pytest.mark.parametrize(
    "labels, end, expected",
    [
        # shapes keep their label; above the highest shape, a closed neck when the trace ended in one
        (["hill", "hill", "omega", None, None], TraceEnd.SELF_CONTACT,
         ["hill", "hill", "omega", "closed_neck", "closed_neck"]),
        (["hill", "hill", None, None, None], TraceEnd.PINCH, ["hill", "hill", "closed_neck", "closed_neck", "closed_neck"]),
        # a gap below the highest shape is a numerical failure, whatever the end
        (["hill", None, "omega", None, None], TraceEnd.SELF_CONTACT,
         ["hill", "unresolved", "omega", "closed_neck", "closed_neck"]),
        # the trace stopped for want of work or folds: nothing is known above its last shape
        (["hill", "hill", None, None, None], TraceEnd.OTHER, ["hill", "hill", "unresolved", "unresolved", "unresolved"]),
        ([None] * 5, TraceEnd.LAPLACE, ["no_equilibrium"] * 5),
        ([None] * 5, TraceEnd.NO_START, ["unresolved"] * 5),
        (["hill"] * 5, TraceEnd.GRID, ["hill"] * 5),
    ],
)
def test_the_outcome_rule(labels, end, expected):
    assert grid_outcomes(C0, labels, end) == expected


def test_the_outcome_rule_refuses_bad_input():
    with pytest.raises(ValueError, match="label must be one of"):
        grid_outcomes(C0, ["U", None, None, None, None], TraceEnd.GRID)
    with pytest.raises(ValueError, match="Laplace"):
        grid_outcomes(C0, ["hill", None, None, None, None], TraceEnd.LAPLACE)
    with pytest.raises(ValueError):
        grid_outcomes(C0, ["hill"], TraceEnd.GRID)


def test_extra_branch_rows_keep_their_own_label():
    """The primary row of a grid point carries the grid point's outcome; a shape on another
    branch at the same grid point keeps its own label (it is a shape, whatever labels the point)."""
    recs = [
        {"step": 0, "c0_per_nm": 0.0, "primary": True, "converged": True, "label": "hill"},
        {"step": 0, "c0_per_nm": 0.0, "primary": False, "converged": True, "label": "omega"},
        {"step": 1, "c0_per_nm": 0.01, "primary": True, "converged": False, "label": None},
    ]
    assign_outcomes(recs, TraceEnd.SELF_CONTACT)
    assert [r["outcome"] for r in recs] == ["hill", "omega", "closed_neck"]


def _outcome_at(records, c0):
    step = int(np.argmin(np.abs(GRID - c0)))
    (row,) = [r for r in records if r["primary"] and r["step"] == step]
    return row


@pytest.fixture(scope="module")
def snaking():
    """r = 96.25 nm, 0.02 pN/nm, rigidity 1 (budmap predict answered omega at c0 = 0.06 with
    no solver behind it): the hill branch folds at c0 = 0.01414 1/nm; past the fold the branch
    snakes down in c0 with its neck narrowing until the mesh must grow past PINCH_GROWTH."""
    params = MembraneParams(radius_nm=96.25, tension_pN_per_nm=0.02, rigidity_ratio=1.0)
    return trace_branches(params, GRID, "balanced"), trace_branches(params, GRID, "balanced", resolve=False)


def test_past_the_snap_through_the_neck_closes(snaking):
    """Followed on past the snap-through, the trace ends in a pinching neck, so c0 = 0.06 has a
    known outcome: closed_neck. The neck narrows from branch to branch (nm, narrowest on each)."""
    traced, _ = snaking
    assert traced.folds[0].kind == "upper" and 0.0140 < traced.folds[0].c0_per_nm < 0.0143
    assert traced.followed_on and traced.end is TraceEnd.PINCH
    assert _outcome_at(traced.records, 0.06)["outcome"] == "closed_neck"
    necks = [min(r["neck_radius_nm"] for r in traced.records if r["converged"] and r["branch_id"] == b
                 and r["label"] == "omega") for b in (1, 2)]
    assert necks[1] < necks[0] < 0.5 * 96.25, necks
    outcomes = {r["outcome"] for r in traced.records if r["primary"]}
    assert outcomes == {"hill", "closed_neck"}
    # every grid point above the fold is closed_neck: the fold is the highest shape
    above = [r for r in traced.records if r["primary"] and r["c0_per_nm"] > traced.folds[0].c0_per_nm]
    assert above and {r["outcome"] for r in above} == {"closed_neck"}


@pytest.mark.parametrize(
    "c0, neck, target, closing",
    [
        # the neck halves at every step while c0 creeps: the secant reaches zero neck within
        # |0.0002 - 0| / (4 - 1) * 1 = 6.7e-5 1/nm of the last c0; ten times that, 6.7e-4,
        # is short of the target grid point 0.001 1/nm higher up
        ([0.0, 0.0001, 0.0002], [4.0, 2.0, 1.0], 0.0012, True),
        # ... but not of one 5e-4 higher up
        ([0.0, 0.0001, 0.0002], [4.0, 2.0, 1.0], 0.0007, False),
        # the neck narrows while c0 runs on: 0.004 / 2 * 8 = 0.016 1/nm still to go
        ([0.010, 0.012, 0.014], [10.0, 9.0, 8.0], 0.03, False),
        # the neck widens at one step (a fold or a turn of the snake): not a closing neck
        ([0.0, 0.0001, 0.0002], [4.0, 4.5, 1.0], 0.01, False),
        # no neck (a hill) in the window, or too few shapes
        ([0.0, 0.0001, 0.0002], [np.nan, 2.0, 1.0], 0.01, False),
        ([0.0, 0.0001], [2.0, 1.0], 0.01, False),
        # only the last NECK_WINDOW shapes count: the widening long before is forgotten
        ([0.0, 0.0, 0.0, 0.0001, 0.0002], [1.0, 9.0, 4.0, 2.0, 1.0], 0.01, True),
        # c0 stands still (as at a fold), the neck is of the bud's size (20 nm of a 50 nm patch)
        ([0.0, 0.00001, 0.00001], [30.0, 25.0, 20.0], 0.01, False),
        # the same below a fifth of the patch radius (9 nm of 50 nm)
        ([0.0, 0.00001, 0.00001], [11.0, 10.0, 9.0], 0.01, True),
        # ... unless the branch is next to the target already
        ([0.0, 0.00001, 0.00001], [11.0, 10.0, 9.0], 0.00001, False),
    ],
)
def test_neck_closing_criterion(c0, neck, target, closing):
    assert (NECK_WINDOW, NECK_CLOSING_FRACTION, NECK_SAFETY) == (3, 0.2, 10.0)
    assert neck_closing(c0, neck, target, radius_nm=50.0) is closing


def test_a_neck_closing_at_standing_c0_ends_the_trace():
    """r = 179.375 nm, 0.038483 pN/nm, 6.2e-5 pN/nm^2 (issue 17's combination): past two upper
    folds the branch runs down towards c0 = 0.007 1/nm, 24 grid steps below the highest shape,
    its neck narrowing from 19 to 17 nm while c0 moves by 1.4e-4 1/nm. The trace ends there as a
    closing neck (instead of following the creeping branch until the mesh grows 3x: 13.6 against
    4.1 CPU s): every grid point above the highest shape is closed_neck, none unresolved."""
    params = MembraneParams(radius_nm=179.375, tension_pN_per_nm=0.038483, pressure_pN_per_nm2=6.2e-05)
    traced = trace_branches(params, GRID, "balanced")
    assert traced.end is TraceEnd.PINCH
    failed = [r for r in traced.records if not r["converged"]]
    assert failed and all("the neck closes" in r["message"] for r in failed)
    outcomes = [r["outcome"] for r in traced.records if r["primary"]]
    assert "unresolved" not in outcomes and "closed_neck" in outcomes
    assert traced.folds[0].kind == "upper"
    top = max(r["c0_per_nm"] for r in traced.records if r["converged"])
    assert {r["outcome"] for r in traced.records if r["primary"] and r["c0_per_nm"] > top} == {"closed_neck"}


def test_a_neck_narrowing_without_a_fold_is_followed_on():
    """Pressure scene, r = 120 nm, tension 0.003 pN/nm, 4.14e-5 pN/nm^2: natural continuation fails
    after c0 = 0.00707 1/nm and arclength steps find no turning point: the neck narrows from 99 nm
    at nearly standing c0. That used to end with the work budget spent and 89 grid points
    unresolved; followed on, the neck closes and the points above the last shape are closed_neck."""
    params = MembraneParams(radius_nm=120.0, tension_pN_per_nm=0.003, pressure_pN_per_nm2=4.137931034482758e-05)
    traced = trace_branches(params, GRID, "balanced")
    assert traced.followed_on and not traced.folds and traced.end is TraceEnd.PINCH
    outcomes = [r["outcome"] for r in traced.records if r["primary"]]
    assert "unresolved" not in outcomes and outcomes.count("closed_neck") > 80


def test_without_following_the_branch_the_fate_is_unknown(snaking):
    """The same trace under the plain fold-passing limits stops with its work budget spent: the
    points above the fold are unresolved, not guessed."""
    _, plain = snaking
    assert not plain.followed_on and plain.end is TraceEnd.OTHER
    assert _outcome_at(plain.records, 0.06)["outcome"] == "unresolved"


def test_a_branch_back_above_the_fold_is_followed_on_to_its_fate():
    """Rigidity scene, r = 25 nm, tension 0.0182 pN/nm, rigidity ratio 0.474 (paper index
    3699): the omega branch comes back above the upper fold and its natural continuation fails a
    few grid points higher, after two folds. Its fate above is not yet known there, so the
    trace is followed on until the neck pinches: no grid point is left unresolved."""
    params = MembraneParams(radius_nm=25.0, tension_pN_per_nm=0.01820689655172413, rigidity_ratio=0.4741379310344828)
    traced = trace_branches(params, GRID, "balanced")
    upper = traced.folds[0]
    assert upper.kind == "upper"
    omega_above = [r for r in traced.records if r["converged"] and r["label"] == "omega" and r["c0_per_nm"] > upper.c0_per_nm]
    assert omega_above, "the omega branch comes back above the fold"
    assert traced.followed_on and traced.end is TraceEnd.PINCH
    outcomes = [r["outcome"] for r in traced.records if r["primary"]]
    assert "unresolved" not in outcomes
    top = max(r["c0_per_nm"] for r in omega_above)
    assert {r["outcome"] for r in traced.records if r["primary"] and r["c0_per_nm"] > top} == {"closed_neck"}


def test_self_contact_is_a_closed_neck_above_the_fold():
    """Rigidity scene, r = 416.875 nm, tension 0.0385 pN/nm, rigidity ratio 0.513 (paper index
    9610): past the upper fold the middle branch winds up until its contour crosses itself. Every
    grid point above the fold is closed_neck; those below keep their shapes' labels."""
    params = MembraneParams(radius_nm=416.875, tension_pN_per_nm=0.038482758620689665, rigidity_ratio=0.5129310344827587)
    traced = trace_branches(params, GRID, "balanced")
    assert traced.end is TraceEnd.SELF_CONTACT
    fold = traced.folds[0]
    assert fold.kind == "upper"
    for r in traced.records:
        if r["primary"]:
            if r["c0_per_nm"] > fold.c0_per_nm:
                assert r["outcome"] == "closed_neck" and not r["converged"]
            else:
                assert r["outcome"] == r["label"] in ("hill", "omega")


@pytest.mark.parametrize("follow_folds", [True, False])
def test_past_the_laplace_bound_there_is_no_equilibrium(follow_folds):
    """Above p = 2 tension / r no shape exists (tests/test_solver_physics.py): every grid point of
    the combination is no_equilibrium, with and without fold passing."""
    base = MembraneParams(radius_nm=500, tension_pN_per_nm=0.0334)
    params = replace(base, pressure_pN_per_nm2=1.05 * base.laplace_pressure_pN_per_nm2)
    records = sweep(params, GRID[:5], "balanced", follow_folds=follow_folds)
    assert {r["outcome"] for r in records} == {"no_equilibrium"}


def test_a_plain_sweep_does_not_guess_past_its_first_failure():
    """Without fold passing the 45 nm, 0.02 pN/nm sweep stops at its fold (a max_nodes failure,
    not a self-contact): the grid points above are unresolved, every record has an outcome."""
    records = sweep(MembraneParams(radius_nm=45.0, tension_pN_per_nm=0.02), GRID, "balanced", follow_folds=False)
    assert all(r["outcome"] in OUTCOMES for r in records)
    last = max(r["c0_per_nm"] for r in records if r["converged"])
    assert {r["outcome"] for r in records if r["c0_per_nm"] > last} == {"unresolved"}
