"""scipy's solve_bvp with a banded linear solve in its Newton iteration.

scipy.integrate.solve_bvp assembles the collocation Jacobian as a COO matrix, converts it to CSC
and factorises it with SuperLU at every Jacobian evaluation: about half of a sweep's CPU time
(docs/solver.md). With separated boundary conditions (each condition involves y(a) or y(b),
not both, as every budmap problem has) that Jacobian is banded once its rows are ordered
(conditions at a first, the collocation blocks, conditions at b last) and the k unknown
parameters are carried as a copy at every node (q_{i+1} = q_i): the same linear system, solved
by LAPACK's banded LU with partial pivoting (gbtrf/gbtrs) in O(m (n + k)^3) without sparse
bookkeeping. A problem whose conditions couple the two ends falls back to SuperLU.

The algorithm is scipy's: the driver and Newton iteration below are those of scipy 1.17.1
(scipy/integrate/_bvp.py, BSD-3-Clause: collocation, damped Newton with the affine-invariant
criterion, residual control, mesh refinement), with the singular term S and verbose output left
out. The iterates agree with scipy's to rounding (tests/test_bvp.py).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.integrate._bvp import (
    TERMINATION_MESSAGES,
    BVPResult,
    collocation_fun,
    construct_global_jac,
    compute_jac_indices,
    create_spline,
    estimate_bc_jac,
    estimate_fun_jac,
    estimate_rms_residuals,
    modify_mesh,
    stacked_matmul,
    wrap_functions,
)
from scipy.linalg import lapack
from scipy.sparse.linalg import splu

MAX_ITERATION = 10  # solve_bvp's: Newton solves (mesh refinements) before status 3

STALLED = 4
"""solve_bvp status when the Newton iteration stalled on the first mesh (its `stall` argument)."""

MESSAGES = {**TERMINATION_MESSAGES, STALLED: "The Newton iteration stalled on the first mesh."}


class Singular(Exception):
    """The collocation Jacobian is singular (solve_bvp status 2)."""


def _collocation_blocks(h, df_dy, df_dy_middle, df_dp, df_dp_middle):
    """dPhi_i/dy_i, dPhi_i/dy_{i+1} (m-1, n, n) and dPhi_i/dp (m-1, n, k): scipy's formulas."""
    n = df_dy.shape[0]
    df_dy = np.transpose(df_dy, (2, 0, 1))
    df_dy_middle = np.transpose(df_dy_middle, (2, 0, 1))
    h = h[:, None, None]
    eye = np.identity(n)
    d0 = -eye - h / 6 * (df_dy[:-1] + 2 * df_dy_middle) - h**2 / 12 * stacked_matmul(df_dy_middle, df_dy[:-1])
    d1 = eye - h / 6 * (df_dy[1:] + 2 * df_dy_middle) + h**2 / 12 * stacked_matmul(df_dy_middle, df_dy[1:])
    dp = None
    if df_dp is not None:
        df_dp = np.transpose(df_dp, (2, 0, 1))
        df_dp_middle = np.transpose(df_dp_middle, (2, 0, 1)) + 0.125 * h * stacked_matmul(
            df_dy_middle, df_dp[:-1] - df_dp[1:])
        dp = -h / 6 * (df_dp[:-1] + df_dp[1:] + 4 * df_dp_middle)
    return d0, d1, dp


