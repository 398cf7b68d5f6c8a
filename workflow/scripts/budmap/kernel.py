"""The compiled collocation kernel (numba): budmap.bvp.solve_bvp for budmap's own problems.

The same algorithm as budmap.bvp (scipy 1.17.1's solve_bvp driver and damped Newton iteration,
its residual estimate and mesh refinement, the collocation Jacobian factorised banded), written
as loops that numba compiles, for the two problems budmap solves: a shape (6 states,
budmap.helfrich) and a pseudo-arclength step (7 states and C0 as the unknown parameter,
budmap.arclength), with the analytic Jacobians or scipy's forward differences; plus the
a-posteriori check on points that resolve the pole and the patch edge (budmap.solve), and what a
record keeps of a shape (budmap.shapes: dense samples, energy, arc-length profile, the
self-crossing test).

Every formula is the numpy path's, in its order of operations, so that the iterates agree to
rounding (tests/test_kernel.py): elementwise arithmetic is bitwise the same, the banded LU is
LAPACK's dgbtf2 column by column (its factors equal scipy's dgbtrf's bit for bit here; LAPACK's
own dgbtrf/dgbtrs can be called instead, `lapack`), and what differs is the last bit of sin,
cos, tanh, log10 and power (numpy's SIMD routines against the C library's), of the 6 x 6 block
products' sums (einsum's order) and of the triangular solves (OpenBLAS's kernels).

Everything compiled lives in this one file and imports no other budmap module: numba's on-disk
cache is invalidated when a function's own source file changes, not when a module it calls
does (budmap.compiled loads it, says where the cache lies and warms it).
"""

from __future__ import annotations

import ctypes

import llvmlite.binding as llvm
import numpy as np
from numba import njit, types
from numba.extending import get_cython_function_address

# --- C functions: scipy's LAPACK dgbtrf / dgbtrs and the C library's clock, called by symbol
# name so that the cache stays valid (an address baked into compiled code would differ in the
# next process) ---
for _name in ("dgbtrf", "dgbtrs"):
    llvm.add_symbol(f"budmap_{_name}", get_cython_function_address("scipy.linalg.cython_lapack", _name))
llvm.add_symbol("budmap_dtbsv", get_cython_function_address("scipy.linalg.cython_blas", "dtbsv"))
llvm.add_symbol("budmap_clock", ctypes.cast(ctypes.CDLL(None).clock, ctypes.c_void_p).value)
_clock = types.ExternalFunction("budmap_clock", types.int64())
_ip = types.CPointer(types.int32)
_dp = types.CPointer(types.float64)
_dgbtrf = types.ExternalFunction("budmap_dgbtrf", types.void(_ip, _ip, _ip, _ip, _dp, _ip, _ip, _ip))


def _ufunc_loop(ufunc, signature: str) -> int:
    """The address of the C inner loop numpy runs for ufunc on one signature ('d->d'): the
    PyUFuncObject's functions array (numpy's public struct: after PyObject_HEAD, nin, nout,
    nargs and identity), checked against the object's own counts and name before use."""
    base = id(ufunc)
    read = ctypes.c_void_p.from_address
    nin, nout, nargs = (ctypes.c_int.from_address(base + 16 + 4 * i).value for i in range(3))
    ntypes = ctypes.c_int.from_address(base + 48).value
    name = ctypes.string_at(read(base + 56).value).decode()
    if (nin, nout, nargs, ntypes, name) != (ufunc.nin, ufunc.nout, ufunc.nargs, ufunc.ntypes, ufunc.__name__):
        raise ImportError(f"numpy {np.__version__}: the ufunc struct is not laid out as budmap.kernel reads it")
    index = ufunc.types.index(signature)
    data = read(base + 40).value
    if data and read(data + 8 * index).value:
        raise ImportError(f"numpy's {name} loop for {signature} needs its data pointer")
    return read(read(base + 32).value + 8 * index).value


# numpy's own tanh, log10 and power: its SIMD routines round some points unlike the C library's,
# and the numpy path computes the profiles and the pole's check points with them
for _name, _ufunc, _sig in (("tanh", np.tanh, "d->d"), ("log10", np.log10, "d->d"), ("power", np.power, "dd->d")):
    llvm.add_symbol(f"budmap_np_{_name}", _ufunc_loop(_ufunc, _sig))
_up = types.uintp
_loop = types.void(_up, _up, _up, _up)  # (char **args, npy_intp *dimensions, npy_intp *steps, void *data)
_np_tanh = types.ExternalFunction("budmap_np_tanh", _loop)
_np_log10 = types.ExternalFunction("budmap_np_log10", _loop)
_np_power = types.ExternalFunction("budmap_np_power", _loop)
_cp = types.CPointer(types.int8)
_dtbsv = types.ExternalFunction("budmap_dtbsv", types.void(_cp, _cp, _cp, _ip, _ip, _dp, _ip, _dp, _ip))
_dgbtrs = types.ExternalFunction(
    "budmap_dgbtrs", types.void(types.CPointer(types.int8), _ip, _ip, _ip, _ip, _dp, _ip, _ip, _dp, _ip, _ip))

SHAPE, ARC = 0, 1
"""Problem kinds: a shape (6 states, no parameter), an arclength step (7 states, C0 unknown)."""

# the problem's dimensionless parameters, in this order (budmap.compiled.parameters)
C0, G, A0, DELTA, P, DKG, LAM0, EPS, A_MAX = range(9)
# an arclength step's constants: ds, C0 of the last point, the tangent's C0 component
DS, C1, TAU_C = range(3)

OWN_LU, LAPACK_LU, OWN_LU_OWN_SOLVES = range(3)
"""The banded linear solves: this file's dgbtf2 and dgbtrs with BLAS's dtbsv (the default: the
same factors and solutions as scipy's dgbtrf and dgbtrs bit for bit here, and faster), LAPACK's
dgbtrf and dgbtrs themselves, or this file's LU and solves throughout (the back substitution
then rounds unlike OpenBLAS's)."""

STATUS_TIME = 5
"""Returned status where the deadline passed (between Newton trials)."""

MAX_ITERATION = 10  # solve_bvp's: Newton solves (mesh refinements) before status 3
_SQRT_EPS = np.finfo(float).eps ** 0.5
_LOBATTO = (3 / 7) ** 0.5
_W_MIDDLE = 32 / 45
_W_LOBATTO = 49 / 90
_TWO_THIRDS = 2 / 3
WEIGHTS = np.array([1.0, 1.0, 1.0, 1.0, 0.0, 0.0])  # budmap.arclength.WEIGHTS (tests check they agree)
EDGE_OFFSETS = np.arange(-12.0, 12.0 + 1e-9, 0.05)  # budmap.mesh.check_points' edge mesh, in units of 1/g

_opts = dict(cache=True, error_model="numpy")


@njit(**_opts)
def _cpu_seconds():
    """This process's CPU time in seconds: C's clock(), which glibc reads from the clock
    time.process_time() reads (CLOCK_PROCESS_CPUTIME_ID), so budmap.solve.cpu_deadline applies."""
    return _clock() / 1e6


# --- the problems: right-hand sides, Jacobians, boundary conditions (budmap.helfrich) ---


@njit(**_opts)
def _profiles(prm, C, t):
    """budmap.helfrich.profiles at one point, with the preferred curvature C, from t = tanh(g (a -
    a0)) there (_tanh: numpy's)."""
    g = prm[G]
    step = 0.5 * (1.0 - t)
    dstep = -0.5 * g * (1.0 - t * t)
    c = 0.0
    dc = 0.0
    if C != 0.0:
        c = C * step
        dc = C * dstep
    b = 1.0
    db = 0.0
    if prm[DELTA] != 1.0:
        b = 1.0 + (prm[DELTA] - 1.0) * step
        db = (prm[DELTA] - 1.0) * dstep
    p = 0.0
    if prm[P] != 0.0:
        p = prm[P] * step
    dkg = 0.0
    ddkg = 0.0
    if prm[DKG] != 0.0:
        dkg = prm[DKG] * dstep
        ddkg = prm[DKG] * g * g * t * (1.0 - t * t)
    return t, step, dstep, c, dc, b, db, p, dkg, ddkg


