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
    window_closes  above an omega window's start, where the omega gives way to a hill again
    window_opens   a later window's start (the onset is the first's)
    end            where the open shapes end (how: the fate above it, budmap.outcomes:
                   closed_neck, no_equilibrium, unresolved), or "range" where they reach the
                   range's top c0 (the end lies beyond: its c0 is then the range's top)

Rows follow budmap.dataset.EVENT_SCHEMA; `c0_r` is c0_per_nm x radius_nm, the group the shapes
depend on, and `tolerance_c0_r` the half-width of the bracket the event was located in.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

BRANCH_KINDS = ("omega_opens", "omega_closes", "fold_upper", "fold_lower")
BOUNDARY_KINDS = ("onset", "window_closes", "window_opens", "end")
EVENT_KINDS = BRANCH_KINDS + BOUNDARY_KINDS

ONSET_HOW = ("smooth", "snap_through", "at_start")
END_HOW = ("closed_neck", "no_equilibrium", "unresolved", "range")

TOLERANCE_C0_R = 1e-4
"""The tolerance in c0 r to which branch events are located (where the solver can resolve them)."""


def boundaries(events: pd.DataFrame, keys: tuple[str, ...] = ("combo_id",)) -> pd.DataFrame:
    """One row per combination of an event table: its keys and physical inputs, and

        onset_c0_r, onset_tolerance_c0_r, onset_how     (NaN / "" where no omega: "none")
        close_c0_r, close_tolerance_c0_r                (the first window's close; NaN where it does not)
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
            hit = combo[combo["kind"] == kind].sort_values("c0_per_nm")
            if len(hit) > 1 and kind != "window_closes":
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


# --- the events of a traced family (budmap.branch.Family), as rows ------------------------------

@dataclass(frozen=True)
class Piece:
    """A c0 interval [lo, hi] (1/nm) of one label on one branch, each end with what makes it (a
    crossing, a fold, a branch's start or end) and how far it may lie from there (1/nm)."""

    branch_id: int
    label: str
    lo: float
    hi: float
    lo_why: str
    hi_why: str
    lo_tolerance: float
    hi_tolerance: float


def _label_on(branch_points, crossings, c0: float) -> str:
    """The label of a branch's shape at c0 (inside its extent): from its located crossings where
    it has any (the last one below c0 says which side it is on), else its nearest shape's."""
    below = [x for x in crossings if x.c0_per_nm < c0]
    if below:
        return "omega" if max(below, key=lambda x: x.c0_per_nm).opens else "hill"
    if crossings:
        return "hill" if min(crossings, key=lambda x: x.c0_per_nm).opens else "omega"
    return min(branch_points, key=lambda p: abs(p.c0_per_nm - c0)).label


class _Reading:
    """A family's branches as c0 extents with their labels, and every c0 where a reading may change."""

    def __init__(self, family):
        self.ids = family.branch_ids
        self.points = {b: family.branch(b) for b in self.ids}
        self.extent = {b: [pts[0].c0_per_nm, pts[-1].c0_per_nm] for b, pts in self.points.items() if pts}
        for f in family.folds:  # a branch that ends or starts at a fold reaches the located turning point
            for b in (f.branch_before, f.branch_after):
                if b in self.extent:
                    if f.kind == "upper":
                        self.extent[b][1] = max(self.extent[b][1], f.c0_per_nm)
                    else:
                        self.extent[b][0] = min(self.extent[b][0], f.c0_per_nm)
        self.crossings = {b: [x for x in family.crossings if x.branch_id == b] for b in self.ids}
        self.marks: dict[float, tuple[float, str]] = {}
        for f in family.folds:
            self._mark(f.c0_per_nm, f.tolerance_per_nm, f"fold_{f.kind}")
        for x in family.crossings:
            self._mark(x.c0_per_nm, x.tolerance_per_nm, "omega_opens" if x.opens else "omega_closes")
        for lo, hi in self.extent.values():  # a branch's end that is no fold: known to the step that failed past it
            if lo not in self.marks:
                self._mark(lo, 0.0 if lo == 0.0 else family.top_tolerance_per_nm, "branch start")
            if hi not in self.marks:
                self._mark(hi, family.top_tolerance_per_nm, "branch end")
        self.top = max(hi for _, hi in self.extent.values())

    def _mark(self, c0, tol, why):
        if c0 not in self.marks or self.marks[c0][0] > tol:
            self.marks[c0] = (tol, why)

    def pieces(self, branch: int | None = None) -> list[Piece]:
        """Label pieces along one branch, or (None) as the grid's labels read the family: at each c0
        the first branch reached from the flat membrane that has a shape there (policy "first")."""
        lo_b, hi_b = (0.0, self.top) if branch is None else self.extent[branch]
        cuts = sorted(c for c in self.marks if lo_b <= c <= hi_b)
        out: list[Piece] = []
        for lo, hi in zip(cuts[:-1], cuts[1:]):
            mid = 0.5 * (lo + hi)
            covering = [b for b, (a, z) in self.extent.items() if a <= mid <= z] if branch is None else [branch]
            if not covering:
                continue
            b = min(covering)
            label = _label_on(self.points[b], self.crossings[b], mid)
            if out and out[-1].branch_id == b and out[-1].label == label:
                out[-1] = Piece(b, label, out[-1].lo, hi, out[-1].lo_why, self.marks[hi][1],
                                out[-1].lo_tolerance, self.marks[hi][0])
                continue
            out.append(Piece(b, label, lo, hi, self.marks[lo][1], self.marks[hi][1], self.marks[lo][0], self.marks[hi][0]))
        return out


def primary_pieces(family) -> list[Piece]:
    """The family as the grid's labels read it (policy "first"), from c0 = 0 to its highest shape."""
    return _Reading(family).pieces()


def branch_pieces(family) -> dict[int, list[Piece]]:
    """Each branch's label pieces along its own c0 extent."""
    reading = _Reading(family)
    return {b: reading.pieces(b) for b in reading.extent}


def omega_windows(pieces: list[Piece]) -> list[tuple[Piece, Piece]]:
    """Runs of omega pieces (a window may go on across a branch's end onto the next branch), as
    (first piece, last piece)."""
    runs, start = [], None
    for i, p in enumerate(pieces):
        if p.label == "omega" and start is None:
            start = i
        if p.label != "omega" and start is not None:
            runs.append((pieces[start], pieces[i - 1]))
            start = None
    if start is not None:
        runs.append((pieces[start], pieces[-1]))
    return runs


def window_start_how(pieces: list[Piece], first: Piece) -> str:
    """How an omega window opens: at_start (c0 = 0), smooth (on one branch), snap_through (the
    branch that labelled the c0 below ends at a fold, and an omega branch lies above it)."""
    i = pieces.index(first)
    if first.lo == 0.0 or i == 0:
        return "at_start"
    return "smooth" if pieces[i - 1].branch_id == first.branch_id else "snap_through"


def family_events(family, summary) -> list[dict]:
    """The event rows (budmap.dataset.EVENT_SCHEMA without the run's keys and inputs) of a traced
    family: its branch events in trace order, then its boundary (module docstring).
    summary(point) -> dict of max_psi_deg, height_nm, neck_radius_nm, energy_pN_nm for a shape."""
    r = family.params.radius_nm
    none = dict(max_psi_deg=np.nan, height_nm=np.nan, neck_radius_nm=np.nan, energy_pN_nm=np.nan)

    def row(kind, branch, c0, tol, how, point, message=""):
        shape = summary(point) if point is not None else none
        return dict(kind=kind, branch_id=int(branch), c0_per_nm=float(c0), c0_r=float(c0) * r,
                    tolerance_c0_r=float(tol) * r, how=how, message=message, **shape)

    def along(branch, c0):  # trace order: branches in turn, each in the direction it runs
        return (branch, c0 if branch % 2 == 0 else -c0)

    branch_rows = []
    for x in family.crossings:
        branch_rows.append((along(x.branch_id, x.c0_per_nm), row("omega_opens" if x.opens else "omega_closes",
                                                                 x.branch_id, x.c0_per_nm, x.tolerance_per_nm, "", x.point)))
    for f in family.folds:
        branch_rows.append((along(f.branch_before, f.c0_per_nm), row(
            f"fold_{f.kind}", f.branch_before, f.c0_per_nm, f.tolerance_per_nm, "", f.point,
            f"joins branch {f.branch_before} ({f.label_before}) and branch {f.branch_after} ({f.label_after})")))
    rows = [r_ for _, r_ in sorted(branch_rows, key=lambda t: t[0])]
    if not family.points:
        fate = "no_equilibrium" if family.end.value == "laplace" else "unresolved"
        rows.append(row("end", 0, 0.0, 0.0, fate, None, family.reason))
        return _indexed(rows)
    pieces = primary_pieces(family)
    shapes = {b: family.branch(b) for b in family.branch_ids}

    def shape_at(branch, c0, above=True):
        """The branch's located shape nearest c0 on the side the boundary's shape lies on."""
        pts = [p for p in shapes[branch] if (p.c0_per_nm >= c0) == above] or shapes[branch]
        return min(pts, key=lambda p: abs(p.c0_per_nm - c0))

    for k, (first, last) in enumerate(omega_windows(pieces)):
        how = window_start_how(pieces, first)
        i = pieces.index(first)
        tol = 0.0 if how == "at_start" else max(first.lo_tolerance, pieces[i - 1].hi_tolerance)
        rows.append(row("onset" if k == 0 else "window_opens", first.branch_id, first.lo, tol, how,
                        shape_at(first.branch_id, first.lo)))
        j = pieces.index(last)
        if j + 1 < len(pieces):
            nxt = pieces[j + 1]
            rows.append(row("window_closes", nxt.branch_id, nxt.lo, max(nxt.lo_tolerance, last.hi_tolerance), "",
                            shape_at(nxt.branch_id, nxt.lo)))
    top = pieces[-1]
    if family.end.value == "grid" and top.hi >= family.c0_max_per_nm:
        how, c0, tol = "range", family.c0_max_per_nm, 0.0
    else:
        how = "closed_neck" if family.end.neck_closed else "unresolved"
        c0, tol = top.hi, top.hi_tolerance
    rows.append(row("end", top.branch_id, c0, tol, how, shape_at(top.branch_id, c0, above=False), family.reason))
    return _indexed(rows)


def _indexed(rows: list[dict]) -> list[dict]:
    for i, r in enumerate(rows):
        r["event_index"] = i
    return rows