class BandedSystem:
    """The collocation system of m nodes, n states and k parameters as a banded matrix.

    Unknowns, node by node: z_i = (y_i, q_i), N = n + k each, q_i the parameters' copy at node i.
    Rows: the n_a conditions at a; per interval i, its n collocation residuals and k rows
    q_{i+1} - q_i = 0; the n_b = N - n_a conditions at b. The index maps are built once per mesh.
    """

    def __init__(self, n: int, m: int, k: int, at_a: np.ndarray):
        N = n + k
        self.n, self.m, self.k, self.N = n, m, k, N
        bc_a = np.flatnonzero(at_a)
        bc_b = np.flatnonzero(~at_a)
        n_a = bc_a.size
        self.kl = max(n_a + n - 1, N - 1)
        self.ku = max(N + n - 1 - n_a, N - 1)
        size = m * N
        # the original residual vector (collocation F-ordered, then the n + k conditions) -> rows
        i = np.arange(m - 1)[:, None]
        col_rows = (n_a + i * N + np.arange(n)[None, :]).ravel()  # residual (i, s) at i * n + s
        bc_rows = np.empty(n + k, dtype=int)
        bc_rows[bc_a] = np.arange(n_a)
        bc_rows[bc_b] = (m - 1) * N + n_a + np.arange(bc_b.size)
        self.row_of = np.concatenate([col_rows, bc_rows])
        rows, cols = [], []
        r = n_a + i[:, :, None] * N + np.arange(n)[None, :, None]  # (m-1, n, 1)
        c = i[:, :, None] * N + np.arange(n)[None, None, :]  # (m-1, 1, n)
        rows += [np.broadcast_to(r, (m - 1, n, n)), np.broadcast_to(r, (m - 1, n, n))]
        cols += [np.broadcast_to(c, (m - 1, n, n)), np.broadcast_to(c + N, (m - 1, n, n))]
        if k:
            cp = i[:, :, None] * N + n + np.arange(k)[None, None, :]
            rows.append(np.broadcast_to(r, (m - 1, n, k)))
            cols.append(np.broadcast_to(cp, (m - 1, n, k)))
        # conditions: at a on z_0, at b on z_{m-1}; each row's y and p columns
        node = np.where(at_a, 0, m - 1)[:, None] * N
        rows.append(np.broadcast_to(bc_rows[:, None], (n + k, N)))
        cols.append(node + np.arange(N)[None, :])
        rows_all = np.concatenate([np.ravel(x) for x in rows])
        cols_all = np.concatenate([np.ravel(x) for x in cols])
        # continuity of the parameter copies: constant entries
        cr = (n_a + i * N + n + np.arange(k)[None, :]).ravel()
        cc = (i * N + n + np.arange(k)[None, :]).ravel()
        # LAPACK's band storage, column-major (no copy in gbtrf): A[i, j] at ab[kl + ku + i - j, j]
        n_band = 2 * self.kl + self.ku + 1
        self.ab0 = np.zeros((n_band, size), order="F")
        self.ab0[self.kl + self.ku + cr - cc, cc] = -1.0
        self.ab0[self.kl + self.ku + cr - (cc + N), cc + N] = 1.0
        self._flat = cols_all * n_band + self.kl + self.ku + rows_all - cols_all
        self.size = size
        self._at_a = at_a[:, None]

    def factor(self, d0, d1, dp, dbc_dya, dbc_dyb, dbc_dp):
        """LU factors of the system at these blocks; Singular if it is singular."""
        parts = [d0.ravel(), d1.ravel()]
        if self.k:
            parts.append(dp.ravel())
        dbc_dy = np.where(self._at_a, dbc_dya, dbc_dyb)
        bc_block = np.hstack([dbc_dy, dbc_dp]) if self.k else dbc_dy
        parts.append(bc_block.ravel())
        ab = self.ab0.copy(order="F")
        ab.ravel(order="F")[self._flat] = np.concatenate(parts)
        lu, piv, info = lapack.dgbtrf(ab, self.kl, self.ku, overwrite_ab=True)
        if info > 0:
            raise Singular
        return lu, piv

    def solve(self, factors, res):
        lu, piv = factors
        rhs = np.zeros(self.size)
        rhs[self.row_of] = res
        z, _ = lapack.dgbtrs(lu, self.kl, self.ku, rhs, piv)
        z = z.reshape(self.m, self.N)
        return np.concatenate([z[:, : self.n].ravel(), z[0, self.n:]])


@lru_cache(maxsize=16)
def _banded_system(n: int, m: int, k: int, at_a: tuple) -> BandedSystem:
    """One system per mesh size and condition layout: continuation re-solves on the same mesh."""
    return BandedSystem(n, m, k, np.array(at_a))


