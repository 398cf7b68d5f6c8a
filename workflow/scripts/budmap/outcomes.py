"""The physical outcome of every (combination, c0 grid point): one rule, used by every sweep.

    hill            a checked open shape, max tangent angle <= 90 deg
    omega           a checked open shape whose tangent turns past vertical (a bud with a neck)
    closed_neck     no open shape: the traced family closed its neck below this c0 (the bud has
                    pinched off)
    no_equilibrium  no shape at all: the pressure exceeds the Laplace bound 2 tension / radius
    unresolved      a numerical failure: no label, never trained on, always counted

closed_neck is decided from how the trace of the combination ended (`TraceEnd`), not from a
guess: a grid point with no checked shape on any traced branch, above the highest c0 at which
the combination has one, is closed_neck when the trace ended in neck closure, i.e.

- self-contact: the next shape along the branch (natural or arclength continuation) has a
  contour that crosses itself (budmap.shapes.crosses_itself): the neck walls have touched; or
- a pinching neck: resolving the branch's next shape needs the mesh grown past
  budmap.folds.PINCH_GROWTH times the flat membrane's, while the neck radius along the branch
  narrows (budmap.folds records it per branch); or the neck narrows at each of the branch's
  latest arclength steps while c0 creeps, so that it closes before c0 can reach the first grid
  point above every shape found (budmap.folds.neck_closing);

and no traced branch comes back above that c0. Grid points with no shape below that highest c0
(a gap), or above it where the trace ended for another reason (max_folds, work budget,
steps that shrank without converging), are unresolved.
"""

from __future__ import annotations

from collections.abc import Sequence
from enum import Enum

import numpy as np

OUTCOMES = ("hill", "omega", "closed_neck", "no_equilibrium", "unresolved")
"""Every outcome name, in the classifiers' column order (the physical ones first)."""

PHYSICAL_OUTCOMES = OUTCOMES[:4]
"""The labels: outcomes the solver established. unresolved is not one."""

SHAPE_OUTCOMES = ("hill", "omega")
"""Outcomes with an open shape: a profile is drawn only there."""


class TraceEnd(str, Enum):
    """How a combination's trace ended (budmap.folds.BranchTrace.end)."""

    GRID = "grid"  # the trace got past the last grid point (or every grid point has a shape)
    SELF_CONTACT = "self_contact"
    PINCH = "pinch"
    LAPLACE = "laplace"  # no shape at c0 = 0 and the pressure exceeds the Laplace bound
    NO_START = "no_start"  # no shape at c0 = 0 for another reason
    OTHER = "other"  # max_folds, work budget, shrinking steps, a failure the sweep does not pass

    @property
    def neck_closed(self) -> bool:
        return self in (TraceEnd.SELF_CONTACT, TraceEnd.PINCH)


def grid_outcomes(c0_per_nm: Sequence[float], labels: Sequence[str | None], end: TraceEnd | str) -> list[str]:
    """The outcome of each grid point of one combination.

    c0_per_nm: the grid; labels: per grid point, the label ("hill"/"omega") of its labelling
    (primary) row, None where no branch has a checked shape there; end: how the trace ended.
    """
    end = TraceEnd(end)
    c0 = np.asarray(c0_per_nm, dtype=float)
    if len(labels) != c0.size:
        raise ValueError(f"{len(labels)} labels for {c0.size} grid points")
    has = np.array([lab is not None for lab in labels], dtype=bool)
    if not has.any():
        return ["no_equilibrium" if end is TraceEnd.LAPLACE else "unresolved"] * c0.size
    if end is TraceEnd.LAPLACE:
        raise ValueError("a trace with a shape cannot have ended at the Laplace bound")
    top = c0[has].max()
    out = []
    for c, lab in zip(c0, labels):
        if lab is not None:
            if lab not in SHAPE_OUTCOMES:
                raise ValueError(f"label must be one of {SHAPE_OUTCOMES} or None, got {lab!r}")
            out.append(lab)
        elif c > top and end.neck_closed:
            out.append("closed_neck")
        else:
            out.append("unresolved")
    return out


def assign_outcomes(records: list[dict], end: TraceEnd | str) -> list[dict]:
    """Set `outcome` on one combination's records (every branch; the primary row of each grid
    point decides its grid point's outcome, extra rows keep their own label)."""
    by_step: dict[int, tuple[float, str | None]] = {}
    for r in records:
        if r["primary"]:
            by_step[r["step"]] = (r["c0_per_nm"], r["label"] if r["converged"] else None)
    steps = sorted(by_step)
    grid = [by_step[s][0] for s in steps]
    # a grid point has a shape if any branch has one there (the primary row is then converged)
    fate = dict(zip(steps, grid_outcomes(grid, [by_step[s][1] for s in steps], end)))
    for r in records:
        r["outcome"] = fate[r["step"]] if r["primary"] or not r["converged"] else r["label"]
    return records
