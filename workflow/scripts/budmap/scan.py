"""One parameter point over a c0 grid: where omega buds first appear, from the classifiers (with an
uncertainty) and from the solver, and the checks that make `budmap predict` refuse rather than guess.

    grid = parse_c0_grid("0:0.07:100")                     # 100 points, ends included
    onset = classifier_onset(grid, outcome_probabilities(model, frame))
    solver = solver_onset(sweep(params, grid))              # budmap.continuation.sweep's records

Onsets are read on the grid, on a grid of step BASE_C0R in c0 r and on points added where they lie
(refined_probabilities: brackets split down to FINE_C0R in c0 r, and beside a peak of P(omega)
the grid does not show as omega, so that a step of the user's grid hides no window the
classifier knows): a classifier's omega onset
is where omega becomes its most probable outcome (P(omega) >= 0.5 for a binary one),
interpolated between the two grid points that bracket the change; its uncertainty is the bracket
[last grid c0 with P(omega) <= 0.1, first grid c0 with P(omega) >= 0.9] around it: the c0 range
where the model is unsure, never narrower than one grid step. The no-open-shape onset is read the
same way from the outcomes without a shape (a multi-class model only: a binary model cannot know
it). The solver's onset is the last hill and the first omega along the primary rows of a sweep.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pandas as pd

from budmap.groups import C0_FEATURES, GROUP_FEATURES
from budmap.outcomes import SHAPE_OUTCOMES  # a profile is predicted only there

UNSURE = (0.1, 0.9)
"""Probabilities between these are 'unsure': they bound an onset's uncertainty."""
FAR_SPANS = 2.0
"""A value more than this many range spans outside a model's training range looks like a unit slip."""
FAR_FACTOR = 10.0
"""... and so does a positive parameter more than this factor below (above) a positive range."""


def parse_c0_grid(text: str, flag: str = "--c0-per-nm") -> np.ndarray:
    """'0.03', a comma list '0.01,0.02,0.03', or 'start:stop:count' (count points, ends included,
    as numpy.linspace): an increasing grid of finite values >= 0, or a ValueError naming the flag."""
    text = str(text).strip()
    try:
        if ":" in text:
            parts = text.split(":")
            if len(parts) != 3:
                raise ValueError("a range is start:stop:count")
            start, stop, count = float(parts[0]), float(parts[1]), parts[2]
            if not count.strip().isdigit() or int(count) < 1:
                raise ValueError(f"count must be an integer >= 1, got {count!r}")
            if not (math.isfinite(start) and math.isfinite(stop)) or stop < start:
                raise ValueError("start and stop must be finite with stop >= start")
            n = int(count)
            if n == 1 and stop != start:
                raise ValueError(f"one point cannot span {start:g} .. {stop:g}: give a count >= 2, or the one c0 alone")
            grid = np.linspace(start, stop, n)
        else:
            grid = np.array([float(v) for v in text.split(",")])
    except ValueError as err:
        raise ValueError(f"{flag} {text!r}: {err}") from None
    if not np.isfinite(grid).all() or (grid < 0).any():
        raise ValueError(f"{flag} {text!r}: values must be finite and >= 0")
    if np.any(np.diff(grid) <= 0):
        raise ValueError(f"{flag} {text!r}: values must increase")
    from .params import implausible

    why = implausible("c0_per_nm", float(grid.max()))
    if why:
        raise ValueError(f"{flag} {text!r}: {why}")
    return grid


@dataclass(frozen=True)
class Onset:
    """Where an outcome first appears along the grid (None: not on this grid)."""

    c0_per_nm: float | None
    low_per_nm: float | None = None  # last grid c0 surely before it (None: unsure down to the grid's start)
    high_per_nm: float | None = None  # first grid c0 surely past it (None: unsure up to the grid's end)
    note: str = ""

    def describe(self, verbose: bool = True) -> str:
        """The onset; with verbose, where the model is unsure (0.1 < P < 0.9) around it."""
        if self.c0_per_nm is None:
            return self.note or "none on this grid"
        text = f"{self.c0_per_nm:.5g} 1/nm"
        if verbose:
            lo = "<" if self.low_per_nm is None else f"{self.low_per_nm:.5g}"
            hi = ">" if self.high_per_nm is None else f"{self.high_per_nm:.5g}"
            text += f" (unsure over {lo} .. {hi})"
        return text + (f"; {self.note}" if self.note else "")