def _separated(dbc_dya, dbc_dyb) -> np.ndarray | None:
    """Which condition rows involve y(a) only (True) or y(b) and p only (False); None when a row
    involves both ends (the Jacobian is then not banded)."""
    on_a = np.any(dbc_dya != 0, axis=1)
    on_b = np.any(dbc_dyb != 0, axis=1)
    if np.any(on_a & on_b):
        return None
    return on_a


def _linear_solver(n, m, k, fun, bc, fun_jac, bc_jac, x, h):
    """col_fun and factor(y, p, ...) -> solve(res), the Newton iteration's two calls."""
    x_middle = x[:-1] + 0.5 * h

    def col_fun(y, p):
        return collocation_fun(fun, y, p, x, h)

    def factor(y, p, y_middle, f, f_middle, bc0):
        if fun_jac is None:
            df_dy, df_dp = estimate_fun_jac(fun, x, y, p, f)
            df_dy_middle, df_dp_middle = estimate_fun_jac(fun, x_middle, y_middle, p, f_middle)
        else:
            df_dy, df_dp = fun_jac(x, y, p)
            df_dy_middle, df_dp_middle = fun_jac(x_middle, y_middle, p)
        if bc_jac is None:
            dbc_dya, dbc_dyb, dbc_dp = estimate_bc_jac(bc, y[:, 0], y[:, -1], p, bc0)
        else:
            dbc_dya, dbc_dyb, dbc_dp = bc_jac(y[:, 0], y[:, -1], p)
        at_a = _separated(dbc_dya, dbc_dyb)
        if at_a is None:
            J = construct_global_jac(n, m, k, *compute_jac_indices(n, m, k), h, df_dy, df_dy_middle,
                                     df_dp, df_dp_middle, dbc_dya, dbc_dyb, dbc_dp)
            try:
                return splu(J).solve
            except RuntimeError:
                raise Singular from None
        system = _banded_system(n, m, k, tuple(at_a))
        d0, d1, dp = _collocation_blocks(h, df_dy, df_dy_middle, df_dp, df_dp_middle)
        factors = system.factor(d0, d1, dp, dbc_dya, dbc_dyb, dbc_dp)
        return lambda res: system.solve(factors, res)

    return col_fun, factor


def _solve_newton(n, m, h, col_fun, bc, factor, y, p, bvp_tol, bc_tol, stall=None):
    """scipy's solve_newton (damped Newton, affine-invariant criterion), with factor() for splu;
    also returns the residuals at the solution it returns (scipy's solve_bvp evaluates them again).

    stall: where the iterations on the first Jacobian leave the Newton step's squared norm above
    stall times its first value, stop before the second Jacobian (the fourth return value is then
    None): see solve_bvp."""
    tol_r = 2 / 3 * h * 5e-2 * bvp_tol
    max_njev, max_iter, sigma, tau, n_trial = 4, 8, 0.2, 0.5, 4

    col_res, y_middle, f, f_middle = col_fun(y, p)
    bc_res = bc(y[:, 0], y[:, -1], p)
    res = np.hstack((col_res.ravel(order="F"), bc_res))

    njev = 0
    singular = False
    recompute_jac = True
    for _ in range(max_iter):
        if recompute_jac:
            if stall is not None and njev == 1 and cost_new > stall * cost0:
                return y, p, singular, None
            njev += 1
            try:
                solve = factor(y, p, y_middle, f, f_middle, bc_res)
            except Singular:
                singular = True
                break
            step = solve(res)
            cost = np.dot(step, step)
            if njev == 1:
                cost0 = cost

        y_step = step[: m * n].reshape((n, m), order="F")
        p_step = step[m * n:]

        alpha = 1
        for trial in range(n_trial + 1):
            y_new = y - alpha * y_step
            p_new = p - alpha * p_step
            col_res, y_middle, f, f_middle = col_fun(y_new, p_new)
            bc_res = bc(y_new[:, 0], y_new[:, -1], p_new)
            res = np.hstack((col_res.ravel(order="F"), bc_res))
            step_new = solve(res)
            cost_new = np.dot(step_new, step_new)
            if cost_new < (1 - 2 * alpha * sigma) * cost:
                break
            if trial < n_trial:
                alpha *= tau

        y = y_new
        p = p_new
        if njev == max_njev:
            break
        if np.all(np.abs(col_res) < tol_r * (1 + np.abs(f_middle))) and np.all(np.abs(bc_res) < bc_tol):
            break
        if alpha == 1:
            step = step_new
            cost = cost_new
            recompute_jac = False
        else:
            recompute_jac = True
    # the last residuals were evaluated at the returned (y, p): solve_bvp reuses them
    return y, p, singular, (col_res, y_middle, f, f_middle, bc_res)


