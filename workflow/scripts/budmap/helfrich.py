"""The axisymmetric Helfrich shape equations in the area parametrisation (pure functions).

Hassinger et al. (2017), as used by Malingen & Rangamani. Independent variable
a = area / (2 pi R0^2) from the pole (a = 0) to the clamped edge (a = a_max). State
u = (x, y, psi, h, L, lam): radius and height in R0, tangent angle, mean curvature
times R0, the shape variable L, the dimensionless tension. With ' = d/da:

    x'   = cos(psi) / x
    y'   = sin(psi) / x
    psi' = (2 x h - sin(psi)) / x^2
    h'   = L / x^2 + c' - (b'/b)(h - c)
    L'   = p/b + 2 h [(h - c)^2 + lam/b] - 2 (h - c) [h^2 + (h - sin(psi)/x)^2] - (b'/b) L
           - (kG''/b) x sin(psi) - (kG'/b) cos(psi) (2 h - sin(psi)/x)
    lam' = -b' (h - c)^2 + 2 b (h - c) c' - kG' [h^2 - (h - sin(psi)/x)^2]

c, b, p and kG are tanh steps of steepness g at the patch edge a0. Terms whose
coefficient is identically zero for the given parameters (no pressure, uniform
rigidity, no Gaussian-modulus step) are never evaluated.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .params import Dimensionless

N_STATE = 6
X, Y, PSI, H, L, LAM = range(N_STATE)


@dataclass(frozen=True)
class Problem:
    """A dimensionless shape problem: the parameters plus the pole offset x(0) = eps."""

    d: Dimensionless
    eps: float = 1e-4

    @property
    def has_pressure(self) -> bool:
        return self.d.p != 0.0

    @property
    def has_rigidity_step(self) -> bool:
        return self.d.delta != 1.0

    @property
    def has_curvature(self) -> bool:
        return self.d.C0 != 0.0

    @property
    def has_gaussian_step(self) -> bool:
        return self.d.dkg != 0.0


@dataclass(frozen=True)
class Profiles:
    """The patch profiles and their derivatives in a, on given nodes."""

    c: np.ndarray | float
    dc: np.ndarray | float
    b: np.ndarray | float
    db: np.ndarray | float
    p: np.ndarray | float
    dkg: np.ndarray | float
    ddkg: np.ndarray | float


def profiles(prob: Problem, a: np.ndarray) -> Profiles:
    d = prob.d
    t = np.tanh(d.g * (a - d.a0))
    step = 0.5 * (1.0 - t)  # 1 on the patch, 0 outside
    dstep = -0.5 * d.g * (1.0 - t * t)  # d(step)/da
    zero = 0.0
    c = d.C0 * step if prob.has_curvature else zero
    dc = d.C0 * dstep if prob.has_curvature else zero
    if prob.has_rigidity_step:
        b = 1.0 + (d.delta - 1.0) * step
        db = (d.delta - 1.0) * dstep
    else:
        b, db = 1.0, zero
    p = d.p * step if prob.has_pressure else zero
    if prob.has_gaussian_step:
        dkg = d.dkg * dstep
        ddkg = d.dkg * d.g * d.g * t * (1.0 - t * t)
    else:
        dkg, ddkg = zero, zero
    return Profiles(c, dc, b, db, p, dkg, ddkg)


def rhs(prob: Problem, a: np.ndarray, u: np.ndarray) -> np.ndarray:
    """du/da, vectorised over nodes: u has shape (6, m)."""
    x, _, psi, h, Lv, lam = u
    pr = profiles(prob, a)
    s, co = np.sin(psi), np.cos(psi)
    q = h - s / x
    dh = h - pr.c
    f = np.empty_like(u)
    f[X] = co / x
    f[Y] = s / x
    f[PSI] = (2.0 * x * h - s) / (x * x)
    f[H] = Lv / (x * x) + pr.dc
    f[L] = 2.0 * h * (dh * dh + lam / pr.b) - 2.0 * dh * (h * h + q * q)
    f[LAM] = 2.0 * pr.b * dh * pr.dc
    if prob.has_rigidity_step:
        f[H] -= pr.db / pr.b * dh
        f[L] -= pr.db / pr.b * Lv
        f[LAM] -= pr.db * dh * dh
    if prob.has_pressure:
        f[L] += pr.p / pr.b
    if prob.has_gaussian_step:
        f[L] -= pr.ddkg / pr.b * x * s + pr.dkg / pr.b * co * (2.0 * h - s / x)
        f[LAM] -= pr.dkg * (h * h - q * q)
    return f


def jac(prob: Problem, a: np.ndarray, u: np.ndarray) -> np.ndarray:
    """d(rhs)/du with shape (6, 6, m), as scipy.integrate.solve_bvp's fun_jac expects."""
    x, _, psi, h, Lv, lam = u
    pr = profiles(prob, a)
    s, co = np.sin(psi), np.cos(psi)
    q = h - s / x
    dh = h - pr.c
    x2 = x * x
    J = np.zeros((N_STATE, N_STATE) + np.shape(a))
    J[X, X] = -co / x2
    J[X, PSI] = -s / x
    J[Y, X] = -s / x2
    J[Y, PSI] = co / x
    J[PSI, X] = -2.0 * h / x2 + 2.0 * s / (x2 * x)
    J[PSI, PSI] = -co / x2
    J[PSI, H] = 2.0 / x
    J[H, X] = -2.0 * Lv / (x2 * x)
    J[H, L] = 1.0 / x2
    # q = h - sin(psi)/x: dq/dh = 1, dq/dx = s/x^2, dq/dpsi = -co/x
    J[L, X] = -4.0 * dh * q * s / x2
    J[L, PSI] = 4.0 * dh * q * co / x
    J[L, H] = 2.0 * dh * dh + 2.0 * lam / pr.b - 2.0 * h * h - 2.0 * q * q - 4.0 * dh * q
    J[L, LAM] = 2.0 * h / pr.b
    J[LAM, H] = 2.0 * pr.b * pr.dc
    if prob.has_rigidity_step:
        J[H, H] = -pr.db / pr.b
        J[L, L] = -pr.db / pr.b
        J[LAM, H] -= 2.0 * pr.db * dh
    if prob.has_gaussian_step:
        J[L, X] -= pr.ddkg / pr.b * s + pr.dkg / pr.b * co * s / x2
        J[L, PSI] += -pr.ddkg / pr.b * x * co + pr.dkg / pr.b * (s * (2.0 * h - s / x) + co * co / x)
        J[L, H] -= 2.0 * pr.dkg / pr.b * co
        J[LAM, H] -= 2.0 * pr.dkg * s / x
        J[LAM, X] += 2.0 * pr.dkg * q * s / x2
        J[LAM, PSI] -= 2.0 * pr.dkg * q * co / x
    return J