@njit(**_opts)
def _ufunc(loop, x, out, x0=0.0, binary=False):
    """numpy's inner loop on contiguous x into out (binary: x0, broadcast, is the first input)."""
    first = np.empty(1)
    first[0] = x0
    ptrs = np.empty(3, dtype=np.uint64)
    steps = np.empty(3, dtype=np.int64)
    if binary:
        ptrs[0], ptrs[1], ptrs[2] = first.ctypes.data, x.ctypes.data, out.ctypes.data
        steps[0], steps[1], steps[2] = 0, 8, 8
    else:
        ptrs[0], ptrs[1] = x.ctypes.data, out.ctypes.data
        steps[0], steps[1] = 8, 8
    dims = np.empty(1, dtype=np.int64)
    dims[0] = x.shape[0]
    loop(ptrs.ctypes.data, dims.ctypes.data, steps.ctypes.data, 0)


@njit(**_opts)
def _tanh(prm, a):
    """tanh(g (a - a0)) at every point of a, by numpy's own tanh (its SIMD routine rounds some
    points differently from the C library's, and the numpy path's profiles use it)."""
    arg = np.empty(a.shape[0])
    for j in range(a.shape[0]):
        arg[j] = prm[G] * (a[j] - prm[A0])
    t = np.empty(a.shape[0])
    _ufunc(_np_tanh, arg, t)
    return t


@njit(**_opts)
def _profile_table(prm, a):
    """The profiles at every point of a that do not depend on C (columns: tanh, step, its
    derivative, b, b', p, kG', kG''), once per point set: a mesh's nodes and midpoints are
    evaluated at every Newton iteration."""
    return _table(prm, a, _tanh(prm, a), 0)


@njit(**_opts)
def _profile_tables(prm, a, b):
    """_profile_table of two point sets, numpy's tanh called once for both."""
    t = _tanh(prm, np.concatenate((a, b)))
    return _table(prm, a, t, 0), _table(prm, b, t, a.shape[0])


@njit(**_opts)
def _table(prm, a, tt, offset):
    out = np.empty((a.shape[0], 8))
    for j in range(a.shape[0]):
        t, step, dstep, _, _, b, db, p, dkg, ddkg = _profiles(prm, 0.0, tt[offset + j])
        out[j, 0] = t
        out[j, 1] = step
        out[j, 2] = dstep
        out[j, 3] = b
        out[j, 4] = db
        out[j, 5] = p
        out[j, 6] = dkg
        out[j, 7] = ddkg
    return out


@njit(**_opts)
def _at(pr, j, C):
    """_profiles at point j of a _profile_table, with the preferred curvature C."""
    step = pr[j, 1]
    dstep = pr[j, 2]
    c = 0.0
    dc = 0.0
    if C != 0.0:
        c = C * step
        dc = C * dstep
    return pr[j, 0], step, dstep, c, dc, pr[j, 3], pr[j, 4], pr[j, 5], pr[j, 6], pr[j, 7]


@njit(**_opts)
def _shape_rhs(prm, C, pr, u, f):
    """budmap.helfrich.rhs into f[:6] (u: (>= 6, m); pr: the points' _profile_table)."""
    rig = prm[DELTA] != 1.0
    press = prm[P] != 0.0
    gauss = prm[DKG] != 0.0
    for j in range(pr.shape[0]):
        _, _, _, c, dc, b, db, p, dkg, ddkg = _at(pr, j, C)
        x = u[0, j]
        psi = u[2, j]
        h = u[3, j]
        Lv = u[4, j]
        lam = u[5, j]
        s = np.sin(psi)
        co = np.cos(psi)
        q = h - s / x
        dh = h - c
        fH = Lv / (x * x) + dc
        fL = 2.0 * h * (dh * dh + lam / b) - 2.0 * dh * (h * h + q * q)
        fLAM = 2.0 * b * dh * dc
        if rig:
            fH -= db / b * dh
            fL -= db / b * Lv
            fLAM -= db * dh * dh
        if press:
            fL += p / b
        if gauss:
            fL -= ddkg / b * x * s + dkg / b * co * (2.0 * h - s / x)
            fLAM -= dkg * (h * h - q * q)
        f[0, j] = co / x
        f[1, j] = s / x
        f[2, j] = (2.0 * x * h - s) / (x * x)
        f[3, j] = fH
        f[4, j] = fL
        f[5, j] = fLAM


@njit(**_opts)
def _shape_jac(prm, C, pr, u, J):
    """budmap.helfrich.jac into J[:6, :6] (J: (m, n, n), point by point; zero elsewhere on entry)."""
    rig = prm[DELTA] != 1.0
    gauss = prm[DKG] != 0.0
    for j in range(pr.shape[0]):
        _, _, _, c, dc, b, db, p, dkg, ddkg = _at(pr, j, C)
        x = u[0, j]
        psi = u[2, j]
        h = u[3, j]
        Lv = u[4, j]
        lam = u[5, j]
        s = np.sin(psi)
        co = np.cos(psi)
        q = h - s / x
        dh = h - c
        x2 = x * x
        J[j, 0, 0] = -co / x2
        J[j, 0, 2] = -s / x
        J[j, 1, 0] = -s / x2
        J[j, 1, 2] = co / x
        J[j, 2, 0] = -2.0 * h / x2 + 2.0 * s / (x2 * x)
        J[j, 2, 2] = -co / x2
        J[j, 2, 3] = 2.0 / x
        J[j, 3, 0] = -2.0 * Lv / (x2 * x)
        J[j, 3, 4] = 1.0 / x2
        J[j, 4, 0] = -4.0 * dh * q * s / x2
        J[j, 4, 2] = 4.0 * dh * q * co / x
        J[j, 4, 3] = 2.0 * dh * dh + 2.0 * lam / b - 2.0 * h * h - 2.0 * q * q - 4.0 * dh * q
        J[j, 4, 5] = 2.0 * h / b
        J[j, 5, 3] = 2.0 * b * dc
        if rig:
            J[j, 3, 3] = -db / b
            J[j, 4, 4] = -db / b
            J[j, 5, 3] -= 2.0 * db * dh
        if gauss:
            J[j, 4, 0] -= ddkg / b * s + dkg / b * co * s / x2
            J[j, 4, 2] += -ddkg / b * x * co + dkg / b * (s * (2.0 * h - s / x) + co * co / x)
            J[j, 4, 3] -= 2.0 * dkg / b * co
            J[j, 5, 3] -= 2.0 * dkg * s / x
            J[j, 5, 0] += 2.0 * dkg * q * s / x2
            J[j, 5, 2] -= 2.0 * dkg * q * co / x


@njit(**_opts)
def _shape_dfdC0(prm, C, pr, u, out, col):
    """budmap.helfrich.dfdC0 into out[:, :6, col] (out: (m, n, k))."""
    for j in range(pr.shape[0]):
        _, step, dstep, c, dc, b, db, p, dkg, ddkg = _at(pr, j, C)
        x = u[0, j]
        psi = u[2, j]
        h = u[3, j]
        q = h - np.sin(psi) / x
        dh = h - c
        out[j, 0, col] = 0.0
        out[j, 1, col] = 0.0
        out[j, 2, col] = 0.0
        out[j, 3, col] = dstep + db / b * step
        out[j, 4, col] = step * (-4.0 * h * dh + 2.0 * (h * h + q * q))
        out[j, 5, col] = step * (2.0 * db * dh - 2.0 * b * dc) + dstep * 2.0 * b * dh


@njit(**_opts)
def _fun(kind, prm, arc, pr, y, p, u1, tau, f):
    """The right-hand side at points with _profile_table pr: a shape's, or an arclength step's
    (u1, tau: the last shape and the tangent there, budmap.arclength)."""
    if kind == SHAPE:
        _shape_rhs(prm, prm[C0], pr, y, f)
        return
    _shape_rhs(prm, p[0], pr, y, f)
    a_max = prm[A_MAX]
    for j in range(pr.shape[0]):
        acc = WEIGHTS[0] * (y[0, j] - u1[0, j]) * tau[0, j]
        for i in range(1, 6):
            acc = acc + WEIGHTS[i] * (y[i, j] - u1[i, j]) * tau[i, j]
        f[6, j] = acc / a_max


