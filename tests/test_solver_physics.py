"""Physics of the shape solver: exact and analytic limits, invariants, convergence, extremes."""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import cumulative_trapezoid
from scipy.special import i0, i1, k0, k1

from budmap import helfrich
from budmap.continuation import polish, sweep, trace
from budmap.steps import problem_at
from budmap.helfrich import PSI, LAM, X, Y, Problem, flat_state
from budmap.mesh import graded_mesh
from budmap.params import R0_NM, MembraneParams
from budmap.presets import KB_PER_NODE, PRESETS, get_preset
from budmap.shapes import dense_samples, profile_distance_nm
from budmap.solve import Status, solve_shape


def direct(params: MembraneParams, preset="accurate"):
    """One shape solved from the flat guess on the preset's graded mesh."""
    pre = get_preset(preset)
    prob = Problem(params.dimensionless(), eps=pre.eps)
    a = graded_mesh(prob, pre.n_bulk, pre.edge_spacing, pre.edge_halfwidth, pre.pole_nodes)
    return prob, solve_shape(prob, a, flat_state(prob, a), pre)


def test_jacobian_matches_finite_differences():
    """fun_jac is the exact derivative of rhs, every physics term switched on."""
    params = MembraneParams(radius_nm=100, tension_pN_per_nm=0.02, pressure_pN_per_nm2=1e-4,
                            rigidity_ratio=0.5, c0_per_nm=0.03, gaussian_modulus_step=0.3)
    prob = Problem(params.dimensionless())
    a = np.linspace(prob.d.a0 - 0.2, prob.d.a0 + 0.2, 9)
    rng = np.random.default_rng(0)
    u = rng.normal(size=(6, a.size))
    u[X] = np.abs(u[X]) + 0.5
    J = helfrich.jac(prob, a, u)
    for k in range(6):
        du = np.zeros_like(u)
        du[k] = 1e-7
        fd = (helfrich.rhs(prob, a, u + du) - helfrich.rhs(prob, a, u - du)) / 2e-7
        np.testing.assert_allclose(J[:, k], fd, rtol=1e-5, atol=1e-5)


def test_zero_terms_cost_nothing():
    """Without pressure, rigidity step or Gaussian step those terms are switched off, not multiplied by zero."""
    prob = Problem(MembraneParams(radius_nm=50, tension_pN_per_nm=0.02, c0_per_nm=0.01).dimensionless())
    assert not (prob.has_pressure or prob.has_rigidity_step or prob.has_gaussian_step)
    pr = helfrich.profiles(prob, np.linspace(0, 10, 5))
    assert np.isscalar(pr.b) and np.isscalar(pr.p) and np.isscalar(pr.dkg)


def test_flat_membrane_is_exact():
    """c0 = 0 and no pressure: exact solution y = psi = h = L = 0, lam = lam0, x = sqrt(eps^2 + 2a)."""
    params = MembraneParams(radius_nm=120, tension_pN_per_nm=0.05)
    prob, res = direct(params, "balanced")
    assert res.converged
    assert np.max(np.abs(res.u[Y])) == 0.0
    assert np.max(np.abs(res.u[PSI])) == 0.0
    np.testing.assert_allclose(res.u[LAM], prob.d.lam, rtol=0, atol=1e-15)