def bc(prob: Problem, ua: np.ndarray, ub: np.ndarray) -> np.ndarray:
    """Clamped ends: x(0) = eps, psi(0) = 0, L(0) = 0; y(a_max) = 0, psi(a_max) = 0, lam(a_max) = lam0."""
    return np.array([ua[X] - prob.eps, ua[PSI], ua[L], ub[Y], ub[PSI], ub[LAM] - prob.d.lam])


_BC_A = np.zeros((N_STATE, N_STATE))
_BC_A[0, X] = _BC_A[1, PSI] = _BC_A[2, L] = 1.0
_BC_B = np.zeros((N_STATE, N_STATE))
_BC_B[3, Y] = _BC_B[4, PSI] = _BC_B[5, LAM] = 1.0


def bc_jac(prob: Problem, ua: np.ndarray, ub: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return _BC_A.copy(), _BC_B.copy()


def flat_state(prob: Problem, a: np.ndarray) -> np.ndarray:
    """The flat membrane on nodes a: the exact solution at C0 = 0 without pressure."""
    u = np.zeros((N_STATE, a.size))
    u[X] = np.sqrt(prob.eps**2 + 2.0 * a)
    u[LAM] = prob.d.lam
    return u


def force_balance(prob: Problem, a: np.ndarray, u: np.ndarray) -> np.ndarray:
    """G(a) = b L cos(psi) + x sin(psi) [b (h - c)(h - sin(psi)/x + c) - lam].

    A first integral: dG/da = p cos(psi), so without pressure G vanishes along a solution.
    """
    x, _, psi, h, Lv, lam = u
    pr = profiles(prob, a)
    s = np.sin(psi)
    dh = h - pr.c
    return pr.b * Lv * np.cos(psi) + x * s * (pr.b * dh * (h - s / x + pr.c) - lam)


# --- Height control: C0 as an unknown parameter, the pole height prescribed (fold passing) ---


def with_C0(prob: Problem, C0: float) -> Problem:
    from dataclasses import replace

    return Problem(replace(prob.d, C0=float(C0)), eps=prob.eps)


def dfdC0(prob: Problem, a: np.ndarray, u: np.ndarray) -> np.ndarray:
    """d(rhs)/dC0, shape (6, m): c = C0 step(a) and c' = C0 step'(a) enter rhs linearly and quadratically."""
    x, _, psi, h, Lv, lam = u
    pr = profiles(prob, a)
    d = prob.d
    t = np.tanh(d.g * (a - d.a0))
    step = 0.5 * (1.0 - t)
    dstep = -0.5 * d.g * (1.0 - t * t)
    q = h - np.sin(psi) / x
    dh = h - pr.c
    out = np.zeros_like(u)
    out[H] = dstep + pr.db / pr.b * step
    out[L] = step * (-4.0 * h * dh + 2.0 * (h * h + q * q))
    out[LAM] = step * (2.0 * pr.db * dh - 2.0 * pr.b * pr.dc) + dstep * 2.0 * pr.b * dh
    return out