@njit(**_opts)
def _fun_jac(kind, prm, arc, pr, y, p, tau, J, Jp):
    """Analytic d f / d y into J (m, n, n) and d f / d p into Jp (m, n, k): point by point, each
    block contiguous (scipy's fun_jac returns (n, n, m))."""
    J[:] = 0.0
    if kind == SHAPE:
        _shape_jac(prm, prm[C0], pr, y, J)
        return
    _shape_jac(prm, p[0], pr, y, J)
    a_max = prm[A_MAX]
    for j in range(pr.shape[0]):
        for i in range(6):
            J[j, 6, i] = WEIGHTS[i] * tau[i, j] / a_max
    _shape_dfdC0(prm, p[0], pr, y, Jp, 0)
    for j in range(pr.shape[0]):
        Jp[j, 6, 0] = 0.0


@njit(**_opts)
def _bc(kind, prm, arc, ya, yb, p, out):
    out[0] = ya[0] - prm[EPS]
    out[1] = ya[2]
    out[2] = ya[4]
    out[3] = yb[1]
    out[4] = yb[2]
    out[5] = yb[5] - prm[LAM0]
    if kind == ARC:
        out[6] = ya[6]
        out[7] = yb[6] - arc[DS] + (p[0] - arc[C1]) * arc[TAU_C]


@njit(**_opts)
def _bc_jac(kind, arc, A, B, Dp):
    """budmap.helfrich.bc_jac (and budmap.arclength's, for an arclength step)."""
    A[:] = 0.0
    B[:] = 0.0
    Dp[:] = 0.0
    A[0, 0] = 1.0
    A[1, 2] = 1.0
    A[2, 4] = 1.0
    B[3, 1] = 1.0
    B[4, 2] = 1.0
    B[5, 5] = 1.0
    if kind == ARC:
        A[6, 6] = 1.0
        B[7, 6] = 1.0
        Dp[7, 0] = arc[TAU_C]


@njit(**_opts)
def _estimate_fun_jac(kind, prm, arc, pr, y, p, u1, tau, f0, J, Jp):
    """scipy's estimate_fun_jac (forward differences) into J and Jp (layout as _fun_jac's)."""
    n, m = y.shape
    f_new = np.empty((n, m))
    y_new = y.copy()
    for i in range(n):
        for j in range(m):
            y_new[i, j] = y[i, j] + _SQRT_EPS * (1.0 + np.abs(y[i, j]))
        _fun(kind, prm, arc, pr, y_new, p, u1, tau, f_new)
        for j in range(m):
            hi = y_new[i, j] - y[i, j]
            for r in range(n):
                J[j, r, i] = (f_new[r, j] - f0[r, j]) / hi
            y_new[i, j] = y[i, j]
    k = p.shape[0]
    p_new = p.copy()
    for i in range(k):
        p_new[i] = p[i] + _SQRT_EPS * (1.0 + np.abs(p[i]))
        hi = p_new[i] - p[i]
        _fun(kind, prm, arc, pr, y, p_new, u1, tau, f_new)
        for j in range(m):
            for r in range(n):
                Jp[j, r, i] = (f_new[r, j] - f0[r, j]) / hi
        p_new[i] = p[i]


@njit(**_opts)
def _estimate_bc_jac(kind, prm, arc, ya, yb, p, bc0, A, B, Dp):
    """scipy's estimate_bc_jac (forward differences) into A, B and Dp."""
    n = ya.shape[0]
    k = p.shape[0]
    bc_new = np.empty(n + k)
    ya_new = ya.copy()
    for i in range(n):
        ya_new[i] = ya[i] + _SQRT_EPS * (1.0 + np.abs(ya[i]))
        hi = ya_new[i] - ya[i]
        _bc(kind, prm, arc, ya_new, yb, p, bc_new)
        for r in range(n + k):
            A[r, i] = (bc_new[r] - bc0[r]) / hi
        ya_new[i] = ya[i]
    yb_new = yb.copy()
    for i in range(n):
        yb_new[i] = yb[i] + _SQRT_EPS * (1.0 + np.abs(yb[i]))
        hi = yb_new[i] - yb[i]
        _bc(kind, prm, arc, ya, yb_new, p, bc_new)
        for r in range(n + k):
            B[r, i] = (bc_new[r] - bc0[r]) / hi
        yb_new[i] = yb[i]
    p_new = p.copy()
    for i in range(k):
        p_new[i] = p[i] + _SQRT_EPS * (1.0 + np.abs(p[i]))
        hi = p_new[i] - p[i]
        _bc(kind, prm, arc, ya, yb, p_new, bc_new)
        for r in range(n + k):
            Dp[r, i] = (bc_new[r] - bc0[r]) / hi
        p_new[i] = p[i]


# --- the cubic interpolant: scipy.interpolate.PPoly's evaluation, coefficients (4, m - 1, n) ---


@njit(**_opts)
def _find_interval(xb, xval, prev):
    """scipy's find_interval_ascending (intervals closed on the left, the last on both sides)."""
    nx = xb.shape[0]
    a = xb[0]
    b = xb[nx - 1]
    interval = prev
    if interval < 0 or interval >= nx - 1:
        interval = 0
    if not (a <= xval <= b):
        if xval < a:
            interval = 0
        elif xval > b:
            interval = nx - 2
        else:
            interval = -1
    elif xval == b:
        interval = nx - 2
    elif xb[interval] <= xval < xb[interval + 1]:
        pass  # (sorted points: the same interval, or the next; a point lies in exactly one)
    elif interval + 2 < nx and xb[interval + 1] <= xval < xb[interval + 2]:
        interval += 1
    else:
        if xval >= xb[interval]:
            low = interval
            high = nx - 2
        else:
            low = 0
            high = interval
        if xval < xb[low + 1]:
            high = low
        while low < high:
            mid = (high + low) // 2
            if xval < xb[mid]:
                high = mid
            elif xval >= xb[mid + 1]:
                low = mid + 1
            else:
                low = mid
                break
        interval = low
    return interval


@njit(**_opts)
def _spline_eval(xb, c, pts, dx, ncomp, out):
    """out[:ncomp, i] = the interpolant (dx = 0) or its derivative (dx = 1) at pts[i],
    extrapolated outside: scipy's evaluate_poly1 for cubics, unrolled in its order of operations
    (sum of c[3 - k] s^k, the powers built by repeated products)."""
    interval = 0
    for ip in range(pts.shape[0]):
        i = _find_interval(xb, pts[ip], interval)
        if i < 0:
            for jp in range(ncomp):
                out[jp, ip] = np.nan
            continue
        interval = i
        s = pts[ip] - xb[i]
        s2 = s * s
        if dx == 0:
            s3 = s2 * s
            for jp in range(ncomp):
                out[jp, ip] = 0.0 + c[3, i, jp] + c[2, i, jp] * s + c[1, i, jp] * s2 + c[0, i, jp] * s3
        else:
            for jp in range(ncomp):
                out[jp, ip] = 0.0 + c[2, i, jp] + c[1, i, jp] * s * 2.0 + c[0, i, jp] * s2 * 3.0


@njit(**_opts)
def _spline_eval2(xb, c, pts, ncomp, out, dout):
    """_spline_eval's values and derivatives together (one interval search per point)."""
    interval = 0
    for ip in range(pts.shape[0]):
        i = _find_interval(xb, pts[ip], interval)
        if i < 0:
            for jp in range(ncomp):
                out[jp, ip] = np.nan
                dout[jp, ip] = np.nan
            continue
        interval = i
        s = pts[ip] - xb[i]
        s2 = s * s
        s3 = s2 * s
        for jp in range(ncomp):
            out[jp, ip] = 0.0 + c[3, i, jp] + c[2, i, jp] * s + c[1, i, jp] * s2 + c[0, i, jp] * s3
            dout[jp, ip] = 0.0 + c[2, i, jp] + c[1, i, jp] * s * 2.0 + c[0, i, jp] * s2 * 3.0


