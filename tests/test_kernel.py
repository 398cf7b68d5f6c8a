"""The compiled backend (budmap.kernel) against the numpy one (budmap.bvp): the same iterates.

The kernel is budmap.bvp's algorithm in compiled loops, its formulas in the numpy path's order,
numpy's own tanh, log10 and power, and LAPACK's banded LU and solves as scipy calls them; so the
iterates agree to rounding, here bitwise. The tests ask for the brief's 1e-9 (relative, per
component) on states and parameters and for exact equality of everything a decision reads:
status, Newton solves, meshes, the solver work that budgets fold passing, records' outcomes.
"""

from __future__ import annotations

import json
import subprocess
import sys
from functools import partial

import numpy as np
import pytest
from scipy.linalg import lapack

from budmap import compiled, helfrich
from budmap.arclength import ArcPoint, WEIGHTS, solve_arclength
from budmap.bvp import solve_bvp
from budmap.continuation import trace
from budmap.folds import trace_branches
from budmap.helfrich import Problem, flat_state
from budmap.mesh import check_points, graded_mesh
from budmap.params import MembraneParams
from budmap.presets import get_preset
from budmap.solve import check_residual, solve_shape
from budmap.steps import problem_at
from workflow_helpers import ROOT, run_env

RTOL = 1e-9


def _close(a, b, rtol=RTOL):
    """Every component within rtol of its own scale (states differ by orders of magnitude)."""
    a, b = np.atleast_2d(a), np.atleast_2d(b)
    scale = np.max(np.abs(a), axis=1, keepdims=True) + 1e-300
    np.testing.assert_allclose(a / scale, b / scale, rtol=0, atol=rtol)


PROBLEMS = [
    MembraneParams(radius_nm=150, tension_pN_per_nm=0.02, c0_per_nm=0.005),
    MembraneParams(radius_nm=60, tension_pN_per_nm=0.1, pressure_pN_per_nm2=2e-4, rigidity_ratio=0.5,
                   c0_per_nm=0.01, gaussian_modulus_step=0.3),
    MembraneParams(radius_nm=476.25, tension_pN_per_nm=0.104, pressure_pN_per_nm2=3.1e-5, c0_per_nm=0.02),
]


@pytest.mark.parametrize("analytic", [True, False], ids=["analytic", "finite-differences"])
@pytest.mark.parametrize("params", PROBLEMS, ids=["plain", "every-term", "large-patch"])
def test_natural_solve_agrees_with_numpy(params, analytic):
    """One solve_bvp from the flat guess (several Newton iterations and mesh refinements): the
    same status, Newton solves, mesh and Jacobian points, states and slopes within 1e-9."""
    pre = get_preset("balanced")
    prob = Problem(params.dimensionless(), eps=pre.eps)
    a = graded_mesh(prob, pre.n_bulk, pre.edge_spacing, pre.edge_halfwidth, pre.pole_nodes)
    u = flat_state(prob, a)
    jac_points = [0]

    def fun_jac(x, y):
        jac_points[0] += x.size
        return helfrich.jac(prob, x, y)

    kw = dict(tol=pre.tol, bc_tol=pre.bc_tol, max_nodes=pre.max_nodes)
    if analytic:
        kw.update(fun_jac=fun_jac, bc_jac=partial(helfrich.bc_jac, prob))
    ref = solve_bvp(partial(helfrich.rhs, prob), partial(helfrich.bc, prob), a, u, **kw)
    res, work = compiled.solve_shape_bvp(prob, a, u, pre.tol, pre.bc_tol, pre.max_nodes, None, analytic, None)
    assert (res.status, res.niter) == (ref.status, ref.niter) and ref.status == 0
    assert ref.niter > 1  # the mesh was refined: the driver's decisions agree, not only one Newton solve
    np.testing.assert_array_equal(res.x, ref.x)
    assert work == jac_points[0]
    _close(res.y, ref.y)
    _close(res.yp, ref.yp)
    _close(res.rms_residuals, ref.rms_residuals)
    pts = np.linspace(0.0, prob.d.a_max, 501)
    _close(res.sol(pts), ref.sol(pts))
    _close(res.sol(pts, 1), ref.sol(pts, 1))


def test_check_agrees_with_numpy():
    """The a-posteriori check: the same points (budmap.mesh.check_points) and residuals."""
    pre = get_preset("balanced")
    prob = Problem(PROBLEMS[1].dimensionless(), eps=pre.eps)
    a = graded_mesh(prob, pre.n_bulk, pre.edge_spacing, pre.edge_halfwidth, pre.pole_nodes)
    res = solve_shape(prob, a, flat_state(prob, a), get_preset("balanced", backend="numpy"))
    assert res.converged
    worst, pts, r = check_residual(prob, res.sol, res.a)
    worst_c, pts_c, r_c = check_residual(prob, res.sol, res.a, backend="compiled")
    np.testing.assert_array_equal(pts_c, check_points(prob, res.a))
    np.testing.assert_array_equal(pts_c, pts)
    np.testing.assert_allclose(r_c, r, rtol=RTOL, atol=0)
    assert worst_c == pytest.approx(worst, rel=RTOL)


