"""budmap.bvp: scipy's solve_bvp with a banded linear solve gives scipy's iterates to rounding."""

from __future__ import annotations

from functools import partial

import numpy as np
import pytest
from scipy.integrate import solve_bvp as scipy_solve_bvp

from budmap import helfrich
from budmap.bvp import BandedSystem, solve_bvp
from budmap.helfrich import Problem, flat_state
from budmap.mesh import graded_mesh
from budmap.params import MembraneParams
from budmap.presets import get_preset


def _same(ours, theirs, rtol=1e-9):
    assert ours.status == theirs.status
    assert ours.niter == theirs.niter
    np.testing.assert_array_equal(ours.x, theirs.x)  # the same mesh refinements
    scale = np.max(np.abs(theirs.y), axis=1, keepdims=True) + 1e-300
    np.testing.assert_allclose(ours.y / scale, theirs.y / scale, rtol=0, atol=rtol)


def test_eigenvalue_problem_with_a_parameter():
    """y'' + p y = 0, y(0) = 0, y'(0) = 1, y(pi) = 0: exactly p = 1, y = sin(x).

    The unknown parameter makes the Jacobian's last column dense; the banded system carries
    a copy of p at every node instead."""
    def fun(x, y, p):
        return np.vstack([y[1], -p[0] * y[0]])

    def bc(ya, yb, p):
        return np.array([ya[0], ya[1] - 1.0, yb[0]])

    x = np.linspace(0, np.pi, 11)
    y0 = np.vstack([1.1 * np.sin(x), np.cos(x)])
    ours = solve_bvp(fun, bc, x, y0, p=[1.3], tol=1e-6)
    theirs = scipy_solve_bvp(fun, bc, x, y0, p=[1.3], tol=1e-6)
    _same(ours, theirs)
    assert ours.p[0] == pytest.approx(theirs.p[0], rel=1e-12)
    assert ours.p[0] == pytest.approx(1.0, abs=1e-6)
    np.testing.assert_allclose(ours.sol(x)[0], np.sin(x), atol=1e-5)


def test_coupled_conditions_fall_back_to_superlu():
    """Periodic conditions couple y(a) and y(b): not banded, so SuperLU solves it, as in scipy.
    y'' = -4 y + cos(x), 2 pi periodic: exactly y = cos(x) / 3."""
    def fun(x, y):
        return np.vstack([y[1], -4.0 * y[0] + np.cos(x)])

    def bc(ya, yb):
        return np.array([ya[0] - yb[0], ya[1] - yb[1]])

    x = np.linspace(0, 2 * np.pi, 20)
    ours = solve_bvp(fun, bc, x, np.zeros((2, x.size)), tol=1e-6)
    _same(ours, scipy_solve_bvp(fun, bc, x, np.zeros((2, x.size)), tol=1e-6))
    np.testing.assert_allclose(ours.sol(x)[0], np.cos(x) / 3, atol=1e-5)


def test_singular_jacobian_is_status_2():
    """A condition that fixes nothing (d bc / dy = 0) leaves the system singular: status 2."""
    def fun(x, y):
        return np.zeros_like(y)

    def bc(ya, yb):
        return np.array([0.0 * yb[0]])

    x = np.linspace(0, 1, 5)
    assert solve_bvp(fun, bc, x, np.ones((1, 5))).status == 2
    assert scipy_solve_bvp(fun, bc, x, np.ones((1, 5))).status == 2


def _bratu(lam):
    """y'' + lam exp(y) = 0, y(0) = y(1) = 0 (Bratu): two solutions for lam below
    lam_c = 3.5138 (a fold in lam), none above it."""
    jacobians = [0]

    def fun(x, y):
        return np.vstack([y[1], -lam * np.exp(y[0])])

    def fun_jac(x, y):
        jacobians[0] += 1
        J = np.zeros((2, 2, x.size))
        J[0, 1] = 1.0
        J[1, 0] = -lam * np.exp(y[0])
        return J

    def bc(ya, yb):
        return np.array([ya[0], yb[0]])

    return fun, fun_jac, bc, jacobians