@njit(**_opts)
def spline_values(xb, c, pts, dx):
    """The interpolant (xb, c) at pts, shape (n, len(pts)): scipy PPoly(pts, dx), bitwise."""
    out = np.empty((c.shape[2], pts.shape[0]))
    _spline_eval(xb, c, pts, dx, c.shape[2], out)
    return out


@njit(**_opts)
def _create_spline(y, yp, h):
    """scipy's create_spline: the C1 cubic through y with slopes yp, coefficients (4, m - 1, n)."""
    n, m = y.shape
    c = np.empty((4, m - 1, n))
    for s in range(n):
        for i in range(m - 1):
            slope = (y[s, i + 1] - y[s, i]) / h[i]
            t = (yp[s, i] + yp[s, i + 1] - 2 * slope) / h[i]
            c[0, i, s] = t / h[i]
            c[1, i, s] = (slope - yp[s, i]) / h[i] - t
            c[2, i, s] = yp[s, i]
            c[3, i, s] = y[s, i]
    return c


@njit(**_opts)
def _arc_aux(kind, arc_x1, arc_c1, arc_x0, arc_c0, norm, pts):
    """The last shape u1 and the tangent (u1 - u0) / norm at pts (arclength steps only)."""
    if kind != ARC:
        return np.empty((0, 0)), np.empty((0, 0))
    u1 = np.empty((6, pts.shape[0]))
    u0 = np.empty((6, pts.shape[0]))
    _spline_eval(arc_x1, arc_c1, pts, 0, 6, u1)
    _spline_eval(arc_x0, arc_c0, pts, 0, 6, u0)
    tau = np.empty((6, pts.shape[0]))
    for i in range(6):
        for j in range(pts.shape[0]):
            tau[i, j] = (u1[i, j] - u0[i, j]) / norm
    return u1, tau


# --- collocation, the banded system, Newton (budmap.bvp) ---


@njit(**_opts)
def _collocation(kind, prm, arc, x, h, xm, y, p, aux, col_res, y_mid, f, f_mid):
    """scipy's collocation_fun: residuals at the midpoints (into col_res), y and f there, f at x."""
    n, m = y.shape
    _fun(kind, prm, arc, aux[4], y, p, aux[0], aux[1], f)
    for s in range(n):
        for i in range(m - 1):
            y_mid[s, i] = 0.5 * (y[s, i + 1] + y[s, i]) - 0.125 * h[i] * (f[s, i + 1] - f[s, i])
    _fun(kind, prm, arc, aux[5], y_mid, p, aux[2], aux[3], f_mid)
    for s in range(n):
        for i in range(m - 1):
            col_res[s, i] = y[s, i + 1] - y[s, i] - h[i] / 6 * (f[s, i] + f[s, i + 1] + 4 * f_mid[s, i])


@njit(**_opts)
def _layout(kind, n, k):
    """Which conditions hold at a (budmap.bvp._separated, here known per problem)."""
    at_a = np.zeros(n + k, dtype=np.bool_)
    at_a[0] = at_a[1] = at_a[2] = True
    if kind == ARC:
        at_a[6] = True
    return at_a


@njit(**_opts)
def _block_product(A, i, B, ib, tmp):
    """tmp = A[i] @ B[ib] (n x n blocks), each entry summed over t in order, as einsum does."""
    n = tmp.shape[0]
    tmp[:] = 0.0
    for r in range(n):
        for t in range(n):
            art = A[i, r, t]
            if art != 0.0:  # (most of the Jacobian is zero: skipping a zero term changes no sum)
                for c in range(n):
                    tmp[r, c] += art * B[ib, t, c]


@njit(**_opts)
def _assemble(n, k, m, h, at_a, dfy, dfym, dfp, dfpm, A, B, Dp, ab, kl, ku):
    """The banded collocation matrix (budmap.bvp.BandedSystem, scipy's block formulas) into ab,
    LAPACK band storage column-major: row i, column j of the matrix at ab[j, kl + ku + i - j]."""
    N = n + k
    ld = ab.shape[1]
    a = ab.reshape(-1)
    a[:] = 0.0
    n_a = 0
    for r in range(n + k):
        if at_a[r]:
            n_a += 1
    base = kl + ku
    tmp = np.empty((n, n))
    for i in range(m - 1):
        hi = h[i]
        h6 = hi / 6
        h12 = hi * hi / 12
        row0 = n_a + i * N
        # d0 = -I - h/6 (J_i + 2 J_mid) - h^2/12 J_mid J_i
        _block_product(dfym, i, dfy, i, tmp)
        for c in range(n):
            col = i * N + c
            at = np.uint64(col * ld + base + row0 - col)  # flat index of (row0, col)
            for r in range(n):
                eye = -1.0 if r == c else -0.0
                a[at + np.uint64(r)] = eye - h6 * (dfy[i, r, c] + 2 * dfym[i, r, c]) - h12 * tmp[r, c]
        # d1 = I - h/6 (J_{i+1} + 2 J_mid) + h^2/12 J_mid J_{i+1}
        _block_product(dfym, i, dfy, i + 1, tmp)
        for c in range(n):
            col = (i + 1) * N + c
            at = np.uint64(col * ld + base + row0 - col)
            for r in range(n):
                eye = 1.0 if r == c else 0.0
                a[at + np.uint64(r)] = eye - h6 * (dfy[i + 1, r, c] + 2 * dfym[i, r, c]) + h12 * tmp[r, c]
        if k:
            # dp = -h/6 (Jp_i + Jp_{i+1} + 4 (Jp_mid + h/8 J_mid (Jp_i - Jp_{i+1})))
            h8 = 0.125 * hi
            mh6 = -hi / 6
            for jp in range(k):
                col = i * N + n + jp
                at = np.uint64(col * ld + base + row0 - col)
                for r in range(n):
                    acc = 0.0
                    for t in range(n):
                        acc += dfym[i, r, t] * (dfp[i, t, jp] - dfp[i + 1, t, jp])
                    mid = dfpm[i, r, jp] + h8 * acc
                    a[at + np.uint64(r)] = mh6 * (dfp[i, r, jp] + dfp[i + 1, r, jp] + 4 * mid)
            # the parameter copies: q_{i+1} - q_i = 0
            for jp in range(k):
                row = row0 + n + jp
                col = i * N + n + jp
                ab[col, base + row - col] = -1.0
                col = (i + 1) * N + n + jp
                ab[col, base + row - col] = 1.0
    # the conditions: at a on node 0 (first rows), at b on node m - 1 (last rows)
    ra = 0
    rb = (m - 1) * N + n_a
    for r in range(n + k):
        if at_a[r]:
            row = ra
            ra += 1
            node = 0
        else:
            row = rb
            rb += 1
            node = m - 1
        for c in range(n):
            col = node * N + c
            ab[col, base + row - col] = A[r, c] if at_a[r] else B[r, c]
        for jp in range(k):
            col = node * N + n + jp
            ab[col, base + row - col] = Dp[r, jp]


@njit(**_opts)
def _band_solve(n, k, m, at_a, ab, kl, ku, piv, col_res, bc_res, rhs, step, linsolve):
    """The Newton step for these residuals (scipy's order: collocation F-ordered, then the
    conditions) through the factors in ab: step = (y step node by node, p step)."""
    N = n + k
    size = m * N
    rhs[:] = 0.0
    n_a = 0
    for r in range(n + k):
        if at_a[r]:
            n_a += 1
    for i in range(m - 1):
        for s in range(n):
            rhs[n_a + i * N + s] = col_res[s, i]
    ra = 0
    rb = (m - 1) * N + n_a
    for r in range(n + k):
        if at_a[r]:
            rhs[ra] = bc_res[r]
            ra += 1
        else:
            rhs[rb] = bc_res[r]
            rb += 1
    if linsolve == OWN_LU:
        _gbtrs(ab, kl, ku, piv, rhs, True)
    elif linsolve == LAPACK_LU:
        ints = np.empty(8, dtype=np.int32)
        ints[0] = size
        ints[1] = kl
        ints[2] = ku
        ints[3] = 1
        ints[4] = ab.shape[1]
        ints[5] = size
        ints[6] = 0
        trans = np.empty(1, dtype=np.int8)
        trans[0] = 78  # 'N'
        _dgbtrs(trans.ctypes, ints[0:].ctypes, ints[1:].ctypes, ints[2:].ctypes, ints[3:].ctypes, ab.ctypes,
                ints[4:].ctypes, piv.ctypes, rhs.ctypes, ints[5:].ctypes, ints[6:].ctypes)
    else:
        _gbtrs(ab, kl, ku, piv, rhs, False)
    for i in range(m):
        for s in range(n):
            step[i * n + s] = rhs[i * N + s]
    for jp in range(k):
        step[m * n + jp] = rhs[n + jp]


