"""A synthetic dataset with the exact DESIGN.md columns, for fast model tests.

Omega where c0 exceeds a smooth threshold in (tension, radius, pressure); the continuation
"fails" a little past it (non-converged rows, as in the real sweeps), where the neck has closed
(outcome closed_neck) except on every seventh combination (unresolved); in the pressure scene,
combinations past the Laplace bound (budmap.groups.past_laplace_bound) have no shape at all
(no_equilibrium); profiles are smooth functions of the parameters with an overhang (r decreasing
towards the pole) for omegas.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from budmap.groups import past_laplace_bound

N_POINTS = 50


def omega_threshold_per_nm(tension_pN_per_nm, radius_nm, pressure_pN_per_nm2):
    return 0.02 + 0.15 * np.asarray(tension_pN_per_nm) + 2.0 / np.asarray(radius_nm) - 40.0 * np.asarray(pressure_pN_per_nm2)


def _profile(radius, c0, threshold):
    s = np.linspace(0.0, 1.0, N_POINTS)  # arc length from pole (0) to clamped edge (1)
    edge = 3.0 * radius
    drive = c0 / threshold
    height = radius * 0.8 * drive**2
    bulge = 0.6 * radius * max(drive - 1.0, 0.0)  # overhang grows past the threshold
    r = edge * s + bulge * np.sin(np.pi * s) ** 2 * (1.0 - s)
    r = r - bulge * np.sin(np.pi * s) * 0.5 * (s < 0.5)
    r = np.maximum(r, 0.0)
    r[0] = 0.0
    z = height * (1.0 - s) ** 2
    return r, z


def synthetic_dataset(n_combos: int = 80, n_c0: int = 25, seed: int = 0, scene: str = "pressure") -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    tension = rng.uniform(0.003, 0.15, n_combos)
    radius = rng.uniform(25.0, 500.0, n_combos)
    pressure = rng.uniform(0.0, 3.0e-4, n_combos) if scene == "pressure" else np.zeros(n_combos)
    rigidity = rng.uniform(0.125, 1.25, n_combos) if scene == "rigidity" else np.ones(n_combos)
    split_of = rng.choice(["train", "validation", "test"], size=n_combos, p=[0.7, 0.15, 0.15])
    c0_grid = np.linspace(0.0, 0.07, n_c0)
    rows = []
    for combo in range(n_combos):
        thr = omega_threshold_per_nm(tension[combo], radius[combo], pressure[combo]) * rigidity[combo] ** 0.3
        # no_equilibrium where the physics says so: past the Laplace bound and bending's slack
        no_equilibrium = bool(past_laplace_bound(pressure[combo], tension[combo], radius[combo]))
        for step, c0 in enumerate(c0_grid):
            converged = bool(c0 < thr + 0.006) and not no_equilibrium
            omega = bool(c0 > thr)
            if converged:
                outcome = "omega" if omega else "hill"
            else:
                outcome = "no_equilibrium" if no_equilibrium else ("unresolved" if combo % 7 == 3 else "closed_neck")
            r, z = _profile(radius[combo], c0, thr)
            rows.append(
                {
                    "scene": scene,
                    "combo_id": combo,
                    "paper_index": pd.NA,
                    "shard": combo // 20,
                    "radius_nm": radius[combo],
                    "tension_pN_per_nm": tension[combo],
                    "pressure_pN_per_nm2": pressure[combo],
                    "rigidity_ratio": rigidity[combo],
                    "kappa_pN_nm": 320.0,
                    "edge_steepness": 20.0,
                    "gaussian_modulus_step": 0.0,
                    "step": step,
                    "branch_id": 0,
                    "primary": True,
                    "bvp_converged": converged,
                    "c0_per_nm": c0,
                    "status": "converged" if converged else "no_convergence",
                    "message": "",
                    "converged": converged,
                    "label": ("omega" if omega else "hill") if converged else None,
                    "omega": omega if converged else None,
                    "outcome": outcome,
                    "max_psi_deg": 120.0 if omega else 45.0,
                    "neck_radius_nm": 0.5 * radius[combo] if omega else np.nan,
                    "height_nm": float(z[0]),
                    "energy_pN_nm": 0.0,
                    "r_nm": r.tolist() if converged else [np.nan] * N_POINTS,
                    "z_nm": z.tolist() if converged else [np.nan] * N_POINTS,
                    "n_nodes": 200,
                    "residual": 1e-4,
                    "seconds": 0.01,
                    "n_solutions": int(converged),
                    "split": split_of[combo],
                }
            )
    return pd.DataFrame(rows)


def write_synthetic_dataset(path, **kwargs) -> None:
    """The synthetic frame through budmap.dataset.SCHEMA (so its columns are the contract's)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from budmap.dataset import SCHEMA

    pq.write_table(pa.Table.from_pandas(synthetic_dataset(**kwargs), schema=SCHEMA, preserve_index=False), path)


def synthetic_onset_c0r(tension_group, laplace_fraction):
    """The synthetic events' onset, a smooth surface in the groups: sqrt(1/2 + 4 L) (1 - P / 2L)."""
    return np.sqrt(0.5 + 4.0 * np.asarray(tension_group)) * (1.0 - np.asarray(laplace_fraction))


def synthetic_events(n_combos: int = 120, seed: int = 0, noise: float = 0.002,
                     tension_groups: tuple[float, float] = (0.05, 100.0)) -> pd.DataFrame:
    """Boundary events (budmap.dataset.EVENT_SCHEMA's columns) of a pressure scene whose omega
    onset is synthetic_onset_c0r and whose open shapes end at 1.4 x the onset + 0.3 (neck closed),
    both times a relative Gaussian noise of `noise`, located to 1e-4 in c0 r: radii 25-500 nm,
    L = tension r^2 / kappa over tension_groups (log-uniform), P / 2L from 0 to 0.6."""
    rng = np.random.default_rng(seed)
    radius = np.exp(rng.uniform(np.log(25.0), np.log(500.0), n_combos))
    L = 10.0 ** rng.uniform(*np.log10(tension_groups), n_combos)
    f = rng.uniform(0.0, 0.6, n_combos)
    tension = L * 320.0 / radius**2
    pressure = f * 2.0 * tension / radius
    onset = synthetic_onset_c0r(L, f) * (1.0 + noise * rng.standard_normal(n_combos))
    end = (1.4 * onset + 0.3) * (1.0 + noise * rng.standard_normal(n_combos))
    rows = []
    for i in range(n_combos):
        base = {"scene": "pressure", "combo_id": i, "paper_index": None, "shard": 0, "radius_nm": radius[i],
                "tension_pN_per_nm": tension[i], "pressure_pN_per_nm2": pressure[i], "rigidity_ratio": 1.0,
                "kappa_pN_nm": 320.0, "edge_steepness": 20.0, "gaussian_modulus_step": 0.0, "branch_id": 0,
                "max_psi_deg": np.nan, "height_nm": np.nan, "neck_radius_nm": np.nan, "energy_pN_nm": np.nan,
                "message": "synthetic"}
        for k, (kind, c0r, how) in enumerate((("onset", onset[i], "smooth"), ("end", end[i], "closed_neck"))):
            rows.append({**base, "event_index": k, "kind": kind, "c0_r": c0r, "c0_per_nm": c0r / radius[i],
                         "tolerance_c0_r": 1e-4, "how": how})
    return pd.DataFrame(rows)