def test_stall_stops_a_newton_iteration_past_the_fold_and_changes_nothing_below():
    """Past Bratu's fold (lam = 6 > lam_c) no solution exists: from y = 0 the Newton steps on the
    first Jacobian do not shrink, and with stall=0.5 the try ends there (status 4) after one
    Jacobian instead of four (each evaluates fun_jac twice: at the nodes and the midpoints).
    Below the fold (lam = 1) stall changes nothing: the same iterates as scipy's solve_bvp, and
    the lower solution, y'(0) = 0.5494 (y(1/2) = 0.1405)."""
    x = np.linspace(0.0, 1.0, 11)
    guess = np.zeros((2, x.size))
    fun, fun_jac, bc, jacobians = _bratu(6.0)
    plain = solve_bvp(fun, bc, x, guess, fun_jac=fun_jac, max_nodes=30)
    spent = jacobians[0]
    jacobians[0] = 0
    stalled = solve_bvp(fun, bc, x, guess, fun_jac=fun_jac, max_nodes=30, stall=0.5)
    assert plain.status == 1 and stalled.status == 4 and not stalled.success
    assert (jacobians[0], spent) == (2, 8)

    fun, fun_jac, bc, _ = _bratu(1.0)
    ours = solve_bvp(fun, bc, x, guess, fun_jac=fun_jac, tol=1e-6, stall=0.5)
    _same(ours, scipy_solve_bvp(fun, bc, x, guess, fun_jac=fun_jac, tol=1e-6))
    assert ours.sol(0.5)[0] == pytest.approx(0.1405, abs=2e-4)
    assert ours.sol(0.0)[1] == pytest.approx(0.5494, abs=2e-4)


@pytest.mark.parametrize("params", [
    MembraneParams(radius_nm=150, tension_pN_per_nm=0.02, c0_per_nm=0.005),
    MembraneParams(radius_nm=60, tension_pN_per_nm=0.1, pressure_pN_per_nm2=2e-4, rigidity_ratio=0.5,
                   c0_per_nm=0.01, gaussian_modulus_step=0.3),
])
def test_helfrich_shape_matches_scipy(params):
    """A membrane shape from the flat guess, analytic Jacobians: the same mesh, niter and shape."""
    pre = get_preset("balanced")
    prob = Problem(params.dimensionless(), eps=pre.eps)
    a = graded_mesh(prob, pre.n_bulk, pre.edge_spacing, pre.edge_halfwidth, pre.pole_nodes)
    args = (partial(helfrich.rhs, prob), partial(helfrich.bc, prob), a, flat_state(prob, a))
    kw = dict(fun_jac=partial(helfrich.jac, prob), bc_jac=partial(helfrich.bc_jac, prob), tol=pre.tol,
              bc_tol=pre.bc_tol, max_nodes=pre.max_nodes)
    ours = solve_bvp(*args, **kw)
    assert ours.status == 0
    _same(ours, scipy_solve_bvp(*args, **kw), rtol=1e-8)


def test_banded_system_solves_the_dense_system():
    """The banded layout (conditions at a first, parameter copies at every node) is the same
    linear system: its solution equals numpy's dense solve of scipy's Jacobian."""
    from scipy.integrate._bvp import compute_jac_indices, construct_global_jac

    from budmap.bvp import _collocation_blocks

    rng = np.random.default_rng(1)
    n, m, k = 3, 7, 2
    h = rng.uniform(0.1, 0.3, m - 1)
    df_dy, df_dy_mid = rng.normal(size=(n, n, m)), rng.normal(size=(n, n, m - 1))
    df_dp, df_dp_mid = rng.normal(size=(n, k, m)), rng.normal(size=(n, k, m - 1))
    at_a = np.array([True, False, True, False, False])  # 2 conditions at a, 3 at b (one on p only)
    dya = rng.normal(size=(n + k, n)) * at_a[:, None]
    dyb = rng.normal(size=(n + k, n)) * ~at_a[:, None]
    dyb[4] = 0.0
    dp = rng.normal(size=(n + k, k))
    J = construct_global_jac(n, m, k, *compute_jac_indices(n, m, k), h, df_dy, df_dy_mid, df_dp,
                             df_dp_mid.copy(), dya, dyb, dp).toarray()  # scipy updates df_dp_middle in place
    res = rng.normal(size=n * m + k)
    system = BandedSystem(n, m, k, at_a)
    d0, d1, dphi_dp = _collocation_blocks(h, df_dy, df_dy_mid, df_dp, df_dp_mid)
    step = system.solve(system.factor(d0, d1, dphi_dp, dya, dyb, dp), res)
    np.testing.assert_allclose(step, np.linalg.solve(J, res), rtol=1e-9, atol=1e-12)