@pytest.mark.parametrize(
    "params",
    [
        MembraneParams(radius_nm=50, tension_pN_per_nm=0.02, c0_per_nm=0.014),
        MembraneParams(radius_nm=150, tension_pN_per_nm=0.01, rigidity_ratio=0.4, c0_per_nm=0.012),
        MembraneParams(radius_nm=179.375, tension_pN_per_nm=0.0385, pressure_pN_per_nm2=6.2e-5, c0_per_nm=0.02),
    ],
    ids=["hill", "rigidity", "pressure"],
)
def test_force_balance_first_integral(params):
    """G(a) = b L cos(psi) + x sin(psi) [b (h - c)(h - sin(psi)/x + c) - lam] obeys dG/da = p cos(psi).

    So G(a) - int_0^a p cos(psi) da = 0 along a solution; it is checked on dense points, to a
    tolerance of 20 x the solver tolerance relative to the largest term of G.
    """
    pre = get_preset("accurate")
    rec_res = [(r, x) for r, x in trace(params, np.linspace(0, params.c0_per_nm, 15), pre)]
    rec, res = rec_res[-1]
    assert res is not None and res.converged, rec["message"]
    prob = problem_at(params, params.c0_per_nm, pre)
    a, u = dense_samples(prob, res.sol, res.a)
    G = helfrich.force_balance(prob, a, u)
    pr = helfrich.profiles(prob, a)
    work = cumulative_trapezoid(np.broadcast_to(pr.p, a.shape) * np.cos(u[PSI]), a, initial=0.0)
    scale = np.max(np.abs(u[X] * np.sin(u[PSI]) * u[LAM])) + 1e-12
    assert np.max(np.abs(G - work)) <= 20 * pre.tol * scale


def test_force_balance_on_an_omega_bud():
    """The first integral also holds on a large omega bud (max psi > 120 deg)."""
    params = MembraneParams(radius_nm=25, tension_pN_per_nm=0.003)
    pre = get_preset("accurate")
    traced = trace(params, np.linspace(0, 0.036, 50), pre)
    rec, res = [t for t in traced if t[0]["converged"]][-1]
    assert rec["max_psi_deg"] > 120, rec
    prob = problem_at(params, rec["c0_per_nm"], pre)
    a, u = dense_samples(prob, res.sol, res.a)
    G = helfrich.force_balance(prob, a, u)
    scale = np.max(np.abs(u[X] * np.sin(u[PSI]) * u[LAM])) + np.max(np.abs(u[LAM]))
    assert np.max(np.abs(G)) <= 20 * pre.tol * scale


def monge_height_nm(params: MembraneParams, r_nm: np.ndarray) -> np.ndarray:
    """Linearised (Monge gauge) height z(r) of a clamped disc with a curved, pressurised patch.

    Small slopes: h = (1/2) lap z, dA = (1 + |grad z|^2 / 2) dA0, and the shape equation
    linearises (with ' = d/dr, lengths in R0) to

        (1/2) lap^2 z - lam lap z = p [r < R],   lap = d^2/dr^2 + (1/r) d/dr,

    with R = 2 r_patch / R0 the patch's projected radius (patch area 4 pi r_patch^2 = pi R^2)
    and the clamp at Rmax = 3 R. With w = lap z and ell^2 = 1 / (2 lam) (the tension length
    sqrt(kappa / (2 sigma))), (1/2) lap w - lam w = p gives

        inside:  w = A I0(r/ell) - p/lam,          z = A ell^2 I0(r/ell) - p r^2 / (4 lam) + D1
        outside: w = B I0(r/ell) + C K0(r/ell),    z = ell^2 (B I0 + C K0) + E ln r + D2

    (regular at the pole). At the patch edge z and z' are continuous, the moment (1/2) w - c
    jumps with the preferred curvature (w_out - w_in = -2 C0, C0 = -R0 c0), and the shear
    d/dr[(1/2) w - c] - lam z' is continuous, so w' is continuous. At Rmax: z = z' = 0.
    Six linear conditions fix A, D1, B, C, E, D2.
    """
    d = params.dimensionless()
    lam, p, C0 = d.lam, d.p, d.C0
    ell = 1.0 / math.sqrt(2.0 * lam)
    R = math.sqrt(2.0 * d.a0)
    Rm = math.sqrt(2.0 * d.a_max)
    s, sm = R / ell, Rm / ell
    # unknowns: A, D1, B, C, E, D2
    M = np.array([
        [ell**2 * i0(s), 1, -ell**2 * i0(s), -ell**2 * k0(s), -math.log(R), -1],  # z continuous
        [ell * i1(s), 0, -ell * i1(s), ell * k1(s), -1 / R, 0],  # z' continuous
        [-i0(s), 0, i0(s), k0(s), 0, 0],  # w jump
        [i1(s), 0, -i1(s), k1(s), 0, 0],  # w' continuous
        [0, 0, ell**2 * i0(sm), ell**2 * k0(sm), math.log(Rm), 1],  # z(Rmax) = 0
        [0, 0, ell * i1(sm), -ell * k1(sm), 1 / Rm, 0],  # z'(Rmax) = 0
    ])
    rhs = np.array([p * R**2 / (4 * lam), p * R / (2 * lam), -2 * C0 - p / lam, 0, 0, 0])
    A, D1, B, C, E, D2 = np.linalg.solve(M, rhs)
    r = r_nm / R0_NM
    rr = r / ell
    z_in = A * ell**2 * i0(rr) - p * r**2 / (4 * lam) + D1
    z_out = ell**2 * (B * i0(rr) + C * k0(np.maximum(rr, 1e-12))) + E * np.log(np.maximum(r, 1e-12)) + D2
    return np.where(r < R, z_in, z_out) * R0_NM