@njit(**_opts)
def _band_factor(ab, kl, ku, piv, linsolve):
    """The banded LU in place (LAPACK's dgbtrf, or _gbtf2); its info (> 0: singular)."""
    if linsolve != LAPACK_LU:
        return _gbtf2(ab, kl, ku, piv)
    ints = np.empty(6, dtype=np.int32)
    ints[0] = ab.shape[0]
    ints[1] = ab.shape[0]
    ints[2] = kl
    ints[3] = ku
    ints[4] = ab.shape[1]
    ints[5] = 0
    _dgbtrf(ints[0:].ctypes, ints[1:].ctypes, ints[2:].ctypes, ints[3:].ctypes, ab.ctypes, ints[4:].ctypes,
            piv.ctypes, ints[5:].ctypes)
    return ints[5]


@njit(**_opts)
def _gbtf2(ab, kl, ku, piv):
    """LAPACK's dgbtf2 (what dgbtrf runs at these bandwidths), column by column: partial
    pivoting, multipliers scaled by the pivot's reciprocal, the rank-one update within the band
    as dger does it (a + (-u) l, no fused multiply-add). On the machine it was written on its
    factors equal scipy's dgbtrf's bit for bit (tests/test_kernel.py). Stops at the first zero
    pivot (the system is then singular and not solved). piv: 1-based, as LAPACK's.

    ab: (size, 2 kl + ku + 1), row j the band of column j (LAPACK's column-major storage)."""
    n = ab.shape[0]
    ld = ab.shape[1]
    a = ab.reshape(-1)
    kv = ku + kl
    for j in range(ku + 1, min(kv, n)):
        for i in range(kv - j, kl):
            a[j * ld + i] = 0.0
    ju = 0
    for j in range(n):
        if j + kv < n:
            for i in range(kl):
                a[(j + kv) * ld + i] = 0.0
        km = min(kl, n - 1 - j)
        cj = j * ld + kv  # the diagonal of column j
        jp = 0
        dmax = np.abs(a[cj])
        for i in range(1, km + 1):
            v = np.abs(a[cj + i])
            if v > dmax:
                dmax = v
                jp = i
        piv[j] = j + jp + 1
        if a[cj + jp] == 0.0:
            return j + 1
        ju = max(ju, min(j + ku + jp, n - 1))
        if jp != 0:
            for c in range(j, ju + 1):
                base = c * ld + kv - (c - j)
                t = a[base + jp]
                a[base + jp] = a[base]
                a[base] = t
        if km > 0:
            rcp = 1.0 / a[cj]
            for i in range(1, km + 1):
                a[cj + i] *= rcp
            # (unsigned indices: numba then drops its negative-index wraparound, and the loop vectorises)
            ucj = np.uint64(cj)
            for c in range(j + 1, ju + 1):
                base = np.uint64(c * ld + kv - (c - j))
                yc = -1.0 * a[base]
                if yc != 0.0:  # (a zero of U's row changes nothing below it)
                    for i in range(np.uint64(1), np.uint64(km + 1)):
                        a[base + i] = a[base + i] + yc * a[ucj + i]
    return 0


@njit(**_opts)
def _gbtrs(ab, kl, ku, piv, b, blas_u):
    """LAPACK's dgbtrs (no transpose, one right-hand side) on _gbtf2's factors, in place: the
    row interchanges and unit-lower eliminations as dger does them, then the back substitution:
    blas_u, BLAS's dtbsv itself (then bit for bit dgbtrs), else by columns as reference dtbsv
    does (OpenBLAS's rounds differently)."""
    n = ab.shape[0]
    ld = ab.shape[1]
    a = ab.reshape(-1)
    kd = ku + kl
    for j in range(n - 1):
        lm = min(kl, n - 1 - j)
        l = piv[j] - 1
        if l != j:
            t = b[l]
            b[l] = b[j]
            b[j] = t
        da = -1.0 * b[j]
        base = np.uint64(j * ld + kd)
        uj = np.uint64(j)
        for i in range(np.uint64(1), np.uint64(lm + 1)):
            b[uj + i] = b[uj + i] + da * a[base + i]
    if blas_u:
        ints = np.empty(4, dtype=np.int32)
        ints[0] = n
        ints[1] = kd
        ints[2] = ld
        ints[3] = 1
        chars = np.empty(3, dtype=np.int8)
        chars[0] = 85  # 'U'
        chars[1] = 78  # 'N'
        chars[2] = 78  # 'N'
        _dtbsv(chars[0:].ctypes, chars[1:].ctypes, chars[2:].ctypes, ints[0:].ctypes, ints[1:].ctypes, ab.ctypes,
               ints[2:].ctypes, b.ctypes, ints[3:].ctypes)
        return
    for i in range(n - 1, -1, -1):
        b[i] = b[i] / a[i * ld + kd]
        length = min(i, kd)
        da = -b[i]
        base = np.uint64(i * ld + kd - length)
        r0 = np.uint64(i - length)
        for t in range(np.uint64(length)):
            b[r0 + t] = b[r0 + t] + da * a[base + t]


@njit(**_opts)
def _all_converged(col_res, f_mid, tol_r, bc_res, bc_tol):
    n, m1 = col_res.shape
    for s in range(n):
        for i in range(m1):
            if not (np.abs(col_res[s, i]) < tol_r[i] * (1 + np.abs(f_mid[s, i]))):
                return False
    for r in range(bc_res.shape[0]):
        if not (np.abs(bc_res[r]) < bc_tol):
            return False
    return True