def _fold_points(backend: str):
    """The two shapes before the first failed c0 step of the 45 nm patch (tension 0.02 pN/nm):
    the last natural-continuation shapes below its first fold, where the arclength steps start."""
    params = MembraneParams(radius_nm=45.0, tension_pN_per_nm=0.02)
    grid = np.linspace(0.0, 0.07, 100)
    rows = [(rec, res) for rec, res in trace(params, grid, get_preset("balanced", backend=backend)) if res and res.converged]
    (r0, s0), (r1, s1) = rows[-2:]
    return params, [ArcPoint(-20.0 * r["c0_per_nm"], s) for r, s in ((r0, s0), (r1, s1))]


def test_arclength_step_near_a_fold_agrees_with_numpy():
    """Pseudo-arclength steps from the last shapes below a fold (the extended problem: 7 states,
    C0 unknown, the constraint's interpolants passed to the kernel as coefficients): the same
    status, mesh and work, C0 and shape within 1e-9, on three arc lengths (one per side of the
    fold's turning and one too long)."""
    params, pts = _fold_points("numpy")
    prob = problem_at(params, 0.0, get_preset("balanced"))
    for ds in (0.02, 0.1, 0.5):
        out = {}
        for backend in ("numpy", "compiled"):
            res, C0 = solve_arclength(prob, pts[0], pts[1], ds, get_preset("balanced", backend=backend), np.inf)
            out[backend] = (res, C0)
        (a, Ca), (b, Cb) = out["numpy"], out["compiled"]
        assert (a.status, a.work, a.n_nodes) == (b.status, b.work, b.n_nodes), ds
        assert Cb == pytest.approx(Ca, rel=RTOL)
        if a.converged:
            _close(b.u, a.u)
            assert b.residual == pytest.approx(a.residual, rel=RTOL)
            x = np.linspace(0.0, prob.d.a_max, 301)
            _close(b.sol(x), a.sol(x))
            _close(b.sol(x, 1), a.sol(x, 1))


def test_a_trace_through_folds_agrees_with_numpy():
    """budmap.folds.trace_branches on the 45 nm patch (folds, arclength steps, branches): the
    same records (status, nodes, branch, outcome, label), folds, work and end; heights, necks
    and profiles within 1e-6 nm."""
    params = MembraneParams(radius_nm=45.0, tension_pN_per_nm=0.02)
    grid = np.linspace(0.0, 0.07, 60)
    a, b = (trace_branches(params, grid, get_preset("balanced", backend=be)) for be in ("numpy", "compiled"))
    assert a.folds and len(a.records) > grid.size  # folds were passed: arclength steps ran
    assert [f.kind for f in a.folds] == [f.kind for f in b.folds]
    assert (a.work_sweep, a.work_folds, a.end) == (b.work_sweep, b.work_folds, b.end)
    keys = ("step", "branch_id", "status", "n_nodes", "outcome", "label", "primary")
    assert [[r[k] for k in keys] for r in a.records] == [[r[k] for k in keys] for r in b.records]
    for ra, rb in zip(a.records, b.records):
        if ra["converged"]:
            assert abs(ra["height_nm"] - rb["height_nm"]) < 1e-6
            assert np.nanmax(np.abs(np.subtract(ra["r_nm"], rb["r_nm"]))) < 1e-6
            assert np.nanmax(np.abs(np.subtract(ra["z_nm"], rb["z_nm"]))) < 1e-6
            assert ra["energy_pN_nm"] == pytest.approx(rb["energy_pN_nm"], rel=RTOL)
            assert np.isnan(ra["neck_radius_nm"]) == np.isnan(rb["neck_radius_nm"])


def test_banded_lu_is_lapacks():
    """The kernel's dgbtf2 and dgbtrs (with BLAS's dtbsv) on a collocation matrix: the factors,
    pivots and solution of scipy's dgbtrf/dgbtrs to 1e-13 (on this project's machines, bit for
    bit: numerically the same algorithm, column by column)."""
    k = compiled.kernel()
    rng = np.random.default_rng(3)
    n, m, kl, ku = 6, 40, 8, 8
    at_a = k._layout(k.SHAPE, n, 0)
    h = rng.uniform(0.01, 0.1, m - 1)
    dfy, dfym = rng.normal(size=(m, n, n)), rng.normal(size=(m - 1, n, n))
    A, B, Dp = np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, 0))
    k._bc_jac(k.SHAPE, np.empty(0), A, B, Dp)
    ab = np.empty((m * n, 2 * kl + ku + 1))
    k._assemble(n, 0, m, h, at_a, dfy, dfym, np.zeros((m, n, 0)), np.zeros((m - 1, n, 0)), A, B, Dp, ab, kl, ku)
    lu_ref, piv_ref, info = lapack.dgbtrf(np.asfortranarray(ab.T), kl, ku)
    assert info == 0
    lu, piv = ab.copy(), np.empty(m * n, dtype=np.int32)
    assert k._gbtf2(lu, kl, ku, piv) == 0
    np.testing.assert_array_equal(piv - 1, piv_ref)
    np.testing.assert_allclose(lu.T, lu_ref, rtol=1e-13, atol=1e-13 * np.abs(lu_ref).max())
    b = rng.normal(size=m * n)
    x_ref, _ = lapack.dgbtrs(lu_ref, kl, ku, b, piv_ref)
    x = b.copy()
    k._gbtrs(lu, kl, ku, piv, x, True)
    np.testing.assert_allclose(x, x_ref, rtol=1e-12, atol=1e-12 * np.abs(x_ref).max())


