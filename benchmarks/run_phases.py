"""Where a workflow run's wall time went, from Snakemake's own log.

    python benchmarks/run_phases.py [.snakemake/log/<run>.snakemake.log] [--cores 2] [--jobs]

Reads each job's start ("[date]" then "rule NAME:" ... "jobid: N", "threads: T") and end
("Finished jobid: N") and prints, in seconds after the first job: the whole run, the solve
phase (up to the end of the last `solve` job) and what follows it, with the core-seconds left
idle in each (cores minus the threads of the jobs running, second by second), and the job time
per rule. --jobs lists every job but the solves. Default log: the newest in .snakemake/log.
The log has one-second resolution; a run of tens of minutes needs no better.
"""

from __future__ import annotations

import argparse
import datetime
import re
from collections import defaultdict
from pathlib import Path

STAMP = re.compile(r"\[(\w+ \w+ +\d+ [\d:]+ \d+)\]")
RULE = re.compile(r"(?:local)?rule (\w+):")
JOBID = re.compile(r"\s+jobid: (\d+)")
THREADS = re.compile(r"\s+threads: (\d+)")
FINISHED = re.compile(r"Finished jobid: (\d+)")


def read_jobs(path: Path) -> list[dict]:
    """Every finished job: rule, threads, start and end (datetimes)."""
    jobs, stamp, rule, current = {}, None, None, None
    for line in path.read_text().splitlines():
        if m := STAMP.match(line):
            stamp = datetime.datetime.strptime(m.group(1), "%a %b %d %H:%M:%S %Y")
        elif m := RULE.match(line):
            rule = m.group(1)
        elif (m := JOBID.match(line)) and rule:
            current = jobs[m.group(1)] = {"rule": rule, "threads": 1, "start": stamp, "end": None}
            rule = None
        elif (m := THREADS.match(line)) and current is not None:
            current["threads"] = int(m.group(1))
        elif m := FINISHED.match(line):
            if m.group(1) in jobs:
                jobs[m.group(1)]["end"] = stamp
            current = None
    done = [j for j in jobs.values() if j["end"] is not None]
    if not done:
        raise SystemExit(f"{path}: no finished job found")
    return sorted(done, key=lambda j: j["start"])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("log", type=Path, nargs="?", default=None)
    parser.add_argument("--cores", type=int, default=2, help="the run's -j (cores available)")
    parser.add_argument("--jobs", action="store_true", help="list every job but the solves")
    args = parser.parse_args(argv)
    path = args.log or max(Path(".snakemake/log").glob("*.snakemake.log"))
    jobs = read_jobs(path)
    t0 = jobs[0]["start"]
    for j in jobs:
        j["from"], j["to"] = (int((j[k] - t0).total_seconds()) for k in ("start", "end"))
    total = max(j["to"] for j in jobs)
    used = [0] * total
    for j in jobs:
        for s in range(j["from"], j["to"]):
            used[s] += j["threads"]
    idle = [max(args.cores - u, 0) for u in used]
    solves = [j["to"] for j in jobs if j["rule"] == "solve"]
    solve_end = max(solves) if solves else 0
    print(f"{path}: {len(jobs)} jobs, {total} s from the first job's start to the last job's end")
    for name, lo, hi in (("solve phase", 0, solve_end), ("after the solve", solve_end, total)):
        print(f"  {name:16s} {lo:6d} - {hi:6d} s  wall {hi - lo:6d} s  idle core-seconds {sum(idle[lo:hi]):6d}")
    per_rule, count = defaultdict(int), defaultdict(int)
    for j in jobs:
        per_rule[j["rule"]] += j["to"] - j["from"]
        count[j["rule"]] += 1
    print("job wall time per rule (s):")
    for rule, seconds in sorted(per_rule.items(), key=lambda kv: -kv[1]):
        print(f"  {rule:28s} {count[rule]:4d} jobs {seconds:7d}")
    if args.jobs:
        for j in jobs:
            if j["rule"] != "solve":
                print(f"  {j['rule']:28s} {j['from']:6d} {j['to']:6d}  threads {j['threads']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
