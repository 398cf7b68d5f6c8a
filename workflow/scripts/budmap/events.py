"""Events of a traced branch family, and the boundary they give each combination.

A branch event is a zero of a test function along one traced branch (budmap.folds), located on the
branch to a stated tolerance in c0 r, whatever c0 grid the user asked for:

    omega_opens    max |psi| crosses 90 deg, the omega on the side of larger c0
    omega_closes   ... the omega on the side of smaller c0
    fold_upper     c0 has a maximum along the branch (it turns back down: a snap-through)
    fold_lower     c0 has a minimum

The boundary events are what a user asks of one combination, read off every branch as the
grid's labels are (policy "first": at each c0 the shape of the first branch reached from the flat
membrane that has one, budmap.dataset.primary_mask):

    onset          the lowest c0 whose shape is an omega (how: "smooth", the branch from the flat
                   membrane turns past vertical; "snap_through", it folds back as a hill and an
                   omega branch lies above the fold; "at_start", an omega already at c0 = 0)
    window_closes  above the onset, where the omega gives way to a hill again
    end            where the open shapes end (how: the fate above it, budmap.outcomes:
                   closed_neck, no_equilibrium, unresolved), or "range" where they reach the
                   range's top c0 (the end lies beyond: its c0 is then the range's top)

Rows follow budmap.dataset.EVENT_SCHEMA; `c0_r` is c0_per_nm x radius_nm, the group the shapes
depend on, and `tolerance_c0_r` the half-width of the bracket the event was located in.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

BRANCH_KINDS = ("omega_opens", "omega_closes", "fold_upper", "fold_lower")
BOUNDARY_KINDS = ("onset", "window_closes", "end")
EVENT_KINDS = BRANCH_KINDS + BOUNDARY_KINDS

ONSET_HOW = ("smooth", "snap_through", "at_start")
END_HOW = ("closed_neck", "no_equilibrium", "unresolved", "range")

TOLERANCE_C0_R = 1e-4
"""The tolerance in c0 r to which branch events are located (where the solver can resolve them)."""


def boundaries(events: pd.DataFrame, keys: tuple[str, ...] = ("combo_id",)) -> pd.DataFrame:
    """One row per combination of an event table: its keys and physical inputs, and

        onset_c0_r, onset_tolerance_c0_r, onset_how     (NaN / "" where no omega: "none")
        close_c0_r, close_tolerance_c0_r                (NaN where the omega window does not close)
        end_c0_r, end_tolerance_c0_r, end_how           (end_how "range": censored at the range's top)

    with the same in 1/nm (onset_per_nm, close_per_nm, end_per_nm)."""
    from budmap.dataset import PHYSICAL_COLUMNS

    keys = list(keys)
    inputs = [c for c in PHYSICAL_COLUMNS if c in events.columns]
    rows = []
    for key, combo in events.groupby(keys, sort=True):
        key = key if isinstance(key, tuple) else (key,)
        row = dict(zip(keys, key))
        row.update({c: float(combo[c].iloc[0]) for c in inputs})
        for kind, name in (("onset", "onset"), ("window_closes", "close"), ("end", "end")):
            hit = combo[combo["kind"] == kind]
            if len(hit) > 1:
                raise ValueError(f"combination {row}: {len(hit)} {kind!r} events, at most one expected")
            if hit.empty:
                row.update({f"{name}_c0_r": np.nan, f"{name}_tolerance_c0_r": np.nan, f"{name}_per_nm": np.nan})
                if name != "close":
                    row[f"{name}_how"] = "none"
                continue
            e = hit.iloc[0]
            row.update({f"{name}_c0_r": float(e["c0_r"]), f"{name}_tolerance_c0_r": float(e["tolerance_c0_r"]),
                        f"{name}_per_nm": float(e["c0_per_nm"])})
            if name != "close":
                row[f"{name}_how"] = str(e["how"])
        rows.append(row)
    return pd.DataFrame(rows)