def first_onset(c0: np.ndarray, margin: np.ndarray, probability: np.ndarray, what: str,
                back: np.ndarray | None = None) -> Onset:
    """The first grid point where margin >= 0 (the outcome is the most probable), interpolated
    where the margin crosses 0 from the grid point before; the bracket from `probability`.
    back: grid points where what came before the onset returns (default: margin < 0); any past
    the onset are noted as "not monotone"."""
    c0 = np.asarray(c0, dtype=float)
    margin = np.asarray(margin, dtype=float)
    p = np.asarray(probability, dtype=float)
    on = np.flatnonzero(margin >= 0)
    if on.size == 0:
        # ("none", not "no no open shape", where `what` is itself a negative)
        none = "none" if what.startswith("no ") else f"no {what}"
        return Onset(None, note=f"{none} up to c0 = {c0[-1]:.5g} 1/nm (max P = {p.max():.3f})")
    i = int(on[0])
    value = float(crossings(c0, margin[None, :])[0])
    note = f"{what} already at the grid's first c0" if i == 0 else ""
    sure_before = np.flatnonzero(p[:i] <= UNSURE[0])
    sure_after = np.flatnonzero(p[i:] >= UNSURE[1])
    low = float(c0[sure_before[-1]]) if sure_before.size else None
    high = float(c0[i + sure_after[0]]) if sure_after.size else None
    returns = margin < 0 if back is None else np.asarray(back, dtype=bool)
    if np.any(returns[i:]):
        note = (note + "; " if note else "") + f"not monotone: {what} gives way again at higher c0"
    return Onset(value, low, high, note)


def crossings(c0: np.ndarray, margin: np.ndarray) -> np.ndarray:
    """For each row of margin (n, len(c0)): the c0 where it first turns >= 0, linearly
    interpolated from the grid point before (c0[0] if it starts there; NaN if never)."""
    c0 = np.asarray(c0, dtype=float)
    margin = np.atleast_2d(np.asarray(margin, dtype=float))
    on = margin >= 0
    i = np.argmax(on, axis=1)
    out = np.full(len(margin), np.nan)
    rows = np.flatnonzero(on.any(axis=1))
    at_start = rows[i[rows] == 0]
    out[at_start] = c0[0]
    inner = rows[i[rows] > 0]
    j = i[inner]
    m0, m1 = margin[inner, j - 1], margin[inner, j]
    out[inner] = c0[j - 1] + (c0[j] - c0[j - 1]) * (-m0) / (m1 - m0)
    return out


def omega_margin(proba: pd.DataFrame) -> np.ndarray:
    """P(omega) minus the largest other outcome's probability: >= 0 where omega is the most probable."""
    return proba["omega"].to_numpy(dtype=float) - proba.drop(columns=["omega"]).to_numpy(dtype=float).max(axis=1)


def no_shape_margin(proba: pd.DataFrame) -> np.ndarray | None:
    """The largest no-shape outcome's probability minus the largest shape outcome's (None: binary)."""
    without = [c for c in proba.columns if c not in SHAPE_OUTCOMES]
    if not without:
        return None
    shape = proba[[c for c in proba.columns if c in SHAPE_OUTCOMES]].to_numpy(dtype=float)
    return proba[without].to_numpy(dtype=float).max(axis=1) - shape.max(axis=1)


def classifier_onset(c0, proba: pd.DataFrame) -> Onset:
    """Omega onset from one classifier's outcome probabilities (budmap.models.portable.outcome_probabilities).
    Past it, omega giving way to an outcome without a shape (the neck closing) is the usual order;
    only a hill coming back is noted."""
    hill_back = most_probable(proba) == "hill"
    return first_onset(c0, omega_margin(proba), proba["omega"].to_numpy(dtype=float), "omega", back=hill_back)


def no_shape_onset(c0, proba: pd.DataFrame) -> Onset:
    """Where outcomes without an open shape (closed neck, no equilibrium: past a snap-through or
    the Laplace bound) become the most probable; a binary classifier does not know them."""
    margin = no_shape_margin(proba)
    if margin is None:
        return Onset(None, note="not known to this (binary) classifier")
    none = proba[[c for c in proba.columns if c not in SHAPE_OUTCOMES]].to_numpy(dtype=float)
    return first_onset(c0, margin, none.sum(axis=1), "no open shape")


BASE_C0R = 0.05
"""A classifier is read at least this finely in c0 r (refined_probabilities), whatever grid the
user gave: its training grid's own step in c0 r is 0.02-0.35 (0.0007 1/nm at r = 25-500 nm)."""
FINE_C0R = 1e-3
"""How finely a classifier's onsets are read, in c0 r (refined_probabilities): a bracket is split
until it is this narrow."""
REFINE_POINTS = 8
"""Each refined bracket is cut into this many steps per round."""
RISING = 0.1
"""A grid point where P(omega) peaks at or above this without omega being the most probable may
hide an omega window between its neighbours: both steps beside it are refined."""