@njit(**_opts)
def _newton(kind, prm, arc, x, h, xm, aux, y, p, bvp_tol, bc_tol, stall, analytic, deadline, work, linsolve):
    """budmap.bvp._solve_newton (scipy's damped Newton, affine-invariant criterion).

    Returns y, p, singular, whether the step stalled (stall > 0, as budmap.bvp's stall), whether
    the deadline passed, and the residuals at the returned (y, p): col_res, y_mid, f, f_mid, bc_res.
    work[0] counts Jacobian evaluations times points (analytic Jacobians only, as budmap.solve).
    """
    n, m = y.shape
    k = p.shape[0]
    N = n + k
    tol_r = np.empty(m - 1)
    for i in range(m - 1):
        tol_r[i] = _TWO_THIRDS * h[i] * 5e-2 * bvp_tol
    max_njev, max_iter, sigma, tau, n_trial = 4, 8, 0.2, 0.5, 4

    at_a = _layout(kind, n, k)
    n_a = 3 if kind == SHAPE else 4
    kl = max(n_a + n - 1, N - 1)
    ku = max(N + n - 1 - n_a, N - 1)
    size = m * N
    ab = np.empty((size, 2 * kl + ku + 1))
    piv = np.empty(size, dtype=np.int32)
    rhs = np.empty(size)
    dfy = np.zeros((m, n, n))
    dfym = np.zeros((m - 1, n, n))
    dfp = np.zeros((m, n, k))
    dfpm = np.zeros((m - 1, n, k))
    A = np.zeros((n + k, n))
    B = np.zeros((n + k, n))
    Dp = np.zeros((n + k, k))

    col_res = np.empty((n, m - 1))
    y_mid = np.empty((n, m - 1))
    f = np.empty((n, m))
    f_mid = np.empty((n, m - 1))
    bc_res = np.empty(n + k)
    step = np.empty(m * n + k)
    step_new = np.empty(m * n + k)
    y_new = np.empty((n, m))
    p_new = np.empty(k)

    if deadline < np.inf and _cpu_seconds() > deadline:
        return y, p, False, False, True, col_res, y_mid, f, f_mid, bc_res
    _collocation(kind, prm, arc, x, h, xm, y, p, aux, col_res, y_mid, f, f_mid)
    _bc(kind, prm, arc, y[:, 0], y[:, m - 1], p, bc_res)

    njev = 0
    singular = False
    recompute_jac = True
    cost = 0.0
    cost0 = 0.0
    cost_new = 0.0
    for _ in range(max_iter):
        if recompute_jac:
            if stall > 0 and njev == 1 and cost_new > stall * cost0:
                return y, p, singular, True, False, col_res, y_mid, f, f_mid, bc_res
            njev += 1
            if analytic:
                _fun_jac(kind, prm, arc, aux[4], y, p, aux[1], dfy, dfp)
                _fun_jac(kind, prm, arc, aux[5], y_mid, p, aux[3], dfym, dfpm)
                work[0] += m + (m - 1)
                _bc_jac(kind, arc, A, B, Dp)
            else:
                _estimate_fun_jac(kind, prm, arc, aux[4], y, p, aux[0], aux[1], f, dfy, dfp)
                _estimate_fun_jac(kind, prm, arc, aux[5], y_mid, p, aux[2], aux[3], f_mid, dfym, dfpm)
                _estimate_bc_jac(kind, prm, arc, y[:, 0].copy(), y[:, m - 1].copy(), p, bc_res, A, B, Dp)
            _assemble(n, k, m, h, at_a, dfy, dfym, dfp, dfpm, A, B, Dp, ab, kl, ku)
            if _band_factor(ab, kl, ku, piv, linsolve) > 0:
                singular = True
                break
            _band_solve(n, k, m, at_a, ab, kl, ku, piv, col_res, bc_res, rhs, step, linsolve)
            cost = np.dot(step, step)
            if njev == 1:
                cost0 = cost

        alpha = 1.0
        for trial in range(n_trial + 1):
            for s in range(n):
                for i in range(m):
                    y_new[s, i] = y[s, i] - alpha * step[i * n + s]
            for jp in range(k):
                p_new[jp] = p[jp] - alpha * step[m * n + jp]
            if deadline < np.inf and _cpu_seconds() > deadline:
                return y_new, p_new, singular, False, True, col_res, y_mid, f, f_mid, bc_res
            _collocation(kind, prm, arc, x, h, xm, y_new, p_new, aux, col_res, y_mid, f, f_mid)
            _bc(kind, prm, arc, y_new[:, 0], y_new[:, m - 1], p_new, bc_res)
            _band_solve(n, k, m, at_a, ab, kl, ku, piv, col_res, bc_res, rhs, step_new, linsolve)
            cost_new = np.dot(step_new, step_new)
            if cost_new < (1 - 2 * alpha * sigma) * cost:
                break
            if trial < n_trial:
                alpha *= tau

        y, y_new = y_new, y
        p, p_new = p_new, p
        if njev == max_njev:
            break
        if _all_converged(col_res, f_mid, tol_r, bc_res, bc_tol):
            break
        if alpha == 1:
            step, step_new = step_new, step
            cost = cost_new
            recompute_jac = False
        else:
            recompute_jac = True
    return y, p, singular, False, False, col_res, y_mid, f, f_mid, bc_res


@njit(**_opts)
def _rms_residuals(kind, prm, arc, arc_x1, arc_c1, arc_x0, arc_c0, norm, x, h, p, c, r_middle, f_middle):
    """scipy's estimate_rms_residuals (5-point Lobatto quadrature of the relative residual)."""
    n = c.shape[2]
    m1 = h.shape[0]
    x1 = np.empty(m1)
    x2 = np.empty(m1)
    for i in range(m1):
        xmid = x[i] + 0.5 * h[i]
        s = 0.5 * h[i] * _LOBATTO
        x1[i] = xmid + s
        x2[i] = xmid - s
    y1 = np.empty((n, m1))
    y2 = np.empty((n, m1))
    d1 = np.empty((n, m1))
    d2 = np.empty((n, m1))
    _spline_eval2(x, c, x1, n, y1, d1)
    _spline_eval2(x, c, x2, n, y2, d2)
    f1 = np.empty((n, m1))
    f2 = np.empty((n, m1))
    u1a, taua = _arc_aux(kind, arc_x1, arc_c1, arc_x0, arc_c0, norm, x1)
    u1b, taub = _arc_aux(kind, arc_x1, arc_c1, arc_x0, arc_c0, norm, x2)
    pr1, pr2 = _profile_tables(prm, x1, x2)
    _fun(kind, prm, arc, pr1, y1, p, u1a, taua, f1)
    _fun(kind, prm, arc, pr2, y2, p, u1b, taub, f2)
    out = np.empty(m1)
    for i in range(m1):
        s1 = 0.0
        s2 = 0.0
        sm = 0.0
        for r in range(n):
            v1 = (d1[r, i] - f1[r, i]) / (1 + np.abs(f1[r, i]))
            v2 = (d2[r, i] - f2[r, i]) / (1 + np.abs(f2[r, i]))
            vm = r_middle[r, i] / (1 + np.abs(f_middle[r, i]))
            s1 = s1 + v1 * v1
            s2 = s2 + v2 * v2
            sm = sm + vm * vm
        out[i] = np.sqrt(0.5 * (_W_MIDDLE * sm + _W_LOBATTO * (s1 + s2)))
    return out


@njit(**_opts)
def _modify_mesh(x, rms_res, tol):
    """scipy's modify_mesh: one node into intervals with tol < rms < 100 tol, two where larger."""
    m1 = rms_res.shape[0]
    extra = 0
    for i in range(m1):
        if rms_res[i] >= 100 * tol:
            extra += 2
        elif rms_res[i] > tol:
            extra += 1
    out = np.empty(x.shape[0] + extra)
    j = 0
    for i in range(m1):
        out[j] = x[i]
        j += 1
        if rms_res[i] >= 100 * tol:
            out[j] = (2 * x[i] + x[i + 1]) / 3
            out[j + 1] = (x[i] + 2 * x[i + 1]) / 3
            j += 2
        elif rms_res[i] > tol:
            out[j] = 0.5 * (x[i] + x[i + 1])
            j += 1
    out[j] = x[m1]
    return np.sort(out)


