"""The workflow on a real SLURM cluster, through the shipped profile (profiles/slurm).

Needs a running cluster described by the env file that .ci/slurm/start.sh writes (SLURM_CONF, account,
partition), named by BUDMAP_SLURM_ENV; .ci/run starts one as root. Without it these tests skip.
The profile is copied and its two placeholders filled in, as a user would; CI only shortens the
status-check and file-latency waits on the command line.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import pandas as pd
import pytest
import yaml

from workflow_helpers import BACKGROUND_NICE, ROOT, comparable, copy_repo, run_env, snakemake_command

from budmap.dataset import read_dataset

SMOKE = ("--configfile", "config/smoke.yaml")
SCENES = ("pressure", "rigidity")
DATASETS = tuple(f"results/{scene}/dataset.parquet" for scene in SCENES)
PROFILE = ROOT / "profiles" / "slurm" / "config.yaml"
PLACEHOLDERS = {"slurm_account": "YOUR_ACCOUNT", "slurm_partition": "YOUR_PARTITION"}
# Only the waits differ from the user's run: a 1-node cluster answers at once.
CI_WAITS = ("--slurm-init-seconds-before-status-checks", "5", "--latency-wait", "5")
# One Snakemake run through SLURM (a hang guard: about 4 minutes each, most of it waiting on sbatch
# and status checks; they start with the session and run beside the other tests, tests/conftest.py)
RUN_TIMEOUT_S = 600

pytestmark = pytest.mark.workflow


def _read_env_file(path: Path) -> dict[str, str]:
    """`export KEY=VALUE` lines, as start.sh writes them."""
    pairs = {}
    for line in path.read_text().splitlines():
        match = re.fullmatch(r"export (\w+)=(.*)", line.strip())
        if match:
            pairs[match[1]] = match[2]
    return pairs


def _skip_reason() -> str | None:
    """Why these tests skip (no cluster configured), or None."""
    if not os.environ.get("BUDMAP_SLURM_ENV"):
        return "no SLURM cluster: BUDMAP_SLURM_ENV is unset (.ci/run starts one with .ci/slurm/start.sh)"
    if shutil.which("sbatch") is None or shutil.which("sacct") is None:
        return "no SLURM cluster: sbatch/sacct not on PATH (.ci/slurm/install.sh installs them)"
    return None


@pytest.fixture(scope="module")
def slurm_env() -> dict[str, str]:
    """The environment for SLURM clients; skips when no cluster is configured, fails when the
    configured one does not answer (CI must not silently lose this test)."""
    reason = _skip_reason()
    if reason:
        pytest.skip(reason)
    return _answering_env()


def _answering_env() -> dict[str, str]:
    env_file = os.environ["BUDMAP_SLURM_ENV"]
    env = {**run_env(), **_read_env_file(Path(env_file))}
    # The jobs run this interpreter's Snakemake: put its environment first for them too.
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env['PATH']}"
    missing = {"SLURM_CONF", "BUDMAP_SLURM_ACCOUNT", "BUDMAP_SLURM_PARTITION"} - set(env)
    assert not missing, f"{env_file} lacks {sorted(missing)}"
    state = subprocess.run(
        ["sinfo", "-h", "-p", env["BUDMAP_SLURM_PARTITION"], "-o", "%a %t"],
        env=env, capture_output=True, text=True, timeout=30,
    )
    assert state.returncode == 0 and state.stdout.split()[:1] == ["up"], (
        f"BUDMAP_SLURM_ENV={env_file} is set but its cluster does not answer: {state.stdout}{state.stderr}"
    )
    return env


def _user_profile(dest: Path, env: dict[str, str]) -> Path:
    """The shipped profile with its placeholders replaced by the test cluster's account and partition."""
    profile = yaml.safe_load(PROFILE.read_text())
    resources = profile["default-resources"]
    assert {key: resources.get(key) for key in PLACEHOLDERS} == PLACEHOLDERS, "profile placeholders changed"
    resources["slurm_account"] = env["BUDMAP_SLURM_ACCOUNT"]
    resources["slurm_partition"] = env["BUDMAP_SLURM_PARTITION"]
    dest.mkdir(parents=True)
    (dest / "config.yaml").write_text(yaml.safe_dump(profile, sort_keys=False))
    return dest