def refine_brackets(c0: np.ndarray, proba: pd.DataFrame, radius_nm: float, fine_c0r: float = FINE_C0R) -> list[int]:
    """The steps (i, i + 1) of a grid to refine: where omega becomes or stops being the most
    probable outcome, where an outcome without a shape does, and beside a peak of P(omega) >=
    RISING that the grid does not show as omega (it may step over a narrow window); only steps
    wider than fine_c0r in c0 r."""
    c0 = np.asarray(c0, dtype=float)
    if len(c0) < 2:
        return []
    wide = np.diff(c0) * radius_nm > fine_c0r
    omega = omega_margin(proba) >= 0
    steps = set(np.flatnonzero(omega[1:] != omega[:-1]))
    gone = no_shape_margin(proba)
    if gone is not None:
        steps |= set(np.flatnonzero((gone[1:] >= 0) != (gone[:-1] >= 0)))
    p = proba["omega"].to_numpy(dtype=float)
    inner = np.arange(1, len(p) - 1)
    peaks = inner[(p[inner] >= RISING) & (p[inner] >= p[inner - 1]) & (p[inner] >= p[inner + 1]) & ~omega[inner]]
    for i in peaks:
        steps |= {int(i) - 1, int(i)}
    if len(p) >= 2 and not omega[-1] and p[-1] >= RISING and p[-1] > p[-2]:
        steps.add(len(p) - 2)  # still rising at the grid's end
    return sorted(int(i) for i in steps if wide[i])


def refined_probabilities(evaluate, c0, radius_nm: float, proba: pd.DataFrame | None = None,
                          fine_c0r: float = FINE_C0R, base_c0r: float = BASE_C0R,
                          rounds: int = 12) -> tuple[np.ndarray, pd.DataFrame]:
    """A classifier's outcome probabilities on the grid, on a grid of step base_c0r in c0 r over
    the same span, and on points added where its onsets lie (refine_brackets), round after round,
    until every such bracket is at most fine_c0r wide in c0 r: (c0, probabilities) sorted by c0.
    evaluate(c0 array) -> probabilities DataFrame (one column per outcome); proba: its answer on
    the grid, if known. So an onset is read to fine_c0r, not to the user's step, and a window
    narrower than the user's step is found (one narrower than base_c0r where the classifier's
    P(omega) shows it rising)."""
    c0 = np.asarray(c0, dtype=float)
    proba = evaluate(c0) if proba is None else proba.reset_index(drop=True)
    if len(c0) > 1 and base_c0r > 0:
        base = np.linspace(c0[0], c0[-1], int(np.ceil((c0[-1] - c0[0]) * radius_nm / base_c0r)) + 1)
        base = base[~np.isin(base, c0)]
        if base.size:
            c0, proba = _merged(c0, proba, base, evaluate(base))
    for _ in range(rounds):
        steps = refine_brackets(c0, proba, radius_nm, fine_c0r)
        if not steps:
            break
        cuts = max(2, min(REFINE_POINTS, int(np.ceil(np.max(np.diff(c0)[steps]) * radius_nm / fine_c0r))))
        new = np.concatenate([np.linspace(c0[i], c0[i + 1], cuts + 1)[1:-1] for i in steps])
        c0, proba = _merged(c0, proba, new, evaluate(new))
    return c0, proba


def _merged(c0, proba, new, more) -> tuple[np.ndarray, pd.DataFrame]:
    c0 = np.concatenate([c0, new])
    proba = pd.concat([proba, more.reset_index(drop=True)], ignore_index=True)
    order = np.argsort(c0, kind="stable")
    return c0[order], proba.iloc[order].reset_index(drop=True)


def c0r_grid(radius_nm: float, c0r_max: float, points: int = 100) -> np.ndarray:
    """The default c0 grid of a point: uniform in c0 r from 0 to c0r_max (the shapes depend on c0
    through c0 r, so the same steps in the physics' units at every radius)."""
    if not (c0r_max > 0 and math.isfinite(c0r_max)):
        raise ValueError(f"c0 r range top must be finite and > 0, got {c0r_max!r}")
    return np.linspace(0.0, c0r_max, points) / radius_nm


def most_probable(proba: pd.DataFrame) -> np.ndarray:
    return proba.columns.to_numpy()[np.argmax(proba.to_numpy(dtype=float), axis=1)]


