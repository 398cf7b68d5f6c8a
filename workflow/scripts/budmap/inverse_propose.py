"""The search's first phase (budmap.inverse.Search): proposals for where the observed profile's
parameters lie, from the scaled shape regressor on a Sobol sample of the scene's box (two zoom
rounds round the best) and from the solver shapes the models were trained on, ranked by the
same misfit; and the seeds picked from them, far enough apart to reach separate regions. Nothing
here solves: the solver decides later."""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy.stats import qmc

from .contour import polyline_distances_batch
from .groups import past_laplace_bound
from .models.features import LAPLACE_INPUTS


class Proposals:
    """Search's proposal phase; reads self.space, self.obs, self.budget, self.seed, self.fit_offset."""

    def propose(self, regressor, library: pd.DataFrame | None = None) -> pd.DataFrame:
        """Surrogate screen of the box, then a zoom round the best proposals; the solver shapes of the
        library (the models' training rows, every branch) screened the same way; ranked by misfit."""
        sp, d = self.space, len(self.space.names)
        rng = np.random.default_rng(self.seed)
        u = qmc.Sobol(d, scramble=True, seed=rng).random(self.budget.proposals)
        table = self._screen(regressor, u)
        for half in (0.1, 0.03):
            top = table.nsmallest(8, "screen")[list(sp.names)].to_numpy()
            top_u = (top - sp.low) / (sp.high - sp.low)
            z = qmc.Sobol(d, scramble=True, seed=rng).random(self.budget.zoom)
            zoom_u = np.clip(top_u[np.arange(len(z)) % len(top_u)] + 2.0 * half * (z - 0.5), 0.0, 1.0)
            table = pd.concat([table, self._screen(regressor, zoom_u)], ignore_index=True)
        table["proposer"] = "surrogate"
        if library is not None and len(library):
            lib = library[list(sp.names)].copy()
            r = np.stack(library["r_nm"].to_numpy())
            z = np.stack(library["z_nm"].to_numpy())
            lib["screen"] = self._misfits(r, z)
            lib["proposer"] = "library"
            table = pd.concat([table, lib], ignore_index=True)
        return table.sort_values("screen", kind="stable").reset_index(drop=True)

    def _screen(self, regressor, u: np.ndarray) -> pd.DataFrame:
        import warnings

        sp = self.space
        theta = sp.low + u * (sp.high - sp.low)
        frame = pd.DataFrame(theta, columns=list(sp.names))
        if "pressure_pN_per_nm2" in frame:  # past the Laplace bound there is no shape to propose
            full = frame.assign(**{k: v for k, v in sp.fixed.items() if k not in frame})
            # every input the rule reads: it holds only where it was measured (delta 1, no Gaussian step)
            keep = ~past_laplace_bound(*(full[c].to_numpy(dtype=float) for c in LAPLACE_INPUTS))
            frame, u = frame[keep].reset_index(drop=True), u[keep]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the scene's box may reach a little past the train split's
            r, z = regressor.predict_profiles(frame)
        frame["screen"] = self._misfits(r, z)
        return frame

    def _misfits(self, r: np.ndarray, z: np.ndarray) -> np.ndarray:
        """Mean squared distance / sigma^2 of (a subsample of) the observed points to each 50-point profile."""
        pick = np.unique(np.linspace(0, self.obs.n - 1, min(self.obs.n, self.budget.screen_points)).round().astype(int))
        ro, zo = self.obs.r_nm[pick], self.obs.z_nm[pick]
        if self.fit_offset:  # the pole is the first observed point: align pole heights
            z = z + (zo[0] - z[:, :1])
        dist = polyline_distances_batch(ro, zo, r, z)
        return np.mean(dist**2, axis=1) / self.obs.sigma_nm**2

    def pick_seeds(self, table: pd.DataFrame, count: int | None = None) -> list[np.ndarray]:
        """The best `count` (default Budget.seeds) proposals whose parameters besides c0 differ by
        > 0.1 of the box: picked greedily in rank order, so the first k of a longer pick are the
        pick of k. self.seed_chi2: each seed's proposed misfit, as a chi2 over all the points (its
        screen, a mean over a subsample, times their number)."""
        count = self.budget.seeds if count is None else count
        sp = self.space
        u = (table[list(sp.names)].to_numpy() - sp.low) / (sp.high - sp.low)
        screen = table["screen"].to_numpy() if "screen" in table else np.full(len(u), np.nan)
        seeds: list[np.ndarray] = []
        self.seed_chi2 = []
        for row, value in zip(u, screen):
            if all(np.max(np.abs(row[1:] - s[1:])) > 0.1 for s in seeds):
                seeds.append(row)
                self.seed_chi2.append(float(value) * self.obs.n)
            if len(seeds) >= count:
                break
        return seeds