@dataclass
class Run:
    """One Snakemake run started in the background; its output goes to a file (no pipe to fill)."""

    cwd: Path
    proc: subprocess.Popen
    log: Path

    @classmethod
    def start(cls, cwd: Path, command: list[str], env: dict[str, str]) -> "Run":
        log = cwd.parent / f"{cwd.name}.out"
        # `timeout -k`: SIGTERM first lets the SLURM plugin scancel its jobs, SIGKILL if it hangs.
        wrapped = [*BACKGROUND_NICE, "timeout", "-k", "10", str(RUN_TIMEOUT_S), *command]
        with log.open("w") as out:
            proc = subprocess.Popen(
                wrapped, cwd=cwd, env=env, stdout=out, stderr=subprocess.STDOUT, start_new_session=True
            )
        return cls(cwd, proc, log)

    def stop(self) -> None:
        """Kill the run if it is still going (a session that ends before it is read)."""
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGTERM)
            try:
                self.proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)

    def finish(self) -> tuple[int, str]:
        try:
            code = self.proc.wait(timeout=RUN_TIMEOUT_S + 30)
        finally:
            if self.proc.poll() is None:  # only if `timeout` itself hung: its whole session goes
                os.killpg(self.proc.pid, signal.SIGKILL)
        output = self.log.read_text()
        assert code not in (124, 137), f"Snakemake timed out after {RUN_TIMEOUT_S}s in {self.cwd}:\n{output[-5000:]}"
        return code, output


def _slurm_command(profile: Path, *args: str) -> list[str]:
    return snakemake_command("--profile", str(profile), *CI_WAITS, *args)


def _submitted_ids(output: str) -> set[str]:
    """SLURM job ids the plugin reports for sbatch calls (array tasks as JOBID_TASK)."""
    ids = set(re.findall(r"has been submitted with SLURM jobid (\d+)", output))
    for job, first, last in re.findall(r"SLURM job ID (\d+)\. The individual task IDs are (\d+)-(\d+)", output):
        ids |= {f"{job}_{task}" for task in range(int(first), int(last) + 1)}
    return ids


def _sacct(output: str, env: dict[str, str]) -> pd.DataFrame:
    """Accounting of every job of one Snakemake run (the plugin names them by the run's id)."""
    run_id = re.search(r"SLURM run ID: (\S+)", output)[1]
    fields = ["JobID", "State", "ExitCode", "Comment", "ReqMem", "Timelimit", "ReqCPUS"]
    done = subprocess.run(
        ["sacct", "-n", "-X", "-P", "--name", run_id, "-S", "now-1days", "-o", ",".join(fields)],
        env=env, capture_output=True, text=True, timeout=60, check=True,
    )
    rows = [line.split("|") for line in done.stdout.splitlines() if line]
    jobs = pd.DataFrame(rows, columns=fields)
    # The plugin's --comment is rule_<name>[_wildcards_<values>] (an array job: its first task's).
    jobs["rule"] = jobs["Comment"].str.removeprefix("rule_").str.split("_wildcards_").str[0]
    return jobs


def _job_stats(output: str) -> Counter:
    """Snakemake's 'Job stats' table: jobs planned per rule."""
    table = output[output.index("Job stats:") :].split("total")[0]
    return Counter({rule: int(n) for rule, n in re.findall(r"^(\w+)\s+(\d+)$", table, flags=re.MULTILINE)})


def _rule_resources(output: str) -> dict[str, set[tuple[int, int]]]:
    """(mem_mb, runtime) per rule, from the job blocks Snakemake prints."""
    found: dict[str, set[tuple[int, int]]] = {}
    for rule, block in re.findall(r"^(?:local)?rule (\w+):\n(.*?)(?=^\S|\Z)", output, flags=re.MULTILINE | re.DOTALL):
        mem = re.search(r"\bmem_mb=(\d+)", block)
        runtime = re.search(r"\bruntime=(\d+)", block)
        if mem and runtime:
            found.setdefault(rule, set()).add((int(mem[1]), int(runtime[1])))
    return found


FAILING = """\
rule fail:
    output:
        "never.txt",
    log:
        "fail.log",
    threads: 1
    resources:
        mem_mb=100,
        runtime=1,
    shell:
        "echo deliberately failing > {log}; exit 3"
"""


_STARTED: dict[str, Run] = {}


def start_long_runs(tmp_path_factory, items) -> list[Run]:
    """tests/conftest.py's hook: this module's runs start with the session (they mostly wait on
    SLURM while the other tests run)."""
    return list(start_runs(tmp_path_factory).values())


def start_runs(tmp_path_factory, env: dict[str, str] | None = None) -> dict[str, Run]:
    """Side by side, to keep the module within minutes: the smoke datasets through sbatch with the
    user's profile and a one-rule workflow whose job fails (the reference datasets are the
    session's smoke run's, tests/conftest.py, from the same commit). Started once per session, with the session
    (start_long_runs) or by the `runs` fixture. Nothing starts where the tests skip or the cluster
    does not answer (slurm_env then says so)."""
    if not _STARTED and _skip_reason() is None:
        try:
            env = env or _answering_env()
        except AssertionError:
            return _STARTED
        _STARTED.update(_start(tmp_path_factory.mktemp("runs"), env))
    return _STARTED