@dataclass(frozen=True)
class SolverOnset:
    """The solver's own answer along one sweep's primary rows (c0 in 1/nm, lengths in nm)."""

    last_hill_per_nm: float | None
    first_omega_per_nm: float | None
    height_nm: float | None  # of the first omega
    neck_radius_nm: float | None
    max_psi_deg: float | None
    last_shape_per_nm: float | None  # highest c0 with a checked shape
    no_shape_per_nm: float | None  # first c0 without one (past it the solver finds none)
    no_shape_reason: str = ""  # the solver's status and message there
    no_shape_outcome: str = ""  # its outcome (budmap.outcomes), where the rows have one

    @property
    def onset_per_nm(self) -> float | None:
        """The onset: midway between the last hill and the first omega (the first omega alone
        without a hill before it); None without an omega."""
        if self.first_omega_per_nm is None:
            return None
        if self.last_hill_per_nm is None:
            return self.first_omega_per_nm
        return 0.5 * (self.last_hill_per_nm + self.first_omega_per_nm)

    def describe(self, verbose: bool = True) -> str:
        if self.first_omega_per_nm is None:
            text = "no omega"
            if self.last_shape_per_nm is not None:
                text += f" (last shape, a hill, at c0 = {self.last_shape_per_nm:.5g} 1/nm)"
        else:
            hill = "none" if self.last_hill_per_nm is None else f"{self.last_hill_per_nm:.6g}"
            text = (f"last hill {hill}, first omega {self.first_omega_per_nm:.6g} 1/nm: bud height "
                    f"{self.height_nm:.1f} nm, neck radius {self.neck_radius_nm:.1f} nm, max |psi| {self.max_psi_deg:.0f} deg")
        if self.no_shape_per_nm is not None:
            text += f"; no shape from c0 = {self.no_shape_per_nm:.5g} 1/nm ({self.end_text(verbose)})"
        return text

    def end_text(self, verbose: bool = False) -> str:
        """Why the open shapes end, in the same words wherever it is printed (budmap sweep,
        predict --verify): the outcome there, and the solver's status and message with verbose
        (the Laplace bound's message always: it is the physical reason)."""
        words = END_WORDS.get(self.no_shape_outcome)
        if words is None or verbose or self.no_shape_outcome == "no_equilibrium":
            return self.no_shape_reason if words is None else f"{words}: {self.no_shape_reason}"
        return words


END_WORDS = {
    "closed_neck": "closed_neck, the neck closes past the snap-through",
    "no_equilibrium": "no_equilibrium, past the Laplace bound",
    "unresolved": "unresolved, the solver found no shape here (not known why; --verbose for its status)",
}
"""The outcomes without an open shape (budmap.outcomes), as the solver's end of the open shapes reads."""


def primary_rows(records) -> pd.DataFrame:
    """The rows that label each grid point, in c0 order (a sweep's records or a dataset's rows)."""
    frame = records if isinstance(records, pd.DataFrame) else pd.DataFrame(list(records))
    if "primary" in frame.columns:
        frame = frame[frame["primary"].astype(bool)]
    return frame.sort_values("c0_per_nm", kind="stable").reset_index(drop=True)


def solver_onset(records) -> SolverOnset:
    """Last hill before the first omega, the first omega's height and neck, and where shapes end."""
    rows = primary_rows(records)
    ok = rows["converged"].astype(bool).to_numpy()
    label = rows["label"].astype(object).to_numpy()
    c0 = rows["c0_per_nm"].to_numpy(dtype=float)
    omega = np.flatnonzero(ok & (label == "omega"))
    first = int(omega[0]) if omega.size else None
    end = len(ok) if first is None else first
    before = np.flatnonzero(ok[:end] & (label[:end] == "hill"))
    last_hill = float(c0[before[-1]]) if before.size else None
    shapes = np.flatnonzero(ok)
    last_shape = float(c0[shapes[-1]]) if shapes.size else None
    failed = np.flatnonzero(~ok)
    no_shape = reason = None
    outcome = ""
    if failed.size:
        j = int(failed[0])
        no_shape, reason = float(c0[j]), f"{rows['status'].iloc[j]}: {rows['message'].iloc[j]}"
        outcome = str(rows["outcome"].iloc[j]) if "outcome" in rows.columns else ""
    if first is None:
        return SolverOnset(last_hill, None, None, None, None, last_shape, no_shape, reason or "", outcome)
    row = rows.iloc[first]
    return SolverOnset(last_hill, float(c0[first]), float(row["height_nm"]), float(row["neck_radius_nm"]),
                       float(row["max_psi_deg"]), last_shape, no_shape, reason or "", outcome)


ONSET_WORDS = {
    "smooth": "the branch from the flat membrane turns past vertical",
    "snap_through": "a snap-through: the hill folds back there and the bud jumps to an omega branch above the fold",
    "at_start": "an omega already at c0 = 0",
}
"""How an omega window opens (budmap.events), as the solver's report reads."""


@dataclass(frozen=True)
class Window:
    """An omega window on one reading of the traced branches: c0 from .. to (1/nm), how it opens
    and how it ends, and the bud at its start."""

    branch_id: int
    from_per_nm: float
    to_per_nm: float
    opens: str  # budmap.events ONSET_HOW
    closes: str  # "hill" (a hill again above it), "end" (the open shapes end), "range" (the range's top)
    height_nm: float
    neck_radius_nm: float
    max_psi_deg: float
    energy_pN_nm: float = math.nan
    primary_energy_pN_nm: float | None = None  # coexisting windows: the primary shape's at from_per_nm

    def grid_points(self, grid: np.ndarray) -> int:
        """Grid points inside the window: none means the grid stepped over it."""
        return int(np.count_nonzero((grid >= self.from_per_nm) & (grid <= self.to_per_nm)))