@njit(**_opts)
def solve_bvp(kind, prm, arc, arc_x1, arc_c1, arc_x0, arc_c0, norm, x, y, p, tol, bc_tol, max_nodes,
              stall, analytic, deadline, linsolve):
    """budmap.bvp.solve_bvp for a shape (kind SHAPE) or an arclength step (kind ARC).

    arc: (ds, C0 of the last point, the tangent's C0 component); arc_x1, arc_c1 / arc_x0, arc_c0:
    the last two shapes' interpolants (breakpoints, coefficients (4, m - 1, >= 6)); norm: the
    secant's norm. stall: budmap.bvp.solve_bvp's stall (0: none); deadline: a time.process_time()
    past which the solve stops (status STATUS_TIME), checked before every Newton trial; linsolve:
    OWN_LU (the default: _gbtf2, then LAPACK's dgbtrs), LAPACK_LU (dgbtrf and dgbtrs) or
    OWN_LU_OWN_SOLVES (_gbtf2 and _gbtrs; docs/solver.md compares them).

    Returns status (scipy's 0-3, 4 stalled, STATUS_TIME), x, y, the slopes f at x, p, the
    interpolant's coefficients (4, m - 1, n), the rms residuals, the Newton solves (niter) and
    the analytic Jacobian's points (work).
    """
    n, m = y.shape
    work = np.zeros(1, dtype=np.int64)
    iteration = 0
    status = 0
    h = np.diff(x)
    while True:
        m = x.shape[0]
        xm = np.empty(m - 1)
        for i in range(m - 1):
            xm[i] = x[i] + 0.5 * h[i]
        u1n, taun = _arc_aux(kind, arc_x1, arc_c1, arc_x0, arc_c0, norm, x)
        u1m, taum = _arc_aux(kind, arc_x1, arc_c1, arc_x0, arc_c0, norm, xm)
        prn, prm_mid = _profile_tables(prm, x, xm)
        aux = (u1n, taun, u1m, taum, prn, prm_mid)
        y, p, singular, stalled, timed_out, col_res, y_mid, f, f_mid, bc_res = _newton(
            kind, prm, arc, x, h, xm, aux, y, p, tol, bc_tol, stall if iteration == 0 else 0.0, analytic,
            deadline, work, linsolve)
        iteration += 1
        if timed_out:
            return STATUS_TIME, x, y, f, p, np.empty((4, 0, n)), np.empty(0), iteration, work[0]
        if stalled:
            return 4, x, y, f, p, np.empty((4, 0, n)), np.empty(0), iteration, work[0]
        max_bc_res = np.max(np.abs(bc_res))
        r_middle = 1.5 * col_res
        for s in range(n):
            for i in range(m - 1):
                r_middle[s, i] = r_middle[s, i] / h[i]
        c = _create_spline(y, f, h)
        rms_res = _rms_residuals(kind, prm, arc, arc_x1, arc_c1, arc_x0, arc_c0, norm, x, h, p, c, r_middle, f_mid)
        if singular:
            status = 2
            break
        nodes_added = 0
        for i in range(m - 1):
            if rms_res[i] >= 100 * tol:
                nodes_added += 2
            elif rms_res[i] > tol:
                nodes_added += 1
        if m + nodes_added > max_nodes:
            status = 1
            break
        if nodes_added > 0:
            x_old = x
            x = _modify_mesh(x_old, rms_res, tol)
            h = np.diff(x)
            y = spline_values(x_old, c, x, 0)
        elif max_bc_res <= bc_tol:
            status = 0
            break
        elif iteration >= MAX_ITERATION:
            status = 3
            break
    return status, x, y, f, p, c, rms_res, iteration, work[0]


# --- the a-posteriori check (budmap.mesh.check_points, budmap.solve.check_residual) ---

POLE_START = 9  # prm index: POLE_SPAN * eps^2, computed by the caller as budmap.mesh does


@njit(**_opts)
def check_points(prm, offsets, nodes):
    """budmap.mesh.check_points (3 per interval): interior points, the edge mesh (offsets / g
    about a0) and 40 geometric pole points, sorted, distinct, inside (0, a_max): np.unique of
    the three, here merged (each is sorted as built; checked, else sorted)."""
    m = nodes.shape[0]
    inner = np.empty(3 * (m - 1))
    for i in range(m - 1):
        d = nodes[i + 1] - nodes[i]
        for kk in range(3):
            inner[3 * i + kk] = nodes[i] + (kk + 1) / 4 * d
    edge = np.empty(offsets.shape[0])
    for i in range(offsets.shape[0]):
        edge[i] = prm[A0] + offsets[i] / prm[G]
    # numpy's geomspace itself (its log10 and power round some points unlike the C library's)
    start = prm[POLE_START]
    stop = max(nodes[1], 2 * start)
    # np.geomspace(start, stop, 40)'s own steps, with numpy's log10 and power
    ends = np.empty(2)
    ends[0] = start
    ends[1] = stop
    lg = np.empty(2)
    _ufunc(_np_log10, ends, lg)
    expo = np.empty(40)
    step = (lg[1] - lg[0]) / 39
    for i in range(40):
        expo[i] = i * step + lg[0]
    expo[39] = lg[1]
    pole = np.empty(40)
    _ufunc(_np_power, expo, pole, 10.0, True)
    pole[0] = start
    pole[39] = stop
    for seq in (inner, edge, pole):
        for i in range(seq.shape[0] - 1):
            if not seq[i] <= seq[i + 1]:
                seq.sort()
                break
    out = np.empty(inner.shape[0] + edge.shape[0] + 40)
    n = 0
    i = j = k = 0
    a_max = prm[A_MAX]
    while i < inner.shape[0] or j < edge.shape[0] or k < 40:
        v = np.inf
        if i < inner.shape[0]:
            v = inner[i]
        if j < edge.shape[0] and edge[j] < v:
            v = edge[j]
        if k < 40 and pole[k] < v:
            v = pole[k]
        while i < inner.shape[0] and inner[i] == v:
            i += 1
        while j < edge.shape[0] and edge[j] == v:
            j += 1
        while k < 40 and pole[k] == v:
            k += 1
        if v > 0.0 and v < a_max and (n == 0 or out[n - 1] != v):
            out[n] = v
            n += 1
    return out[:n].copy()


@njit(**_opts)
def check_residual(prm, offsets, xb, c, nodes):
    """Max relative residual |u' - f(u)| / (1 + |f(u)|) of the interpolant (xb, c) (its first six
    components) at check_points, the points and the per-point maximum (non-finite: inf)."""
    pts = check_points(prm, offsets, nodes)
    npt = pts.shape[0]
    u = np.empty((6, npt))
    du = np.empty((6, npt))
    f = np.empty((6, npt))
    _spline_eval2(xb, c, pts, 6, u, du)
    _shape_rhs(prm, prm[C0], _profile_table(prm, pts), u, f)
    r, worst = _residuals(u, du, f)
    return worst, pts, r


@njit(**_opts)
def check_and_summarise(prm, offsets, xb, c, nodes, R0, n_profile, tol):
    """check_residual, and where the shape passes (max <= tol) summary's numbers as well, from
    the same evaluations (the check points' values, merged with the nodes'). Returns the check's
    three values, whether the summary was made, then summary's six."""
    pts = check_points(prm, offsets, nodes)
    npt = pts.shape[0]
    u = np.empty((6, npt))
    du = np.empty((6, npt))
    f = np.empty((6, npt))
    _spline_eval2(xb, c, pts, 6, u, du)
    prp, prn = _profile_tables(prm, pts, nodes)
    _shape_rhs(prm, prm[C0], prp, u, f)
    r, worst = _residuals(u, du, f)
    if not worst <= tol:
        return worst, pts, r, False, np.nan, np.nan, np.nan, np.nan, np.empty(0), np.empty(0)
    # the dense samples: np.unique(nodes + check points), each point's values evaluated once
    na = nodes.shape[0]
    un = np.empty((6, na))
    _spline_eval(xb, c, nodes, 0, 6, un)
    a = np.empty(na + npt)
    ud = np.empty((6, na + npt))
    td = np.empty(na + npt)
    i = 0
    j = 0
    k = 0
    while i < na or j < npt:
        if j >= npt or (i < na and nodes[i] < pts[j]):
            a[k] = nodes[i]
            td[k] = prn[i, 0]
            for q in range(6):
                ud[q, k] = un[q, i]
            i += 1
        else:
            a[k] = pts[j]
            td[k] = prp[j, 0]
            for q in range(6):
                ud[q, k] = u[q, j]
            if i < na and nodes[i] == pts[j]:
                i += 1
            j += 1
        k += 1
    max_psi, neck, height, energy, rp, zp = _summarise(prm, a[:k], ud[:, :k], td[:k], R0, n_profile)
    return worst, pts, r, True, max_psi, neck, height, energy, rp, zp


@njit(**_opts)
def _residuals(u, du, f):
    npt = u.shape[1]
    r = np.empty(npt)
    worst = -np.inf
    for j in range(npt):
        # np.max over the components, any non-finite one making the point's residual inf
        v = 0.0
        finite = True
        for i in range(6):
            w = np.abs(du[i, j] - f[i, j]) / (1.0 + np.abs(f[i, j]))
            if not np.isfinite(w):
                finite = False
            elif i == 0 or w > v:
                v = w
        r[j] = v if finite else np.inf
        if r[j] > worst:
            worst = r[j]
    return r, worst


# --- what a record keeps of a shape (budmap.shapes.summarise, crosses_itself) ---