def _monge_error(params: MembraneParams) -> float:
    prob, res = direct(params, "accurate")
    assert res.converged, res.message
    a, u = dense_samples(prob, res.sol, res.a)
    r_nm, z_nm = u[X] * R0_NM, u[Y] * R0_NM
    z_lin = monge_height_nm(params, r_nm)
    return float(np.max(np.abs(z_nm - z_lin)) / np.max(np.abs(z_lin)))


@pytest.mark.parametrize(
    "base, key, values",
    [
        (dict(radius_nm=50, tension_pN_per_nm=0.05), "c0_per_nm", (1e-3, 5e-4, 2.5e-4)),
        (dict(radius_nm=60, tension_pN_per_nm=0.05), "pressure_pN_per_nm2", (4e-5, 2e-5, 1e-5)),
    ],
    ids=["curvature", "pressure"],
)
def test_small_deformations_match_monge_gauge(base, key, values):
    """At small c0 (or pressure) the shape is the linear Monge-gauge solution (monge_height_nm).

    The relative error is the nonlinear correction. Up-down symmetry of the bending energy
    makes it second order in the amplitude: observed here, halving c0 (or pressure) divides
    the error by 3.5-4.5 (order ~2). Assert it is small and falls at least 2.5x per halving.
    """
    errors = [_monge_error(MembraneParams(**base, **{key: v})) for v in values]
    assert errors[0] < 1e-3, errors
    for big, small in zip(errors, errors[1:]):
        assert small < big / 2.5, errors


def test_error_falls_under_refinement():
    """Against a polished reference, the profile error falls as the preset tightens.

    Observed here (r = 179.375 nm, tension 0.0385 pN/nm, P = 6.2e-5 pN/nm^2, c0 = 0.01 1/nm):
    error ~ tol^1.1 (fast 0.04 nm, balanced 0.01 nm, accurate 6e-4 nm). Assert monotone decrease
    and an observed order above 0.7 in tol.
    """
    params = MembraneParams(radius_nm=179.375, tension_pN_per_nm=0.0385, pressure_pN_per_nm2=6.2e-5, c0_per_nm=0.01)
    results = {name: direct(params, name) for name in ("fast", "balanced", "accurate")}
    prob_a, acc = results["accurate"]
    ref = polish(params, params.c0_per_nm, acc, "reference")
    assert ref.converged
    errs, tols = [], []
    for name, (prob, res) in results.items():
        assert res.converged
        errs.append(profile_distance_nm(prob, res.sol, res.a, ref.sol, ref.a))
        tols.append(get_preset(name).tol)
    assert errs[0] > errs[1] > errs[2], errs
    order = np.polyfit(np.log(tols), np.log(errs), 1)[0]
    assert order > 0.7, (order, errs)
    assert errs[1] < 0.5  # the default preset's error budget (nm)