def _shape(summary, point) -> dict:
    return summary(point) if point is not None else dict(height_nm=math.nan, neck_radius_nm=math.nan,
                                                         max_psi_deg=math.nan, energy_pN_nm=math.nan)


def primary_windows(traced) -> list[Window]:
    """The omega windows of a BranchTrace (budmap.folds) as the grid's labels read the branches
    (policy "first"), from its events: each with the bud at its start."""
    rows = sorted(traced.events, key=lambda r: r["c0_per_nm"])
    starts = [r for r in rows if r["kind"] in ("onset", "window_opens")]
    closes = [r for r in rows if r["kind"] == "window_closes"]
    out = []
    for r in starts:
        close = next((c for c in closes if c["c0_per_nm"] > r["c0_per_nm"]), None)
        end = next(e for e in rows if e["kind"] == "end")
        to, closes_how = (close["c0_per_nm"], "hill") if close is not None else (
            end["c0_per_nm"], "range" if end["how"] == "range" else "end")
        out.append(Window(r["branch_id"], r["c0_per_nm"], to, r["how"], closes_how, r["height_nm"],
                          r["neck_radius_nm"], r["max_psi_deg"], r["energy_pN_nm"]))
    return out


def coexisting_windows(traced, summary) -> list[Window]:
    """Omega windows on stable branches other than the one that labels their c0 (metastable buds
    reached past a fold, not from the flat membrane; the odd branches between are saddles,
    budmap.dataset.primary_mask), with their energy and the labelling shape's at their start."""
    from budmap.events import branch_pieces, omega_windows, primary_pieces

    family = traced.family
    if family is None or not family.points:
        return []
    primary = primary_pieces(family)

    def labelling(c0):
        return next((p for p in primary if p.lo <= c0 <= p.hi), None)

    out = []
    for branch, pieces in branch_pieces(family).items():
        if branch % 2:
            continue  # past an odd number of folds: a saddle between two stable shapes, not a bud that can rest
        for first, last in omega_windows(pieces):
            owner = labelling(0.5 * (first.lo + last.hi))
            if owner is not None and owner.branch_id == branch:
                continue  # the labelling branch itself: a primary window
            pts = family.branch(branch)
            start = min(pts, key=lambda p: abs(p.c0_per_nm - first.lo) + (p.label != "omega"))
            shape = _shape(summary, start)
            base = owner and min(family.branch(owner.branch_id), key=lambda p: abs(p.c0_per_nm - start.c0_per_nm))
            out.append(Window(branch, first.lo, last.hi, "fold", "fold", shape["height_nm"], shape["neck_radius_nm"],
                              shape["max_psi_deg"], shape["energy_pN_nm"],
                              None if not base else _shape(summary, base)["energy_pN_nm"]))
    return sorted(out, key=lambda w: w.from_per_nm)


def branch_report(traced, grid, summary, verbose: bool = False, pressure: bool = False) -> list[str]:
    """What the traced branches say, in lines a user reads (budmap sweep and predict --verify print
    the same): the omega onset and the bud there, every omega window (and whether the grid steps
    over it), where the open shapes end and why, and the coexisting omega buds on other branches.
    Read off the located events (budmap.events), not off grid points."""
    grid = np.asarray(grid, dtype=float)
    step = float(np.min(np.diff(grid))) if grid.size > 1 else math.nan
    rows = traced.events
    end = next(r for r in rows if r["kind"] == "end")
    onset = next((r for r in rows if r["kind"] == "onset"), None)
    windows = primary_windows(traced)
    lines = []
    if traced.family is not None and not traced.family.points:  # no shape even at c0 = 0
        return [f"no shape at any c0: {END_WORDS.get(end['how'], end['how'])}: {end['message']}"]
    if onset is None:
        upto = "the range's top" if end["how"] == "range" else "where the open shapes end"
        lines.append(f"omega onset: none: the shapes stay hills up to {upto}, c0 = {end['c0_per_nm']:.6g} 1/nm")
    else:
        lines.append(f"omega onset: c0 = {onset['c0_per_nm']:.6g} 1/nm (c0 r = {onset['c0_r']:.4f} "
                     f"+- {max(onset['tolerance_c0_r'], 1e-4):.1g}): {ONSET_WORDS[onset['how']]}")
        neck = "" if not math.isfinite(onset["neck_radius_nm"]) else f", neck radius {onset['neck_radius_nm']:.1f} nm"
        lines.append(f"  the bud there: height {onset['height_nm']:.1f} nm{neck}, max |psi| {onset['max_psi_deg']:.0f} deg")
    for w in windows:
        till = {"hill": "a hill again above it", "range": "and on past the range's top"}.get(w.closes, "where the open shapes end")
        text = f"omega window: from c0 = {w.from_per_nm:.6g} to {w.to_per_nm:.6g} 1/nm ({till})"
        if grid.size > 1 and w.grid_points(grid) == 0:
            text += f"; the grid (step {step:.3g} 1/nm) steps over it: no grid point lies inside"
        lines.append(text)
    if end["how"] == "range":
        lines.append(f"open shapes up to the range's top, c0 = {end['c0_per_nm']:.6g} 1/nm")
    else:
        words = END_WORDS.get(end["how"], end["how"])
        text = f"no open shape above c0 = {end['c0_per_nm']:.6g} 1/nm (c0 r = {end['c0_r']:.4f}): {words}"
        if verbose or end["how"] == "unresolved":
            text += f" ({end['message']})"
        lines.append(text)
    others = coexisting_windows(traced, summary)
    if others:
        lines.append("coexisting omega buds on other branches (metastable: reached past a fold, not from the flat membrane):")
        for w in others:
            against = "" if w.primary_energy_pN_nm is None else f" against the primary shape's {w.primary_energy_pN_nm:.0f}"
            lines.append(f"  branch {w.branch_id}: omega from c0 = {w.from_per_nm:.6g} to {w.to_per_nm:.6g} 1/nm, neck radius "
                         f"{w.neck_radius_nm:.1f} nm and energy {w.energy_pN_nm:.0f} pN nm{against} at {w.from_per_nm:.6g}")
        if pressure:
            lines.append("  (the energies leave out the pressure's work: they compare shapes fairly only without pressure)")
    return lines