def test_kernel_constants_are_the_libraries():
    """The kernel imports no budmap module (its cache would not see their changes): the values
    it copies are checked here against their sources."""
    from budmap import mesh

    k = compiled.kernel()
    np.testing.assert_array_equal(k.WEIGHTS, WEIGHTS)
    prob = Problem(PROBLEMS[0].dimensionless(), eps=1e-4)
    assert compiled.parameters(prob)[k.POLE_START] == mesh.POLE_SPAN * prob.eps**2
    np.testing.assert_array_equal(prob.d.a0 + k.EDGE_OFFSETS / prob.d.g,
                                  prob.d.a0 + np.arange(-12.0, 12.0 + 1e-9, 0.05) / prob.d.g)
    from budmap import shapes

    assert compiled.N_PROFILE == shapes.N_PROFILE and compiled.POLE_SPAN == mesh.POLE_SPAN


def test_a_second_process_loads_the_kernel_from_the_cache():
    """Compiled once per machine: after this process has the kernel (compiled or loaded), a
    fresh process solving the same problems finds every entry point in numba's disk cache
    (cache hits, no misses: nothing compiled) and says nothing about compiling."""
    compiled.warm()
    code = "import json; from budmap import compiled; print(json.dumps(compiled.warm()))"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=run_env(), cwd=ROOT,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    info = json.loads(done.stdout.strip().splitlines()[-1])
    assert info["misses"] == 0 and info["hits"] == len(compiled.ENTRY_POINTS(compiled.kernel()))
    assert not info["compiled"]
    assert "compiling" not in done.stderr


def test_a_compilation_is_announced(tmp_path):
    """The first process on a machine says it is compiling: the announcement fires on numba's
    compile event for the kernel's functions, once (a kernel function compiled for strided
    arrays, a signature the solver never uses, stands in for the first compilation, which takes
    40 s), and not for other numba code."""
    code = ("import numpy as np, numba; from budmap import compiled; k = compiled.kernel()\n"
            "numba.njit(lambda x: x + 1)(1)\n"
            "x = np.linspace(0.0, 1.0, 21); c = np.ones((4, 20, 2))\n"
            "k.spline_values(x[::2].copy(), c[:, ::2], np.linspace(0, 1, 5)[::2], 0)\n"
            "k.spline_values(x[::2].copy(), c[:, ::2], np.linspace(0, 1, 5)[::2], 1)")
    # (an empty cache of its own, so that the call compiles on every run)
    env = {**run_env(), "NUMBA_CACHE_DIR": str(tmp_path)}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=ROOT, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stderr.count("compiling the solver kernel") == 1, done.stderr


def test_backend_is_validated():
    """A preset with an unknown backend is refused by name before any solve."""
    with pytest.raises(ValueError, match="'fortran'"):
        get_preset("balanced", backend="fortran")
    assert get_preset("balanced", backend=None).backend == "compiled"
    assert get_preset("fast", backend="numpy").backend == "numpy"


def test_the_kernels_interpolant_evaluates_as_scipys():
    """ShapeResult.sol on the compiled path (budmap.compiled.spline) is a PPoly whose values and
    first derivatives at any points, inside the mesh, on its nodes and beyond its ends, are
    scipy's PPoly's bit for bit (the kernel evaluates it; other methods are scipy's)."""
    from scipy.interpolate import PPoly

    rng = np.random.default_rng(5)
    x = np.cumsum(rng.uniform(0.1, 1.0, 30))
    c = rng.normal(size=(4, 29, 6))
    fast, ref = compiled.spline(x, c), PPoly.construct_fast(c, x, extrapolate=True, axis=1)
    pts = np.concatenate([rng.uniform(x[0] - 1, x[-1] + 1, 200), x, [np.nan]])
    for nu in (0, 1):
        np.testing.assert_array_equal(fast(pts, nu), ref(pts, nu))
    assert isinstance(fast, PPoly) and fast(pts[:3], 2).shape == (6, 3)
