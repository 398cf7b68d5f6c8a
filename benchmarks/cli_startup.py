"""How long `budmap --help` and `budmap sweep --help` take, and what `import budmap.cli` loads.

    PYTHONPATH=workflow/scripts python benchmarks/cli_startup.py [--repeat 5]

Runs each command --repeat times in a fresh interpreter and prints the median wall and CPU time
(user + system of the child), beside the import of the model code (budmap.models.io: torch,
xgboost, scikit-learn) that the CLI used to load at start-up, measured the same way in the same
run; and lists the heavy packages `import budmap.cli` + building the parser loads (none is the
target). `python -X importtime -m budmap.cli --help` shows the import tree itself.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import time

COMMANDS = {
    "python -c pass (the interpreter alone)": [sys.executable, "-c", "pass"],
    "budmap --help": [sys.executable, "-m", "budmap.cli", "--help"],
    "budmap sweep --help": [sys.executable, "-m", "budmap.cli", "sweep", "--help"],
    "budmap predict --help": [sys.executable, "-m", "budmap.cli", "predict", "--help"],
    "import budmap.models.io (before: at start-up)": [sys.executable, "-c", "import budmap.models.io"],
}
HEAVY = ("numpy", "pandas", "pyarrow", "scipy", "torch", "sklearn", "xgboost")


def timed(cmd: list[str]) -> tuple[float, float]:
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    print(f"{'command':<48} {'wall s (median)':>16} {'cpu s (median)':>15}")
    for name, cmd in COMMANDS.items():
        runs = [timed(cmd) for _ in range(args.repeat)]
        wall, cpu = statistics.median(r[0] for r in runs), statistics.median(r[1] for r in runs)
        print(f"{name:<48} {wall:>16.3f} {cpu:>15.3f}")
    code = ("import sys, budmap.cli as c; c.build_parser(); "
            f"print([m for m in {HEAVY!r} if m in sys.modules])")
    loaded = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True, env=os.environ)
    print(f"heavy packages loaded by import budmap.cli + build_parser(): {loaded.stdout.strip()}")


if __name__ == "__main__":
    main()