def grid_report(records, verbose: bool = False) -> list[str]:
    """A sweep without fold passing (no branches traced, no events): the onset and the end as
    its grid points show them."""
    onset = solver_onset(records)
    lines = []
    if onset.first_omega_per_nm is None:
        lines.append("omega onset: no omega on this grid" + (
            f" (last shape, a hill, at c0 = {onset.last_shape_per_nm:.6g} 1/nm)" if onset.last_shape_per_nm is not None else ""))
    else:
        hill = "none" if onset.last_hill_per_nm is None else f"{onset.last_hill_per_nm:.6g}"
        lines.append(f"omega onset: last hill {hill}, first omega {onset.first_omega_per_nm:.6g} 1/nm (grid points; "
                     "without fold passing no event is located)")
    if onset.no_shape_per_nm is None:
        lines.append("open shapes up to the grid's last c0")
    else:
        lines.append(f"no shape from c0 = {onset.no_shape_per_nm:.6g} 1/nm: {onset.end_text(verbose)}")
    return lines


# --- what predict refuses ------------------------------------------------------------------------

def far_outside(value: float, low: float, high: float) -> bool:
    """More than FAR_SPANS spans outside [low, high], or for a positive range, more than FAR_FACTOR
    below or above it (a unit slip: um for nm, 1/um for 1/nm, is a factor 1000; zero is no slip)."""
    span = high - low
    if span > 0 and (value < low - FAR_SPANS * span or value > high + FAR_SPANS * span):
        return True
    return low > 0 and value > 0 and (value < low / FAR_FACTOR or value > high * FAR_FACTOR)


RANGE_SLACK = 0.025
"""How far past a trained range's ends (as a fraction of its span) a value still counts as inside:
the range is the train split's smallest and largest value, samples of the scene's grid, whose
steps are 3.4% of the span in the paper's scenes (30 points)."""


def _describe_feature(name: str, flags: Mapping[str, str]) -> tuple[str, str]:
    """(what the feature is, which flags move it), for messages: a group by its formula."""
    if name not in GROUP_FEATURES:
        return flags.get(name, name), flags.get(name, name)
    feature = GROUP_FEATURES[name]
    movers = [flags[c] for c in feature.inputs if c in flags and c != "c0_per_nm"]
    what = "L = tension r^2 / kappa" if name == "log10_tension_group" else f"{name} ({feature.text})"
    return what, " or ".join(movers) or "the scene's fixed parameters"


def _shown(name: str, value: float) -> float:
    """A feature value as people read it: log10 L as L itself."""
    return 10.0**value if name == "log10_tension_group" else value


@dataclass(frozen=True)
class RangeCheck:
    """A model's answer on a grid against its trained ranges (range_refusals)."""

    refusals: dict[str, str]  # feature -> why it refuses the whole point (outside its range)
    outside_c0: np.ndarray  # grid points whose c0 feature lies outside its range: not answered
    c0_message: str  # what the first such grid point is, for the messages ("" if none)