@njit(**_opts)
def _interp(xq, xp, fp, out):
    """numpy's interp (xp ascending; ends clamped), its formula and its choice of interval."""
    n = xp.shape[0]
    j = 0
    for i in range(xq.shape[0]):
        v = xq[i]
        if np.isnan(v):
            out[i] = v
            continue
        if v < xp[0]:
            out[i] = fp[0]
            continue
        if v > xp[n - 1]:
            out[i] = fp[n - 1]
            continue
        # the last j with xp[j] <= v
        if not (xp[j] <= v):
            j = 0
        while j + 1 < n and xp[j + 1] <= v:
            j += 1
        if j == n - 1 or xp[j] == v:
            out[i] = fp[j]
        else:
            slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])
            r = slope * (v - xp[j]) + fp[j]
            if np.isnan(r):
                r = slope * (v - xp[j + 1]) + fp[j + 1]
                if np.isnan(r) and fp[j] == fp[j + 1]:
                    r = fp[j]
            out[i] = r


@njit(**_opts)
def _block_sum(v, lo, n):
    """numpy's pairwise_sum on n <= 128 doubles from v[lo]: 8 accumulators, then the rest."""
    if n < 8:
        res = 0.0
        for i in range(lo, lo + n):
            res += v[i]
        return res
    r0, r1, r2, r3 = v[lo], v[lo + 1], v[lo + 2], v[lo + 3]
    r4, r5, r6, r7 = v[lo + 4], v[lo + 5], v[lo + 6], v[lo + 7]
    i = 8
    while i < n - (n % 8):
        j = lo + i
        r0 += v[j]
        r1 += v[j + 1]
        r2 += v[j + 2]
        r3 += v[j + 3]
        r4 += v[j + 4]
        r5 += v[j + 5]
        r6 += v[j + 6]
        r7 += v[j + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += v[lo + i]
        i += 1
    return res


@njit(**_opts)
def _pairwise_sum(v, lo, n):
    """numpy's sum of n doubles from v[lo]: halves (rounded down to multiples of 8) summed
    recursively above 128, left + right; here with an explicit stack (no recursion in numba)."""
    if n <= 128:
        return _block_sum(v, lo, n)
    # post-order walk of the halving tree: (lo, n, state) frames, partial sums on a value stack
    f_lo = np.empty(128, dtype=np.int64)
    f_n = np.empty(128, dtype=np.int64)
    f_state = np.empty(128, dtype=np.int64)
    vals = np.empty(128)
    top = 0
    nv = 0
    f_lo[0], f_n[0], f_state[0] = lo, n, 0
    while top >= 0:
        cl, cn, st = f_lo[top], f_n[top], f_state[top]
        if cn <= 128:
            vals[nv] = _block_sum(v, cl, cn)
            nv += 1
            top -= 1
            continue
        n2 = cn // 2
        n2 -= n2 % 8
        if st == 0:
            f_state[top] = 1
            top += 1
            f_lo[top], f_n[top], f_state[top] = cl, n2, 0
        elif st == 1:
            f_state[top] = 2
            top += 1
            f_lo[top], f_n[top], f_state[top] = cl + n2, cn - n2, 0
        else:
            vals[nv - 2] = vals[nv - 2] + vals[nv - 1]
            nv -= 1
            top -= 1
    return vals[0]


@njit(**_opts)
def arc_length_profile(x, y, n):
    """budmap.shapes.arc_length_profile: n points equally spaced in arc length along (x, y)."""
    m = x.shape[0]
    s = np.empty(m)
    s[0] = 0.0
    acc = 0.0
    for i in range(m - 1):
        acc += np.hypot(x[i + 1] - x[i], y[i + 1] - y[i])
        s[i + 1] = acc
    q = np.empty(n)
    step = (s[m - 1] - 0.0) / (n - 1)
    for i in range(n):
        q[i] = i * step
    q[n - 1] = s[m - 1]
    xs = np.empty(n)
    ys = np.empty(n)
    _interp(q, s, x, xs)
    _interp(q, s, y, ys)
    return xs, ys


@njit(**_opts)
def crosses_itself(x, y, psi, n_points):
    """budmap.shapes.crosses_itself: whether the contour crosses itself (proper crossings of
    segments that share no end point, on n_points equally spaced in arc length), the same
    orientation signs, stopping at the first crossing."""
    if np.max(psi) - np.min(psi) < np.pi:
        return False
    xs, ys = arc_length_profile(x, y, n_points)
    ns = n_points - 1
    side = np.empty((ns, n_points), dtype=np.int8)
    for s in range(ns):
        ex = xs[s + 1] - xs[s]
        ey = ys[s + 1] - ys[s]
        for t in range(n_points):
            v = ex * (ys[t] - ys[s]) - ey * (xs[t] - xs[s])
            side[s, t] = 1 if v > 0 else (-1 if v < 0 else 0)
    for s in range(ns):
        for t in range(s + 2, ns):
            if side[s, t] * side[s, t + 1] < 0 and side[t, s] * side[t, s + 1] < 0:
                return True
    return False


@njit(**_opts)
def summary(prm, offsets, xb, c, nodes, R0, n_profile):
    """budmap.shapes.summarise's numbers on the dense samples (nodes and check points): max |psi|,
    the neck's x (NaN: none), y(0) - y(a_max), the energy in kappa0 units and the arc-length
    profile (x R0, (y - y_edge) R0)."""
    pts = check_points(prm, offsets, nodes)
    a = np.unique(np.concatenate((nodes, pts)))
    u = np.empty((6, a.shape[0]))
    _spline_eval(xb, c, a, 0, 6, u)
    return _summarise(prm, a, u, _tanh(prm, a), R0, n_profile)


@njit(**_opts)
def _summarise(prm, a, u, tt, R0, n_profile):
    """summary's numbers from the dense samples a, their values u and tanh(g (a - a0)) tt."""
    npt = a.shape[0]
    max_psi = 0.0
    for j in range(npt):
        v = np.abs(u[2, j])
        if v > max_psi or np.isnan(v):
            max_psi = v
    # the neck: the first x where cos(psi) turns non-negative after first turning negative
    neck = np.nan
    over = -1
    for j in range(npt):
        if np.cos(u[2, j]) < 0.0:
            over = j
            break
    if over >= 0:
        for j in range(over, npt):
            if np.cos(u[2, j]) >= 0.0:
                neck = u[0, j]
                break
    y_edge = u[1, npt - 1]
    # energy: 2 pi [int b (h - c)^2 da + lam0 (a_max - x_edge^2 / 2) (+ the Gaussian step's term)],
    # the trapezoids summed as numpy sums them (scipy's trapezoid)
    vb = np.empty(npt)
    vg = np.zeros(npt)
    for j in range(npt):
        t, step, dstep, cc, dc, b, db, p, dkg, ddkg = _profiles(prm, prm[C0], tt[j])
        vb[j] = b * (u[3, j] - cc) ** 2
        if prm[DKG] != 0.0:
            x = u[0, j]
            s = np.sin(u[2, j])
            dpsi = (2.0 * x * u[3, j] - s) / (x * x)
            vg[j] = prm[DKG] * step * dpsi * s
    tb = np.empty(npt - 1)
    tg = np.empty(npt - 1)
    for j in range(npt - 1):
        d = a[j + 1] - a[j]
        tb[j] = d * (vb[j + 1] + vb[j]) / 2.0
        tg[j] = d * (vg[j + 1] + vg[j]) / 2.0
    total = _pairwise_sum(tb, 0, npt - 1) + prm[LAM0] * (prm[A_MAX] - 0.5 * u[0, npt - 1] ** 2)
    if prm[DKG] != 0.0:
        total += _pairwise_sum(tg, 0, npt - 1)
    energy = 2.0 * np.pi * total
    xr = np.empty(npt)
    yr = np.empty(npt)
    for j in range(npt):
        xr[j] = u[0, j] * R0
        yr[j] = (u[1, j] - y_edge) * R0
    r, z = arc_length_profile(xr, yr, n_profile)
    return max_psi, neck, u[1, 0] - y_edge, energy, r, z
