"""The physical outcome of every grid point (budmap.outcomes) and the fate past a snap-through
(budmap.folds follows the branch until its neck closes)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from budmap.continuation import sweep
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
    assert traced.resolved_past_snap and traced.end is TraceEnd.PINCH
    assert _outcome_at(traced.records, 0.06)["outcome"] == "closed_neck"
    necks = [min(r["neck_radius_nm"] for r in traced.records if r["converged"] and r["branch_id"] == b
                 and r["label"] == "omega") for b in (1, 2)]
    assert necks[1] < necks[0] < 0.5 * 96.25, necks
    outcomes = {r["outcome"] for r in traced.records if r["primary"]}
    assert outcomes == {"hill", "closed_neck"}
    # every grid point above the fold is closed_neck: the fold is the highest shape
    above = [r for r in traced.records if r["primary"] and r["c0_per_nm"] > traced.folds[0].c0_per_nm]
    assert above and {r["outcome"] for r in above} == {"closed_neck"}


def test_without_following_the_branch_the_fate_is_unknown(snaking):
    """The same trace under the plain fold-passing limits stops with its work budget spent: the
    points above the fold are unresolved, not guessed."""
    _, plain = snaking
    assert not plain.resolved_past_snap and plain.end is TraceEnd.OTHER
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
    assert traced.resolved_past_snap and traced.end is TraceEnd.PINCH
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