def test_pole_offset_does_not_matter():
    """eps = 1e-4 and 1e-5 give profiles within 0.01 nm (measured: 0.002 nm, the offset itself).

    eps = 1e-6 is not reachable in this formulation: the 1/x^2 terms make the collocation
    system so ill-conditioned at x ~ 1e-6 that round-off keeps solve_bvp adding pole nodes
    until its node limit; that is reported as a max_nodes failure, never as a shape.
    """
    params = MembraneParams(radius_nm=80, tension_pN_per_nm=0.02, c0_per_nm=0.008)
    grid = np.linspace(0, params.c0_per_nm, 12)
    shapes = {}
    for eps in (1e-4, 1e-5):
        pre = get_preset("accurate", eps=eps)
        rec, res = trace(params, grid, pre)[-1]
        assert res.converged, rec["message"]
        shapes[eps] = res
    prob = problem_at(params, params.c0_per_nm, get_preset("accurate"))
    assert profile_distance_nm(prob, shapes[1e-4].sol, shapes[1e-4].a, shapes[1e-5].sol, shapes[1e-5].a) < 0.01


def test_memory_bounds_the_mesh():
    """A solve whose mesh would grow without end stops at the node limit its memory_mb sets
    (KB_PER_NODE each) and says so, instead of growing until the kernel kills the process.

    The case: eps = 1e-6, where round-off keeps solve_bvp adding pole nodes (see above). The
    paper's own limit, 2 million nodes, let one solve grow to 24 GB; its preset is held to 1 GB.
    """
    limit = 3000
    pre = get_preset("accurate", eps=1e-6, node_growth=float("inf"), memory_mb=limit * KB_PER_NODE / 1024)
    assert pre.node_limit == limit < pre.max_nodes
    params = MembraneParams(radius_nm=80, tension_pN_per_nm=0.02, c0_per_nm=0.008)
    prob = problem_at(params, params.c0_per_nm, pre)
    a = graded_mesh(prob, pre.n_bulk, pre.edge_spacing, pre.edge_halfwidth, pre.pole_nodes)
    res = solve_shape(prob, a, flat_state(prob, a), pre)
    assert res.status is Status.MAX_NODES
    assert a.size < res.n_nodes <= limit
    assert "memory_mb" in res.message
    paper = get_preset("paper")
    assert paper.mesh_mb <= paper.memory_mb < paper.max_nodes * KB_PER_NODE / 1024


CORNERS = [
    dict(tension_pN_per_nm=t, radius_nm=r, pressure_pN_per_nm2=p, rigidity_ratio=d)
    for t in (0.003, 0.15) for r in (25.0, 500.0) for p in (0.0, 3e-4) for d in (0.125, 1.25)
]


@pytest.mark.parametrize("corner", CORNERS, ids=lambda c: "-".join(f"{v:g}" for v in c.values()))
def test_extremes_return_a_shape_or_a_reason(corner):
    """Every corner of the parameter box (c0 from 0 to 0.07 1/nm) ends, in bounded time and
    memory, with converged finite shapes or failures that say why; never NaN called converged."""
    pre = get_preset("balanced")
    t0 = time.perf_counter()
    records = sweep(MembraneParams(**corner), np.linspace(0, 0.07, 8), pre, follow_folds=False)
    elapsed = time.perf_counter() - t0
    assert elapsed < 8 * pre.time_limit_s + 10
    assert len([r for r in records if r["primary"]]) == 8
    known = {s.value for s in Status}
    for r in records:
        assert r["status"] in known
        assert r["n_nodes"] <= pre.max_nodes
        if r["converged"]:
            assert np.all(np.isfinite(r["r_nm"])) and np.all(np.isfinite(r["z_nm"]))
            assert r["residual"] <= pre.check_tol
            assert r["label"] in ("omega", "hill")
        else:
            assert r["message"] and r["label"] is None


def test_no_solution_reads_as_failure():
    """A 500 nm patch at 3e-4 pN/nm^2 and low tension has no shape even at c0 = 0: a clear failure."""
    records = sweep(MembraneParams(radius_nm=500, tension_pN_per_nm=0.003, pressure_pN_per_nm2=3e-4),
                    np.linspace(0, 0.07, 5), "balanced", follow_folds=False)
    assert not any(r["converged"] for r in records)
    assert "no shape at c0 = 0" in records[1]["message"]