def solve_bvp(fun, bc, x, y, p=None, fun_jac=None, bc_jac=None, tol=1e-3, max_nodes=1000, bc_tol=None,
              stall=None):
    """scipy.integrate.solve_bvp (no singular term, not verbose), the linear solve banded.

    Same arguments, same result object (sol, p, x, y, yp, rms_residuals, niter, status, message,
    success). One more, stall (default None: scipy's behaviour): on the first mesh, a Newton
    iteration whose steps on its first Jacobian leave the step's squared norm above stall times
    its first value stops there, status 4 (STALLED), instead of going on to three more Jacobians
    and a refined mesh. Such a try almost never converges (counts in docs/solver.md).
    """
    x = np.asarray(x, dtype=float)
    h = np.diff(x)
    if x.ndim != 1 or np.any(h <= 0):
        raise ValueError("`x` must be 1 dimensional and strictly increasing.")
    y = np.asarray(y, dtype=float)
    p = np.array([]) if p is None else np.asarray(p, dtype=float)
    n, k = y.shape[0], p.shape[0]
    bc_tol = tol if bc_tol is None else bc_tol
    fun_w, bc_w, fun_jac_w, bc_jac_w = wrap_functions(fun, bc, fun_jac, bc_jac, k, x[0], None, None, float)
    status = 0
    iteration = 0
    while True:
        m = x.shape[0]
        col_fun, factor = _linear_solver(n, m, k, fun_w, bc_w, fun_jac_w, bc_jac_w, x, h)
        y, p, singular, last = _solve_newton(n, m, h, col_fun, bc_w, factor, y, p, tol, bc_tol,
                                             stall if iteration == 0 else None)
        iteration += 1
        if last is None:
            return BVPResult(sol=None, p=p if p.size else None, x=x, y=y, yp=None, rms_residuals=None,
                             niter=iteration, status=STALLED, message=MESSAGES[STALLED], success=False)
        col_res, y_middle, f, f_middle, bc_res = last
        max_bc_res = np.max(abs(bc_res))
        r_middle = 1.5 * col_res / h
        sol = create_spline(y, f, x, h)
        rms_res = estimate_rms_residuals(fun_w, sol, x, h, p, r_middle, f_middle)
        if singular:
            status = 2
            break
        (insert_1,) = np.nonzero((rms_res > tol) & (rms_res < 100 * tol))
        (insert_2,) = np.nonzero(rms_res >= 100 * tol)
        nodes_added = insert_1.shape[0] + 2 * insert_2.shape[0]
        if m + nodes_added > max_nodes:
            status = 1
            break
        if nodes_added > 0:
            x = modify_mesh(x, insert_1, insert_2)
            h = np.diff(x)
            y = sol(x)
        elif max_bc_res <= bc_tol:
            status = 0
            break
        elif iteration >= MAX_ITERATION:
            status = 3
            break
    return BVPResult(sol=sol, p=p if p.size else None, x=x, y=y, yp=f, rms_residuals=rms_res,
                     niter=iteration, status=status, message=MESSAGES[status],
                     success=status == 0)
