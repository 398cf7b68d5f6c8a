"""The floor under a c0 step's cost: CPU seconds per accepted step of the plain trace as the mesh
shrinks, and the line cost = floor + slope x nodes fitted through them.

A preset buys speed with fewer nodes, a looser tolerance or fewer checks. Where a step's cost is
mostly the fixed work of one solve (Python calls into scipy and LAPACK, the a-posteriori check,
the record), fewer nodes cannot make it much cheaper: the fitted floor over `balanced`'s own cost
per step is the fraction no node count removes, and 1 / that fraction the most any preset on
this implementation can gain over `balanced`.

    OMP_NUM_THREADS=1 PYTHONPATH=workflow/scripts python benchmarks/step_floor.py --combos 4

Each mesh sweeps the same combinations (benchmarks/solver.py's named two and --combos random
paper ones) over the same c0 grid; seconds are time.process_time (other jobs on a shared machine
do not inflate them), solves and Newton iterations are counted from the trace's results.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "workflow" / "scripts"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from budmap.continuation import trace  # noqa: E402
from budmap.presets import get_preset  # noqa: E402
from solver import combos  # noqa: E402

MESHES = {  # name: (preset, overrides of its initial mesh)
    "balanced x4": ("balanced", dict(n_bulk=480, edge_spacing=0.1)),
    "balanced x2": ("balanced", dict(n_bulk=240, edge_spacing=0.2)),
    "balanced": ("balanced", {}),
    "fast": ("fast", {}),
    "fast, half the bulk and edge": ("fast", dict(n_bulk=40, edge_halfwidth=4.0, pole_nodes=4)),
}


def measure(preset, params_list, grid) -> dict:
    t0 = time.process_time()
    steps, nodes = 0, []
    for params in params_list:
        for rec, res in trace(params, grid, preset):
            if rec["bvp_converged"]:
                steps += 1
                if res is not None:
                    nodes.append(res.a.size)
    cpu = time.process_time() - t0
    return {"cpu_s": cpu, "accepted_steps": steps, "ms_per_step": 1e3 * cpu / max(steps, 1),
            "median_nodes": float(np.median(nodes)) if nodes else float("nan")}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--combos", type=int, default=4, help="random paper combinations besides the named ones")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--c0-max", type=float, default=0.07)
    ap.add_argument("--backend", default=None, choices=("compiled", "numpy"), help="default: the library's, compiled")
    args = ap.parse_args(argv)
    params_list = combos(args.combos, args.seed)
    grid = np.linspace(0.0, args.c0_max, args.steps)
    rows = []
    for name, (base, overrides) in MESHES.items():
        row = {"mesh": name, **measure(get_preset(base, backend=args.backend, **overrides), params_list, grid)}
        rows.append(row)
        print(f"{name:30s} {row['ms_per_step']:6.2f} ms per accepted step, median {row['median_nodes']:5.0f} nodes, "
              f"{row['accepted_steps']} steps", flush=True)
    n = np.array([r["median_nodes"] for r in rows])
    c = np.array([r["ms_per_step"] for r in rows])
    slope, floor = np.polyfit(n, c, 1)
    balanced = next(r for r in rows if r["mesh"] == "balanced")
    fast = next(r for r in rows if r["mesh"] == "fast")
    print(f"fit: {floor:.2f} ms + {1e3 * slope:.2f} us per node; the floor is {floor / balanced['ms_per_step']:.0%} "
          f"of balanced's step, so no node count gains more than {balanced['ms_per_step'] / floor:.2f}x over "
          f"balanced; fast gains {balanced['ms_per_step'] / fast['ms_per_step']:.2f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