@pytest.mark.parametrize("fraction", [0.5, 0.8])
def test_pressure_inflates_the_patch_into_a_laplace_cap(fraction):
    """Exact limit: when bending is negligible (bending length lambda = sqrt(kappa / tension)
    much smaller than the patch radius r), a pressure p on the patch makes it a spherical cap of
    Laplace radius R = 2 tension / p. Its area is the patch's, 2 pi R^2 (1 - cos theta) = 4 pi r^2,
    so with f = p / (2 tension / r) the cap's edge angle is theta = arccos(1 - 2 f^2), and the
    tangent angle reaches its maximum theta there. Bending rounds the edge over a length lambda,
    so max |psi| misses theta by O(lambda / r): the error must halve with lambda / r (rate 1)."""
    r = 400.0
    theta_deg = math.degrees(math.acos(1.0 - 2.0 * fraction**2))
    errors = []
    for lam_over_r in (0.2, 0.1, 0.05):
        tension = 320.0 / (lam_over_r * r) ** 2
        params = MembraneParams(radius_nm=r, tension_pN_per_nm=tension,
                                pressure_pN_per_nm2=fraction * 2.0 * tension / r)
        assert params.pressure_pN_per_nm2 == pytest.approx(fraction * params.laplace_pressure_pN_per_nm2)
        _, res = direct(params, "balanced")
        assert res.converged, res.message
        errors.append(abs(math.degrees(np.abs(res.u[PSI]).max()) - theta_deg))
    rates = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(np.abs(rates - 1.0) < 0.1), (errors, rates)
    assert errors[-1] < 2.0


def test_no_equilibrium_past_the_laplace_bound():
    """Exact bound: a patch of area 4 pi r^2 holds at most p = 2 tension / r on tension alone (a
    closed sphere of radius r; bending, kappa / r^3 = 2.6e-6 pN/nm^2 here, is 2% of it). Just
    below the bound the patch inflates; just above there is no shape, and the reason says why."""
    base = MembraneParams(radius_nm=500, tension_pN_per_nm=0.0334)
    bound = base.laplace_pressure_pN_per_nm2
    grid = np.linspace(0, 0.07, 3)
    below = sweep(replace(base, pressure_pN_per_nm2=0.95 * bound), grid[:1], "balanced", follow_folds=False)
    assert below[0]["converged"] and below[0]["label"] == "omega"
    above = sweep(replace(base, pressure_pN_per_nm2=1.05 * bound), grid, "balanced", follow_folds=False)
    assert not any(r["converged"] for r in above)
    assert "exceeds 2 tension / radius" in above[1]["message"] and f"{bound:.4g}" in above[1]["message"]


def test_first_omega_rises_with_tension():
    """The paper's trend (its Fig. 3): on a small patch (45 nm) the first omega needs more c0 at higher tension.

    Observed here: 0.0156 1/nm at 0.003 pN/nm, 0.0318 at 0.1, 0.0396 at 0.15.
    """
    grid = np.linspace(0, 0.07, 100)
    first = []
    for tension in (0.003, 0.1, 0.15):
        records = sweep(MembraneParams(radius_nm=45, tension_pN_per_nm=tension), grid, "balanced", follow_folds=False)
        omegas = [r["c0_per_nm"] for r in records if r["converged"] and r["omega"]]
        assert omegas, tension
        first.append(omegas[0])
    assert first[0] < first[1] < first[2], first


def test_invalid_parameters_name_the_parameter():
    for bad in (dict(radius_nm=-1.0), dict(tension_pN_per_nm=float("nan")), dict(pressure_pN_per_nm2=-1e-5),
                dict(rigidity_ratio=0.0), dict(c0_per_nm=-0.01)):
        kwargs = dict(radius_nm=50.0, tension_pN_per_nm=0.02) | bad
        with pytest.raises(ValueError, match=next(iter(bad))):
            MembraneParams(**kwargs)