def range_refusals(features, values, ranges: Mapping[str, tuple[float, float]], flags: Mapping[str, str],
                   model: str) -> RangeCheck:
    """What predict refuses of a model's answer on a grid. values: (n_grid, n_features) feature
    values (budmap.models.features).

    A value counts as inside a trained range up to RANGE_SLACK of its span past either end. A
    feature other than C0_FEATURES outside its range refuses the point (its value is the same on
    every grid point): the message names the feature (a group by its formula), its value, the
    range and the flags that move it. A grid point whose c0 feature lies outside its range is
    not answered: at a radius beyond the trained box, c0 r leaves the range long before c0
    leaves the scene's grid."""
    values = np.atleast_2d(np.asarray(values, dtype=float))
    outside_c0 = np.zeros(len(values), dtype=bool)
    out, c0_message = {}, ""
    for j, name in enumerate(features):
        lo, hi = ranges[name]
        slack = RANGE_SLACK * (hi - lo) + 1e-9 * max(abs(hi), 1e-300)
        bad = (values[:, j] < lo - slack) | (values[:, j] > hi + slack)
        if not bad.any():
            continue
        what, movers = _describe_feature(name, flags)
        v = float(values[bad, j][0])
        shown = [_shown(name, x) for x in (v, lo, hi)]
        slip = " (a unit slip?)" if far_outside(*shown) else ""
        text = f"{what} = {shown[0]:.4g} lies outside the range {model} was trained on [{shown[1]:.4g}, {shown[2]:.4g}]{slip}"
        if name in C0_FEATURES:
            outside_c0 |= bad
            c0_message = c0_message or text
            continue
        out[name] = f"{text}: {'lower' if v > hi else 'raise'} {movers} to come inside it"
    return RangeCheck(out, outside_c0, c0_message)


def check_fixed(given: Mapping[str, float], fixed: Mapping[str, float], flags: Mapping[str, str], scene: str) -> list[str]:
    """A parameter the scene holds fixed, given at another value, is an error naming the scene's value."""
    return [
        f"{flags.get(name, name)} {value:g}: scene '{scene}' fixes {name} at {fixed[name]:g} (its models never saw "
        f"another value; leave the flag out or give {fixed[name]:g})"
        for name, value in given.items()
        if name in fixed and not math.isclose(float(value), float(fixed[name]), rel_tol=1e-9, abs_tol=1e-15)
    ]


def implausible(r_nm: np.ndarray, z_nm: np.ndarray, radius_nm: float) -> str | None:
    """Why a profile (pole to clamped edge, equally spaced in arc length) is not a plausible
    membrane, or None. With r the patch radius (the flat membrane reaches 6 r), the rules are:

    - every coordinate finite;
    - it starts on the axis (r at the pole within 0.1 r of 0) and ends at the clamp (z within
      0.02 x 6 r of 0, r between 4.5 r and 6.3 r: the bud takes at most the patch's area, 4 pi r^2,
      out of the flat domain, which pulls the edge in to about 5.7 r);
    - it does not dip far below the clamp: z >= -0.05 x 6 r;
    - consecutive points are about equally far apart (between 1/3 and 3 times the median step),
      as points equally spaced in arc length are: else the curve doubles back or jumps.

    Every converged profile of the default run passes (benchmarks/predict.py --check-dataset).
    """
    r = np.asarray(r_nm, dtype=float)
    z = np.asarray(z_nm, dtype=float)
    edge = 6.0 * float(radius_nm)
    if not (np.isfinite(r).all() and np.isfinite(z).all()):
        return "non-finite coordinates"
    if abs(r[0]) > 0.1 * radius_nm:
        return f"does not start on the axis (r = {r[0]:.1f} nm at the pole)"
    if not 4.5 * radius_nm <= r[-1] <= 6.3 * radius_nm:
        return f"does not reach the clamped edge (r = {r[-1]:.1f} nm at the end; the edge lies near {edge:.0f} nm)"
    if abs(z[-1]) > 0.02 * edge:
        return f"does not end at the clamp (z = {z[-1]:.1f} nm at the edge)"
    if z.min() < -0.05 * edge:
        return f"dips far below the clamp (z down to {z.min():.1f} nm)"
    step = np.hypot(np.diff(r), np.diff(z))
    median = float(np.median(step))
    if median <= 0 or step.min() < median / 3 or step.max() > 3 * median:
        return f"points not equally spaced along the curve (steps {step.min():.1f} to {step.max():.1f} nm): it doubles back or jumps"
    return None


def bud_size(r_nm: np.ndarray, z_nm: np.ndarray) -> tuple[float, float | None]:
    """(pole height, neck radius) of a profile in nm. The neck as budmap.shapes.neck_radius finds it
    on the solution (where cos psi turns positive again), read off the profile: the first local
    minimum of r after r starts to fall (the overhang); None for a hill (r never falls)."""
    r = np.asarray(r_nm, dtype=float)
    z = np.asarray(z_nm, dtype=float)
    height = float(z[0] - z[-1])
    falling = np.flatnonzero(np.diff(r) < 0)
    if falling.size == 0:
        return height, None
    start = int(falling[0])
    rising_again = np.flatnonzero(np.diff(r[start:]) > 0)
    if rising_again.size == 0:
        return height, None
    return height, float(r[start + int(rising_again[0])])


