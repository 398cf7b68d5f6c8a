"""One solved (or failed) c0 grid point as one dataset row: the column contract of DESIGN.md."""

from __future__ import annotations

import math
import time


from .helfrich import Problem
from .params import MembraneParams
from .shapes import N_PROFILE, summarise
from .solve import ShapeResult, Status

_NAN_PROFILE = [math.nan] * N_PROFILE


_FIELDS = tuple(MembraneParams.__dataclass_fields__)


def _inputs(params: MembraneParams, step: int, c0: float) -> dict:
    """params.with_c0(c0).as_dict() and the step, without dataclasses' deep copy (a record is
    made per grid point: it was a tenth of a compiled sweep's time)."""
    c0 = float(c0)
    if not (math.isfinite(c0) and c0 >= 0.0):
        params.with_c0(c0)  # raises the ValueError that names it
    row = {name: getattr(params, name) for name in _FIELDS}
    row["c0_per_nm"] = c0
    row["step"] = int(step)
    return row


def shape_record(
    params: MembraneParams, step: int, c0: float, prob: Problem, res: ShapeResult, seconds: float,
    branch_id: int = 0, primary: bool = True,
) -> dict:
    """A row for a shape solve_bvp accepted; labelled only if it also passed the a-posteriori check."""
    s = summarise(prob, res.sol, res.a, params.kappa_pN_nm, res.backend, res.summary)
    row = _inputs(params, step, c0)
    row.update(
        branch_id=branch_id,
        primary=primary,
        status=res.status.value,
        message=res.message,
        converged=res.converged,
        bvp_converged=res.bvp_converged,
        label=s.label if res.converged else None,
        omega=s.omega if res.converged else None,
        outcome=s.label if res.converged else "unresolved",  # the sweep sets the final one (budmap.outcomes)
        max_psi_deg=s.max_psi_deg,
        neck_radius_nm=s.neck_radius_nm,
        height_nm=s.height_nm,
        energy_pN_nm=s.energy_pN_nm,
        r_nm=s.r_nm.tolist(),
        z_nm=s.z_nm.tolist(),
        n_nodes=res.n_nodes,
        residual=res.residual,
        seconds=float(seconds),
    )
    return row


def failure_record(
    params: MembraneParams, step: int, c0: float, status: Status, message: str, t_start: float,
    res: ShapeResult | None = None, branch_id: int = 0, primary: bool = True,
) -> dict:
    row = _inputs(params, step, c0)
    row.update(
        branch_id=branch_id,
        primary=primary,
        status=status.value,
        message=message,
        converged=False,
        bvp_converged=bool(res.bvp_converged) if res is not None else False,
        label=None,
        omega=None,
        outcome="unresolved",  # the sweep sets the final one (budmap.outcomes)
        max_psi_deg=math.nan,
        neck_radius_nm=math.nan,
        height_nm=math.nan,
        energy_pN_nm=math.nan,
        r_nm=list(_NAN_PROFILE),
        z_nm=list(_NAN_PROFILE),
        n_nodes=res.n_nodes if res is not None else 0,
        residual=float(res.residual) if res is not None else math.nan,
        seconds=float(time.perf_counter() - t_start),
    )
    return row


RECORD_COLUMNS = tuple(
    list(MembraneParams.__dataclass_fields__)
    + ["step", "branch_id", "primary", "status", "message", "converged", "bvp_converged", "label", "omega",
       "outcome", "max_psi_deg", "neck_radius_nm", "height_nm", "energy_pN_nm", "r_nm", "z_nm", "n_nodes", "residual", "seconds"]
)
"""Columns every record carries (the dataset adds scene, combo_id, paper_index, shard, split)."""