def test_presets_are_named_and_unknown_is_an_error():
    assert {"fast", "balanced", "accurate", "reference", "paper"} <= set(PRESETS)
    with pytest.raises(ValueError, match="nonsense"):
        get_preset("nonsense")


def test_large_patch_edge_is_resolved_where_the_paper_settings_are_not():
    """A 452.5 nm patch (rigidity study: tension 0.1196 pN/nm, rigidity ratio 0.707).

    The paper's settings let solve_bvp "converge" on a shape that stays flat: its residual,
    checked on points that resolve the sub-nanometre patch edge, is O(1), so the row is
    `failed_check`, not a shape. The graded mesh resolves the edge: the bud rises about
    13.5 nm at c0 = 0.00707 1/nm (the converged reference), within 0.5 nm.
    """
    params = MembraneParams(radius_nm=452.5, tension_pN_per_nm=0.11958620689655172, rigidity_ratio=0.7068965517241379)
    grid = np.linspace(0, 0.07, 100)[:11]
    paper = sweep(params, grid, "paper")[10]
    assert paper["bvp_converged"] and not paper["converged"]
    assert paper["status"] == "failed_check" and paper["residual"] > 0.3
    assert abs(paper["height_nm"]) < 1.0
    ours = sweep(params, grid, "balanced", follow_folds=False)[10]
    assert ours["converged"]
    assert ours["height_nm"] == pytest.approx(13.5, abs=0.5)


def test_a_tensionless_membrane_solves_and_is_the_limit_of_small_tension():
    """Tension 0 is physical (the equations hold with lam = 0 at the clamp; nothing divides by it).
    At c0 = 0 without pressure the flat membrane is the exact solution; over c0 the shapes are the
    limit of vanishing tension: at 1e-6 pN/nm (L = 3e-5 at r = 100 nm) every label agrees and the
    profiles differ by under 0.1 nm."""
    grid = np.linspace(0.0, 0.05, 26)
    rows = {}
    for tension in (0.0, 1e-6):
        records = [r for r in sweep(MembraneParams(radius_nm=100.0, tension_pN_per_nm=tension), grid) if r["primary"]]
        rows[tension] = sorted(records, key=lambda r: r["step"])
    zero, small = rows[0.0], rows[1e-6]
    assert zero[0]["converged"] and np.max(np.abs(zero[0]["z_nm"])) == 0.0
    assert [r["label"] for r in zero] == [r["label"] for r in small]
    assert any(r["label"] == "omega" for r in zero)
    both = [(a, b) for a, b in zip(zero, small) if a["converged"] and b["converged"]]
    assert len(both) >= 4
    assert max(np.max(np.abs(np.asarray(a["z_nm"]) - np.asarray(b["z_nm"]))) for a, b in both) < 0.1


def test_negative_tension_is_refused_by_name():
    with pytest.raises(ValueError, match="tension_pN_per_nm must be >= 0, got -0.01"):
        MembraneParams(radius_nm=100.0, tension_pN_per_nm=-0.01)


def test_the_initial_mesh_reaches_the_clamped_edge():
    """The mesh runs from the pole to a_max, the clamped edge at 6 r, at any radius: its last bulk
    node 0.5 sqrt(2 a_max)^2 can round past a_max (at 195 of 400 random radii between 15 and 1,500
    nm it did, and the edge was dropped: the shape was solved on a domain up to 1.7% short)."""
    from budmap.helfrich import Problem
    from budmap.mesh import graded_mesh
    from budmap.presets import get_preset

    rng = np.random.default_rng(0)
    for preset in ("fast", "balanced", "accurate"):
        pre = get_preset(preset)
        for r in rng.uniform(15.0, 1500.0, 100):
            prob = Problem(MembraneParams(radius_nm=r, tension_pN_per_nm=0.05).dimensionless(), eps=pre.eps)
            a = graded_mesh(prob, pre.n_bulk, pre.edge_spacing, pre.edge_halfwidth, pre.pole_nodes)
            assert a[-1] == prob.d.a_max and np.all(np.diff(a) > 0)