@pytest.fixture(scope="module")
def runs(slurm_env, tmp_path_factory) -> dict[str, tuple[Path, int, str]]:
    """The runs of start_runs, finished. Name -> (working dir, exit code, output)."""
    started = start_runs(tmp_path_factory, slurm_env)
    return {name: (run.cwd, *run.finish()) for name, run in started.items()}


def _start(base: Path, slurm_env: dict[str, str]) -> dict[str, Run]:
    source = copy_repo(base / "source")  # one snapshot: the working tree may change meanwhile
    profile = _user_profile(base / "profile", slurm_env)
    (base / "failing").mkdir()
    (base / "failing" / "Snakefile").write_text(FAILING)
    started = {
        "slurm": Run.start(Path(shutil.copytree(source, base / "slurm")), _slurm_command(profile, *DATASETS, *SMOKE), slurm_env),
        "failing": Run.start(base / "failing", _slurm_command(profile), slurm_env),
    }  # fmt: skip
    return started


@pytest.fixture(scope="module")
def local_smoke(smoke_run) -> Path:
    """The same datasets run locally with -j2: the session's smoke run (it makes every target)."""
    return smoke_run


@pytest.fixture(scope="module")
def slurm_smoke(runs, slurm_env) -> tuple[Path, str, pd.DataFrame]:
    repo, code, output = runs["slurm"]
    assert code == 0, output[-8000:]
    return repo, output, _sacct(output, slurm_env)


def test_every_job_went_through_sbatch(slurm_smoke):
    _, output, jobs = slurm_smoke
    planned = _job_stats(output)
    # rule all is not a job for these targets; compile_solver runs once (its record is missing in a
    # fresh copy) and goes through sbatch like the rest
    assert set(planned) == {"compile_solver", "sample", "solve", "merge"}, planned
    assert set(jobs["JobID"]) == _submitted_ids(output), jobs
    assert Counter(jobs["rule"]) == planned, jobs
    assert (jobs["State"] == "COMPLETED").all() and (jobs["ExitCode"] == "0:0").all(), jobs
    assert "Submitted array job" in output  # the profile's slurm-array-jobs: solve
    assert not re.search(r"^localrule", output, flags=re.MULTILINE), "a job ran on the submit host"


def test_rule_resources_reach_sbatch(slurm_smoke):
    """mem_mb -> --mem, runtime -> --time, threads -> --cpus-per-task, per rule as the rules set them."""
    _, output, jobs = slurm_smoke
    wanted = _rule_resources(output)
    for rule, group in jobs.groupby("rule"):
        granted = {(int(mem.rstrip("M")), _minutes(limit)) for mem, limit in zip(group["ReqMem"], group["Timelimit"])}
        # An array job's memory request carries the plugin's small payload allowance (a few MB).
        assert all(any(m <= mem <= m + 8 and t == limit for m, t in wanted[rule]) for mem, limit in granted), (
            rule, granted, wanted[rule],
        )  # fmt: skip
    assert (jobs["ReqCPUS"] == "1").all(), jobs  # every budmap rule has threads: 1 on the smoke config


def _minutes(limit: str) -> int:
    days, _, clock = limit.rpartition("-")
    hours, minutes, seconds = (int(part) for part in clock.split(":"))
    return int(days or 0) * 1440 + hours * 60 + minutes + (seconds > 0)


@pytest.mark.parametrize("target", DATASETS)
def test_slurm_dataset_equals_local(slurm_smoke, local_smoke, target):
    pd.testing.assert_frame_equal(
        comparable(read_dataset(slurm_smoke[0] / target)), comparable(read_dataset(local_smoke / target))
    )


def test_failing_job_is_reported_failed(runs, slurm_env):
    work, code, output = runs["failing"]
    assert code != 0, output[-5000:]
    assert "Error in rule fail" in output and not (work / "never.txt").exists()
    jobs = _sacct(output, slurm_env)
    retries = yaml.safe_load(PROFILE.read_text())["retries"]
    assert len(jobs) == 1 + retries and set(jobs["JobID"]) == _submitted_ids(output), jobs
    assert (jobs["State"] == "FAILED").all() and (jobs["ExitCode"] != "0:0").all(), jobs
    for job_id in jobs["JobID"]:
        assert re.search(rf"SLURM-job '{job_id}' failed, SLURM status is: 'FAILED'", output), output[-5000:]
        # A failed job's SLURM log is kept, and it shows the rule's own exit status.
        slurm_log = work / ".snakemake" / "slurm_logs" / "rule_fail" / f"{job_id}.log"
        assert "returned non-zero exit status 3" in slurm_log.read_text(), slurm_log
