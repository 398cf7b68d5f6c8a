"""Named solver presets, from fast to accurate, plus the paper's protocol.

Each preset's speed and profile error against a converged reference are measured by
benchmarks/solver.py (the table is in README.md).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

BACKENDS = ("compiled", "numpy")
"""How a preset's solves run: budmap.kernel compiled by numba, or budmap.bvp in numpy."""

KB_PER_NODE = 10.0
"""Peak memory of solve_bvp per mesh node (6 states), measured with scipy 1.x: 9 kB at 20,000 and
100,000 nodes (one iteration, analytic or finite-difference Jacobian), and 9.4 kB on the paper
protocol's runaway descent step below with the mesh held to 25,000 and 50,000 nodes. It is not
linear beyond: held to 409,600 nodes, that step passed 11.8 GB before it was stopped."""


@dataclass(frozen=True)
class SolverPreset:
    name: str
    tol: float  # solve_bvp's relative collocation residual tolerance
    bc_tol: float
    n_bulk: int  # initial nodes uniform in the flat radius
    edge_spacing: float  # initial node spacing in the patch edge, in units of 1/g
    edge_halfwidth: float  # half-width of that uniform cluster, in units of 1/g
    pole_nodes: int  # geometric nodes between eps^2 and the first bulk node
    max_nodes: int  # solve_bvp's node limit (bounds memory in its LU factorisation)
    check_tol: float  # a-posteriori max relative residual an accepted shape must meet
    max_refinements: int  # re-solves on a refined mesh when the a-posteriori check fails
    analytic_jacobian: bool = True
    protocol: str = "default"  # "default" continuation, or "paper"
    secant_predictor: bool = True  # extrapolate the guess from the last two shapes
    max_halvings: int = 4  # step shrinking before a grid point is declared failed
    time_limit_s: float = 60.0  # per requested grid point, all retries included: a safety net
    # against hangs; the work is bounded by node_growth and max_halvings, which are deterministic
    eps: float = 1e-4  # pole offset x(0)
    node_growth: float = 4.0  # a solve may grow its mesh at most this many times (failing steps stay cheap)
    trial_node_growth: float = 1.25  # ... and a continuation step that may still be halved, this many
    # times: a step that needs more is far cheaper to halve than to let fail on a doubled mesh
    memory_mb: float = 1000.0  # a solve never needs more: it stops (max_nodes) before the mesh would
    newton_stall: float | None = 0.5  # a natural-continuation try that a halving follows stops when
    # its first Jacobian's Newton steps leave the step norm^2 above this times its first value
    # (budmap.bvp.solve_bvp's stall): such tries almost never converge (docs/solver.md); None: never
    newton_stall_handover: float | None = 0.8  # ... and the last natural try of a trace, which fold
    # passing follows: looser, because a converging try there keeps the trace on its branch (at 0.5
    # one paper combination lost its fate; docs/solver.md)
    backend: str = "compiled"  # budmap.compiled (numba) or "numpy" (budmap.bvp, the reference path):
    # the same iterations, statuses and work, shapes equal to rounding (docs/solver.md)

    def __post_init__(self) -> None:
        if self.backend not in BACKENDS:
            raise ValueError(f"solver backend must be one of {list(BACKENDS)}, got {self.backend!r}")

    @property
    def node_limit(self) -> int:
        """max_nodes, or fewer where memory_mb binds. The paper's own limit (2,001 x 1,000 nodes)
        let one descent step (pressure combination 21253: r = 155.6 nm, tension 0.089 pN/nm,
        pressure 1.34e-4 pN/nm^2) grow to 24 GB, and the kernel killed the process outright
        (no MemoryError), which loses a whole solve job. Held to 102,400 nodes, the same sweep
        peaks at 1.0 GB and ends normally."""
        return int(min(self.max_nodes, self.memory_mb * 1024.0 / KB_PER_NODE))

    @property
    def mesh_mb(self) -> float:
        """Memory of the largest mesh a solve may grow (node_limit nodes): what a job asks for per solver."""
        return self.node_limit * KB_PER_NODE / 1024.0


PRESETS: dict[str, SolverPreset] = {
    p.name: p
    for p in (
        # fast: re-chosen with the compiled kernel, whose step costs scale with the mesh (docs/solver.md)
        SolverPreset(
            name="fast", tol=4e-3, bc_tol=1e-6, n_bulk=50, edge_spacing=0.5, edge_halfwidth=5.0,
            pole_nodes=4, max_nodes=6000, check_tol=5e-2, max_refinements=1, max_halvings=3,
            time_limit_s=10.0, node_growth=2.0,
        ),
        SolverPreset(
            name="balanced", tol=1e-3, bc_tol=1e-7, n_bulk=120, edge_spacing=0.4, edge_halfwidth=8.0,
            pole_nodes=8, max_nodes=10000, check_tol=2e-2, max_refinements=2, max_halvings=3,
            time_limit_s=10.0, node_growth=2.0,
        ),
        SolverPreset(
            name="accurate", tol=1e-4, bc_tol=1e-8, n_bulk=200, edge_spacing=0.25, edge_halfwidth=10.0,
            pole_nodes=12, max_nodes=20000, check_tol=5e-3, max_refinements=3,
            time_limit_s=30.0,
        ),
        SolverPreset(
            name="reference", tol=1e-5, bc_tol=1e-10, n_bulk=400, edge_spacing=0.1, edge_halfwidth=12.0,
            pole_nodes=40, max_nodes=60000, check_tol=1e-3, max_refinements=4, max_halvings=6,
            time_limit_s=300.0,
        ),
        # The paper's settings: tol 1e-2 on the squared 2001-node mesh, finite-difference
        # Jacobian, each step restarted on that mesh, stop at the first failure and sweep back down.
        SolverPreset(
            name="paper", tol=1e-2, bc_tol=1e-2, n_bulk=2001, edge_spacing=0.0, edge_halfwidth=0.0,
            pole_nodes=0, max_nodes=2001 * 1000, check_tol=2e-2, max_refinements=0,
            analytic_jacobian=False, protocol="paper", secant_predictor=False, max_halvings=0, node_growth=float("inf"),
            time_limit_s=60.0,  # the paper had no cap; a step that grows its mesh for minutes ends here
            newton_stall=None, newton_stall_handover=None,
        ),
    )
}

DEFAULT_PRESET = "balanced"


def get_preset(name: str | SolverPreset, **overrides) -> SolverPreset:
    """A preset by name (ValueError naming the unknown name), with optional field overrides
    (backend=None: the preset's own, so a caller can pass an unset option on)."""
    if "backend" in overrides and overrides["backend"] is None:
        del overrides["backend"]
    if isinstance(name, SolverPreset):
        preset = name
    else:
        try:
            preset = PRESETS[name]
        except KeyError:
            raise ValueError(f"unknown solver preset {name!r}; choose one of {sorted(PRESETS)}") from None
    return replace(preset, **overrides) if overrides else preset
