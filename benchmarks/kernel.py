"""The compiled kernel's pieces, one call each, and the linear-solve alternatives side by side.

On a converged balanced shape (the 150 nm patch of tests/test_bvp.py, about 265 nodes): CPU microseconds per call (time.process_time,
the best of 7 batches) of the collocation residuals, the Jacobian, the block assembly, the banded
LU (the kernel's dgbtf2 against LAPACK's dgbtrf) and one Newton step's solve (the kernel's
eliminations with BLAS's dtbsv, LAPACK's dgbtrs, the kernel's own back substitution), the
residual estimate and the a-posteriori check; then one whole solve_bvp from the converged
shape, per linear-solve choice (budmap.kernel.OWN_LU, LAPACK_LU, OWN_LU_OWN_SOLVES), and whether
each gives the numpy path's iterates bit for bit.

    OMP_NUM_THREADS=1 PYTHONPATH=workflow/scripts python benchmarks/kernel.py
"""

from __future__ import annotations

import sys
import time
from functools import partial
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "workflow" / "scripts"))

from budmap import compiled, helfrich  # noqa: E402
from budmap.bvp import solve_bvp  # noqa: E402
from budmap.helfrich import Problem, flat_state  # noqa: E402
from budmap.mesh import graded_mesh  # noqa: E402
from budmap.params import MembraneParams  # noqa: E402
from budmap.presets import get_preset  # noqa: E402


def per_call_us(fn, *args, repeat: int = 100) -> float:
    fn(*args)
    best = np.inf
    for _ in range(7):
        t0 = time.process_time()
        for _ in range(repeat):
            fn(*args)
        best = min(best, time.process_time() - t0)
    return 1e6 * best / repeat


def main() -> int:
    compiled.warm()
    k = compiled.kernel()
    pre = get_preset("balanced")
    prob = Problem(MembraneParams(radius_nm=150, tension_pN_per_nm=0.02, c0_per_nm=0.005).dimensionless(), eps=pre.eps)
    a = graded_mesh(prob, pre.n_bulk, pre.edge_spacing, pre.edge_halfwidth, pre.pole_nodes)
    res, _ = compiled.solve_shape_bvp(prob, a, flat_state(prob, a), pre.tol, pre.bc_tol, pre.max_nodes, None, True, None)
    x, y = res.x, np.ascontiguousarray(res.y)
    m, n = x.size, 6
    h = np.diff(x)
    xm = x[:-1] + 0.5 * h
    prm = compiled.parameters(prob)
    E1, E2 = np.empty(0), np.empty((0, 0))
    prn, prmid = k._profile_tables(prm, x, xm)
    aux = (E2, E2, E2, E2, prn, prmid)
    col_res, y_mid, f, f_mid = (np.empty((n, m - 1)), np.empty((n, m - 1)), np.empty((n, m)), np.empty((n, m - 1)))
    rows = [("nodes", m)]
    rows.append(("collocation residuals (2 right-hand sides)",
                 per_call_us(k._collocation, k.SHAPE, prm, E1, x, h, xm, y, E1, aux, col_res, y_mid, f, f_mid)))
    J, Jm = np.zeros((m, n, n)), np.zeros((m - 1, n, n))
    rows.append(("Jacobian at the nodes", per_call_us(k._fun_jac, k.SHAPE, prm, E1, prn, y, E1, E2, J, np.zeros((m, n, 0)))))
    k._fun_jac(k.SHAPE, prm, E1, prmid, y_mid, E1, E2, Jm, np.zeros((m - 1, n, 0)))
    at_a = k._layout(k.SHAPE, n, 0)
    kl = ku = 8
    ab = np.empty((m * n, 2 * kl + ku + 1))
    A, B, Dp = np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, 0))
    k._bc_jac(k.SHAPE, E1, A, B, Dp)
    rows.append(("block assembly", per_call_us(k._assemble, n, 0, m, h, at_a, J, Jm, np.zeros((m, n, 0)),
                                                 np.zeros((m - 1, n, 0)), A, B, Dp, ab, kl, ku)))
    ab0, piv = ab.copy(), np.empty(m * n, dtype=np.int32)
    copy_us = per_call_us(lambda: ab.__setitem__(slice(None), ab0))
    for name, choice in (("kernel's dgbtf2", k.OWN_LU), ("LAPACK dgbtrf", k.LAPACK_LU)):
        def factor(choice=choice):
            ab[:] = ab0
            return k._band_factor(ab, kl, ku, piv, choice)
        rows.append((f"banded LU: {name}", per_call_us(factor) - copy_us))
    rhs, step = np.empty(m * n), np.empty(m * n)
    bc_res = np.zeros(n)
    for name, choice in (("kernel's eliminations + BLAS dtbsv", k.OWN_LU), ("LAPACK dgbtrs", k.LAPACK_LU),
                         ("kernel's own throughout", k.OWN_LU_OWN_SOLVES)):
        ab[:] = ab0
        k._band_factor(ab, kl, ku, piv, choice)
        rows.append((f"Newton step solve: {name}", per_call_us(k._band_solve, n, 0, m, at_a, ab, kl, ku, piv, col_res,
                                                                bc_res, rhs, step, choice)))
    c = np.ascontiguousarray(res.sol._c)
    rows.append(("residual estimate (Lobatto)", per_call_us(k._rms_residuals, k.SHAPE, prm, E1, E1, np.empty((4, 0, 6)), E1,
                                                             np.empty((4, 0, 6)), 1.0, x, h, E1, c, 1.5 * col_res / h, f_mid)))
    rows.append(("check and record summary", per_call_us(k.check_and_summarise, prm, k.EDGE_OFFSETS, x, c, x, 20.0, 50, 1.0)))
    # whole solves from the converged shape, and the numpy path's for reference
    kw = dict(tol=pre.tol, bc_tol=pre.bc_tol, max_nodes=pre.max_nodes, fun_jac=partial(helfrich.jac, prob),
              bc_jac=partial(helfrich.bc_jac, prob))
    args = (partial(helfrich.rhs, prob), partial(helfrich.bc, prob), x, y)
    ref = solve_bvp(*args, **kw)
    rows.append(("solve_bvp, numpy path", per_call_us(lambda: solve_bvp(*args, **kw), repeat=20)))
    for name, choice in (("OWN_LU", k.OWN_LU), ("LAPACK_LU", k.LAPACK_LU), ("OWN_LU_OWN_SOLVES", k.OWN_LU_OWN_SOLVES)):
        compiled.LINEAR_SOLVER = choice
        run = partial(compiled.solve_shape_bvp, prob, x, y, pre.tol, pre.bc_tol, pre.max_nodes, None, True, None)
        out, _ = run()
        same = np.array_equal(out.y, ref.y) and np.array_equal(out.x, ref.x)
        rows.append((f"solve_bvp, kernel, {name} ({'bitwise the numpy path' if same else 'NOT bitwise'})",
                     per_call_us(run, repeat=20)))
    compiled.LINEAR_SOLVER = k.OWN_LU
    width = max(len(r[0]) for r in rows)
    for name, value in rows:
        print(f"{name:{width}s}  {value:8.1f}" + ("" if name == "nodes" else " us"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