# --- which models to serve ------------------------------------------------------------------------

SKILL_MARGIN = 0.1
"""A classifier must beat the no-skill average precision on its test split by this much."""


def metrics_problem(metrics: Mapping | None, classifier: bool) -> tuple[str, str] | None:
    """("fails" or "unchecked", why) for a model against its own test metrics
    (results/{scene}/metrics/{model}.json), or None when it passes.

    A classifier fails when its test average precision is not SKILL_MARGIN above the no-skill
    row's (it ranks omegas no better than their share). A regressor fails when its test mean
    normalised error (the paper's) is worse than the kNN reference's on the same split (it has
    learnt less of the shapes than averaging the 5 nearest training shapes). No metrics, or a
    test split too small to score, leaves the model unchecked.
    """
    if metrics is None:
        return "unchecked", "no metrics file"
    test = metrics.get("test")
    if classifier:
        ap = _omega_average_precision(test)
        no_skill = _omega_average_precision(((metrics.get("reference") or {}).get("no_skill") or {}).get("test"))
        if ap is None or no_skill is None:
            return "unchecked", "its test split cannot score it (one class or no rows)"
        if ap < no_skill + SKILL_MARGIN:
            return "fails", f"test average precision {ap:.3f} is not {SKILL_MARGIN:g} above no skill ({no_skill:.3f})"
        return None
    own = ((test or {}).get("all") or {}).get("normalised_error")
    knn = next(iter((metrics.get("reference") or {}).values()), {}).get("test", {}).get("all", {}).get("normalised_error")
    if own is None or knn is None:
        return "unchecked", "its test split cannot score it"
    if own > knn:
        mae = test["all"].get("mae_nm")
        return "fails", (f"test normalised error {own:.3f} (MAE {mae:.1f} nm) is worse than the kNN reference's "
                f"{knn:.3f}: it has not learnt the shapes")
    return None


def _omega_average_precision(scores: Mapping | None) -> float | None:
    """A split's omega average precision: a binary model's own, a multi-class model's on its rows
    with a shape (`binary_hill_omega`, the paper's score: the onset is where omega takes over from
    hill); None when the split could not score it."""
    scores = scores or {}
    ap = scores.get("average_precision", (scores.get("binary_hill_omega") or {}).get("average_precision"))
    return None if ap is None else float(ap)


def classifier_score(metrics: Mapping | None) -> float:
    """Test omega average precision (the ranking of best_classifier); -1 when unknown."""
    ap = _omega_average_precision((metrics or {}).get("test"))
    return -1.0 if ap is None else ap


BEST_RULE = ("the classifier that passes its own test metrics (its test split scores it, SKILL_MARGIN above no "
             "skill) with the highest test omega average precision")
"""The one rule that names the best classifier, in words (figures, truth_slice_agreement.json)."""


def best_classifier(metrics: Mapping[str, Mapping | None]) -> tuple[str | None, str]:
    """The best of the named classifiers (name -> its metrics JSON, or None), by the one rule
    every output uses (the onset map, truth_slice_agreement.json, budmap predict): among those
    that pass their own test metrics (metrics_problem: their test split scores them, and they
    beat no skill), the highest test omega average precision; ties go to the first listed.
    (None, why) where none passes: a small scene whose test split holds one combination cannot
    score a classifier, and a map drawn from one is no answer (a 12-combination scene's onset map
    was stripes of one)."""
    passing = {name: classifier_score(m) for name, m in metrics.items() if metrics_problem(m, classifier=True) is None}
    if passing:
        return max(passing, key=passing.get), ""
    reasons = "; ".join(f"{name}: {' '.join(metrics_problem(m, classifier=True))}" for name, m in metrics.items())
    return None, f"no classifier passes its test metrics ({reasons or 'none trained'})"


def solver_onsets(dataset: pd.DataFrame, parameters) -> pd.DataFrame:
    """One row per combination of a dataset: its parameters and the solver's onset
    (last_hill_per_nm, first_omega_per_nm, onset_per_nm = their midpoint, or the first omega
    without a hill before it; last_shape_per_nm; no_shape_per_nm)."""
    out = []
    for combo, rows in dataset.groupby("combo_id", sort=True):
        got = solver_onset(rows)
        first, hill, onset = got.first_omega_per_nm, got.last_hill_per_nm, got.onset_per_nm
        out.append({"combo_id": combo, **{p: float(rows[p].iloc[0]) for p in parameters},
                    "last_hill_per_nm": np.nan if hill is None else hill,
                    "first_omega_per_nm": np.nan if first is None else first,
                    "onset_per_nm": np.nan if onset is None else onset,
                    "last_shape_per_nm": np.nan if got.last_shape_per_nm is None else got.last_shape_per_nm,
                    "no_shape_per_nm": np.nan if got.no_shape_per_nm is None else got.no_shape_per_nm})
    return pd.DataFrame(out)
