"""The workflow end to end on the smoke config, in temporary copies of the repository:
the -j2 run, lint and format, resume after a killed solve job and after a killed run (the README's
command, at two moments of the kill), and -j1 / -j2 determinism."""

from __future__ import annotations

import copy
import json
import os
import platform
import re
import shutil
import signal
import subprocess
import sys
import time
from functools import partial
from importlib import metadata
from pathlib import Path

import pandas as pd
import psutil
import pyarrow.parquet as pq
import pytest
import yaml

from workflow_helpers import (
    BACKGROUND_NICE,
    ROOT,
    InBackground,
    comparable,
    copy_repo,
    in_background_once,
    run_env,
    snakemake,
    snakemake_command,
)

from budmap.dataset import (
    EVENT_SCHEMA,
    FOLD_SCHEMA,
    SCHEMA,
    SPLITS,
    read_dataset,
    read_provenance,
    with_provenance,
    write_parquet_atomic,
)
from budmap.events import EVENT_KINDS

SMOKE = ("--configfile", "config/smoke.yaml")
SCENES = ("pressure", "rigidity")
N_COMBOS, N_STEPS, N_SHARDS = 3, 10, 2  # config/smoke.yaml

pytestmark = pytest.mark.workflow


@pytest.fixture(scope="module")
def smoke_j2(smoke_run) -> Path:
    """The whole DAG (rule all) on the smoke config with -j2: the shared run of tests/conftest.py."""
    return smoke_run


@pytest.mark.parametrize("scene", SCENES)
def test_smoke_dataset(smoke_j2: Path, scene: str):
    path = smoke_j2 / "results" / scene / "dataset.parquet"
    assert pq.read_schema(path).remove_metadata().equals(SCHEMA)
    data = read_dataset(path)
    primary = data[data["primary"]]
    assert len(primary) == N_COMBOS * N_STEPS
    assert sorted(primary.groupby("combo_id")["step"].apply(sorted).tolist()) == [list(range(N_STEPS))] * N_COMBOS
    # split by combination: no combination in two splits, and a tiny run still has all three
    assert (data.groupby("combo_id")["split"].nunique() == 1).all()
    assert set(data["split"]) == set(SPLITS)
    assert (data["scene"] == scene).all() and data["paper_index"].notna().all()
    # failed solves are rows with their status, never a failed job
    assert data.loc[~data["converged"], "status"].ne("converged").all()
    assert data.loc[data["converged"], "label"].isin(["omega", "hill"]).all()
    # every grid point has an outcome; a shape's is its label (budmap.outcomes)
    assert primary["outcome"].isin(["hill", "omega", "closed_neck", "no_equilibrium", "unresolved"]).all()
    assert (data.loc[data["converged"], "outcome"] == data.loc[data["converged"], "label"]).all()
    # n_solutions: the checked shapes at each grid point, on every row of it
    counted = data.groupby(["combo_id", "step"])["converged"].transform("sum")
    assert (data["n_solutions"] == counted).all()
    info = read_provenance(path)
    assert info["scene"]["name"] == scene and info["scene"]["c0_per_nm"]["steps"] == N_STEPS
    assert info["solver"]["preset"] == "balanced" and info["solver"]["settings"]["name"] == "balanced"
    assert info["versions"]["numpy"] == metadata.version("numpy")
    assert {"commit", "dirty"} <= set(info["git"])
    # every shard solved here, on one floating-point path (budmap.dataset.arithmetic)
    (path_info,) = info["arithmetic"]
    assert path_info["shards"] == sorted(data["shard"].unique()) and path_info["arithmetic"]["machine"] == platform.machine()


@pytest.mark.parametrize("scene", SCENES)
def test_smoke_folds_table(smoke_j2: Path, scene: str):
    """results/{scene}/folds.parquet: every fold of a combination of the dataset, each verified
    by its checked neighbours (both below an upper fold's c0, both above a lower fold's)."""
    path = smoke_j2 / "results" / scene / "folds.parquet"
    assert pq.read_schema(path).remove_metadata().equals(FOLD_SCHEMA)
    folds = pq.read_table(path).to_pandas()
    data = read_dataset(smoke_j2 / "results" / scene / "dataset.parquet")
    assert set(folds["combo_id"]) <= set(data["combo_id"])
    upper = folds["kind"] == "upper"
    assert (folds.loc[upper, ["c0_before_per_nm", "c0_after_per_nm"]].max(axis=1) <= folds.loc[upper, "c0_per_nm"]).all()
    assert (folds.loc[~upper, ["c0_before_per_nm", "c0_after_per_nm"]].min(axis=1) >= folds.loc[~upper, "c0_per_nm"]).all()
    # a combination with folds has rows on the branches they join
    for row in folds.itertuples():
        branches = set(data.loc[data["combo_id"] == row.combo_id, "branch_id"])
        assert row.branch_before in branches


@pytest.mark.parametrize("scene", SCENES)
def test_smoke_events_table(smoke_j2: Path, scene: str):
    """results/{scene}/events.parquet: every combination of the dataset has its events, each
    located to a stated tolerance, one end each; and the grid's labels agree with them: a grid
    point more than its onset's tolerance below the onset on the primary rows is no omega, and
    none lies above a located end of the open shapes with a shape (budmap.events)."""
    path = smoke_j2 / "results" / scene / "events.parquet"
    assert pq.read_schema(path).remove_metadata().equals(EVENT_SCHEMA)
    events = pq.read_table(path).to_pandas()
    data = read_dataset(smoke_j2 / "results" / scene / "dataset.parquet")
    assert set(events["combo_id"]) == set(data["combo_id"])
    assert (events.groupby("combo_id")["kind"].apply(lambda k: int((k == "end").sum())) == 1).all()
    assert set(events["kind"]) <= set(EVENT_KINDS) and (events["tolerance_c0_r"] >= 0).all()
    primary = data[data["primary"]]
    for combo, rows in primary.groupby("combo_id"):
        mine = events[events["combo_id"] == combo].set_index("kind")
        r = rows["radius_nm"].iloc[0]
        if "onset" in mine.index:
            below = rows["c0_per_nm"] * r < mine.loc["onset", "c0_r"] - mine.loc["onset", "tolerance_c0_r"]
            assert not (rows.loc[below, "outcome"] == "omega").any()
        end = mine.loc["end"]
        if end["how"] != "range":
            above = rows["c0_per_nm"] * r > end["c0_r"] + end["tolerance_c0_r"]
            assert not rows.loc[above, "outcome"].isin(["hill", "omega"]).any()


@pytest.mark.parametrize("scene", SCENES)
def test_solve_logs_progress_and_benchmarks(smoke_j2: Path, scene: str):
    for shard in range(N_SHARDS):
        log = (smoke_j2 / "results" / scene / "logs" / "solve" / f"{shard}.log").read_text()
        # tqdm's meter: combinations done / total, elapsed < ETA, rate
        assert re.search(r"\d+/\d+ \[\d\d:\d\d<\d\d:\d\d, +[\d.]+(s/combo|combo/s)\]", log), log
        bench = pd.read_csv(smoke_j2 / "results" / scene / "benchmarks" / "solve" / f"{shard}.tsv", sep="\t")
        assert bench["max_rss"].iloc[0] < 1000  # MB: a solve job stays under 1 GB


PARSE_HEAVY = ("scipy", "matplotlib", "sklearn", "torch", "xgboost")
"""Packages that building the DAG does not need: every `snakemake` call (each SLURM job's too)
parses the Snakefile, and loading them (scipy.stats, pyplot, sklearn) made a dry run 5.9 s
instead of 3.6 s here."""


def test_parsing_the_workflow_loads_no_heavy_package():
    command = [sys.executable, "-X", "importtime", *snakemake_command("-n", "-j1", "--until", "sample")[1:]]
    done = subprocess.run(command, cwd=ROOT, env=run_env(), capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    imported = {line.rsplit("|", 1)[1].strip() for line in done.stderr.splitlines() if line.startswith("import time:")}
    assert "budmap.config" in imported  # the Snakefile was parsed (it validates the config)
    assert sorted(m for m in imported if m.split(".")[0] in PARSE_HEAVY) == []


def test_lint():
    done = snakemake(ROOT, "--lint", timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr


def test_snakefmt_check():
    pinned = [line for line in (ROOT / "requirements.txt").read_text().splitlines() if line.startswith("snakefmt==")]
    assert pinned == [f"snakefmt=={metadata.version('snakefmt')}"]
    files = ["Snakefile", *sorted(str(p.relative_to(ROOT)) for p in (ROOT / "workflow" / "rules").glob("*.smk"))]
    done = subprocess.run(
        [str(Path(sys.executable).parent / "snakefmt"), "--check", *files],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stdout + done.stderr


def _solve_jobs(proc: subprocess.Popen) -> list[psutil.Process]:
    jobs = []
    for child in psutil.Process(proc.pid).children(recursive=True):
        try:
            if any("solve.py" in part for part in child.cmdline()):
                jobs.append(child)
        except psutil.NoSuchProcess:
            continue
    return jobs


def _kill_a_solve_job(proc: subprocess.Popen, shards: Path, deadline_s: float = 300) -> None:
    """Once one shard is written, SIGKILL the next solve job that starts (mid-run)."""
    end = time.monotonic() + deadline_s
    finishing: set[int] | None = None  # the job that wrote the first shard, maybe still exiting
    while time.monotonic() < end and proc.poll() is None:
        if finishing is None and _shard_tables(shards):
            finishing = {job.pid for job in _solve_jobs(proc)}
        if finishing is not None:
            for job in _solve_jobs(proc):
                if job.pid not in finishing:
                    job.send_signal(signal.SIGKILL)
                    return
        time.sleep(0.05)
    raise AssertionError("no solve job to kill: the run ended or timed out first")


def _shard_tables(shards: Path) -> list[Path]:
    """The solve jobs' row tables (each job also writes a .folds.parquet and an .events.parquet beside it)."""
    return [p for p in shards.glob("*.parquet") if not p.name.endswith((".folds.parquet", ".events.parquet"))]


def _solved_shards(output: str, scene: str) -> set[int]:
    return {int(s) for s in re.findall(rf"wildcards: scene={scene}, shard=(\d+)", output)}


def test_resume_after_killed_solve_job(smoke_j2: Path, tmp_path: Path):
    repo = copy_repo(tmp_path / "repo")
    target = "results/pressure/dataset.parquet"
    shards = repo / "results" / "pressure" / "shards"
    proc = subprocess.Popen(
        snakemake_command(target, "-j1", *SMOKE),
        cwd=repo,
        env=run_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        _kill_a_solve_job(proc, shards)
        out, _ = proc.communicate(timeout=300)
    finally:
        proc.kill()
    assert proc.returncode != 0, out
    done_before = {p.name: p.stat().st_mtime_ns for p in _shard_tables(shards)}
    assert 0 < len(done_before) < N_SHARDS, out  # atomic writes: the killed shard left no file
    missing = {s for s in range(N_SHARDS) if f"{s}.parquet" not in done_before}

    rerun = snakemake(repo, target, "-j1", *SMOKE)
    assert rerun.returncode == 0, rerun.stderr[-5000:]
    assert _solved_shards(rerun.stdout + rerun.stderr, "pressure") == missing
    assert {p.name: p.stat().st_mtime_ns for p in _shard_tables(shards) if p.name in done_before} == done_before
    pd.testing.assert_frame_equal(
        comparable(read_dataset(repo / target)), comparable(read_dataset(smoke_j2 / target))
    )


_KILLED = "test_a_killed_run_resumes_with_the_readmes_command"
DATASETS = tuple(f"results/{scene}/dataset.parquet" for scene in SCENES)
KILL_MOMENTS = ("solving", "writing")


def _kill_at(proc: subprocess.Popen, repo: Path, moment: str, deadline_s: float = 600) -> str:
    """SIGKILL the run's whole process group (Snakemake and its jobs, as a crash or a power cut does)
    at `moment`: 'solving', once a solve job has run half a second and no shard file exists yet;
    'writing', the moment a shard's table appears, before Snakemake records its job as done (its
    outputs then exist, marked incomplete). Returns what was there when it was killed."""
    end = time.monotonic() + deadline_s
    shards = [repo / "results" / scene / "shards" for scene in SCENES]
    started = None
    while time.monotonic() < end and proc.poll() is None:
        written = [p.name for d in shards if d.is_dir() for p in d.iterdir()]
        tables = [n for n in written if n.endswith(".parquet") and not n.endswith(".folds.parquet")]
        if moment == "writing" and tables:
            os.killpg(proc.pid, signal.SIGKILL)
            return f"shard files {sorted(written)}"
        if moment == "solving":
            if started is None and _solve_jobs(proc):
                started = time.monotonic()
            if started is not None and time.monotonic() - started > 0.5:
                if written:
                    raise AssertionError(f"a shard was written before the kill: {written}")
                os.killpg(proc.pid, signal.SIGKILL)
                return f"{len(_solve_jobs(proc))} solve job(s) running, no shard file"
        time.sleep(0.002)
    raise AssertionError(f"no moment '{moment}' to kill at: the run ended or timed out first")


def _killed_and_resumed(base: Path) -> dict:
    """For each kill moment, in its own copy of the repository: the README's command on the smoke
    config (its datasets as targets), SIGKILLed at that moment (_kill_at), then what the README
    says to do: `snakemake --unlock`, and the same command again. Also a dry run of that command
    without the workflow profile (`--workflow-profile none`): what the rerun did before
    profiles/default held rerun-incomplete."""
    out = {}
    for moment in KILL_MOMENTS:
        repo = copy_repo(base / moment)
        command = (*DATASETS, "-j2", *SMOKE)
        proc = subprocess.Popen([*BACKGROUND_NICE, *snakemake_command(*command)], cwd=repo, env=run_env(),
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        try:
            left = _kill_at(proc, repo, moment)
        finally:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        unlock = snakemake(repo, "--unlock", *SMOKE, background=True)
        without = snakemake(repo, *command, "-n", "--workflow-profile", "none", background=True)
        rerun = snakemake(repo, *command, background=True)
        out[moment] = {"repo": repo, "killed": proc.returncode, "left": left, "unlock": unlock, "without": without,
                       "rerun": rerun}
    return out


def _start_killed(tmp_path_factory) -> InBackground:
    return in_background_once("killed", lambda: partial(_killed_and_resumed, tmp_path_factory.mktemp("killed")))


@pytest.mark.reads_background_run
def test_a_killed_run_resumes_with_the_readmes_command(smoke_j2: Path, tmp_path_factory):
    """A run SIGKILLed while it solves, and again the moment a shard's table is written (before
    Snakemake records the job done): after `snakemake --unlock` the README's own command completes,
    and the datasets equal the uninterrupted smoke run's. Killed mid-write, the shard's files exist
    marked incomplete: without the workflow profile the same command stops at once with
    IncompleteFilesException (as it did before profiles/default held rerun-incomplete); with it,
    they are solved again."""
    assert "`snakemake --unlock`, then the same command reruns" in (ROOT / "README.md").read_text()
    runs = _start_killed(tmp_path_factory).result()
    for moment, run in runs.items():
        assert run["killed"] == -signal.SIGKILL, (moment, run["left"])
        assert run["unlock"].returncode == 0, run["unlock"].stderr[-3000:]
        assert run["rerun"].returncode == 0, (moment, run["left"], run["rerun"].stderr[-5000:])
        for target in DATASETS:
            pd.testing.assert_frame_equal(comparable(read_dataset(run["repo"] / target)),
                                          comparable(read_dataset(smoke_j2 / target)))
    writing = runs["writing"]["without"]
    assert writing.returncode != 0 and "IncompleteFilesException" in writing.stdout + writing.stderr
    assert "Incomplete files:" in writing.stdout + writing.stderr and "shards/" in writing.stdout + writing.stderr


def test_a_merge_of_shards_from_two_floating_point_paths_says_so(smoke_j2: Path, tmp_path: Path):
    """The smoke run's rigidity shards merged again, one of them marked as solved with numpy held
    to its baseline SIMD (as on another node): the dataset's provenance lists both paths with their
    shards, and the merge's log warns."""
    repo = copy_repo(tmp_path / "repo")
    scene = Path("results/rigidity")
    (repo / scene).mkdir(parents=True)
    shutil.copy2(smoke_j2 / scene / "samples.parquet", repo / scene)
    shutil.copytree(smoke_j2 / scene / "shards", repo / scene / "shards")
    shard = repo / scene / "shards" / "1.parquet"
    info = read_provenance(shard)
    other = {**info["arithmetic"], "numpy_simd": []}
    write_parquet_atomic(with_provenance(pq.read_table(shard), {"arithmetic": other}), shard)
    done = snakemake(repo, str(scene / "dataset.parquet"), "-j1", "--allowed-rules", "merge", *SMOKE)
    assert done.returncode == 0, done.stderr[-5000:]
    assert read_provenance(repo / scene / "dataset.parquet")["arithmetic"] == [
        {"arithmetic": info["arithmetic"], "shards": [0]}, {"arithmetic": other, "shards": [1]},
    ]
    assert "solved on 2 floating-point paths" in (repo / scene / "logs" / "merge.log").read_text()


def test_the_numpy_backend_runs_the_smoke_config(smoke_j2: Path, tmp_path: Path):
    """solver.backend: numpy, the reference path, still runs the workflow: the smoke config's
    rigidity dataset solved with it (no compile_solver job in its DAG) equals the smoke run's,
    solved compiled, row for row (shapes included: the kernel's iterates are numpy's), and its
    shards and provenance say which backend solved them."""
    repo = copy_repo(tmp_path / "repo")
    (repo / "numpy.yaml").write_text("solver:\n  backend: numpy\n")
    target = "results/rigidity/dataset.parquet"
    done = snakemake(repo, target, "-j1", "--configfile", "config/smoke.yaml", "numpy.yaml")
    assert done.returncode == 0, done.stderr[-5000:]
    assert "compile_solver" not in done.stdout + done.stderr
    pd.testing.assert_frame_equal(
        comparable(read_dataset(repo / target)), comparable(read_dataset(smoke_j2 / target))
    )
    assert read_provenance(repo / target)["solver"]["settings"]["backend"] == "numpy"
    assert read_provenance(smoke_j2 / target)["solver"]["settings"]["backend"] == "compiled"
    assert read_provenance(repo / "results/rigidity/shards/0.parquet")["arithmetic"]["solver_backend"] == "numpy"


def test_j1_equals_j2(smoke_j2: Path, tmp_path: Path):
    repo = copy_repo(tmp_path / "repo")
    target = "results/rigidity/dataset.parquet"
    done = snakemake(repo, target, "-j1", *SMOKE)
    assert done.returncode == 0, done.stderr[-5000:]
    pd.testing.assert_frame_equal(
        comparable(read_dataset(repo / target)), comparable(read_dataset(smoke_j2 / target))
    )


def _readme_scene_example() -> tuple[dict, list[str]]:
    """The README's new-scene example as written: the YAML block after the first mention of
    my_scene.yaml, and the snakemake command that runs it."""
    text = (ROOT / "README.md").read_text()
    after = text[text.index("my_scene.yaml"):]
    block = re.search(r"```yaml\n(.*?)```", after, re.S).group(1)
    command = re.search(r"snakemake (-j2 --configfile my_scene\.yaml[^\n`]*)", text).group(1)
    return yaml.safe_load(block), command.split()


_README_SCENE = "test_readme_new_scene_runs_alone"


def _run_readme_scene(base: Path):
    """The README test's two runs, in a copy of the repository: a dry run of the README's file as
    written, then the same file on a tiny sample. Returns (config, repo, dry run, run)."""
    config, args = _readme_scene_example()
    repo = copy_repo(base / "repo")
    (repo / "my_scene.yaml").write_text(yaml.safe_dump(config, sort_keys=False))
    planned = snakemake(repo, *args, "-n", timeout=600, background=True)
    if planned.returncode != 0:
        return config, repo, planned, None
    tiny = copy.deepcopy(config)
    scene = tiny["scenes"]["gaussian"]
    scene["sampling"]["n_combos"], scene["c0_per_nm"]["steps"] = 5, 8
    tiny["figures"] = {"truth_slice": {"tension_steps": 3}, "map_points": 20}
    (repo / "my_scene.yaml").write_text(yaml.safe_dump(tiny, sort_keys=False))
    return config, repo, planned, snakemake(repo, *args, timeout=1500, background=True)


def test_a_failing_job_writes_its_error_in_its_log(tmp_path: Path):
    """budmap.joblog.run_logged, as every job script calls it (in a process of its own, as a job
    runs: it sets up the process's logging): the log holds the script's messages, its warnings
    and the error with its traceback, and the error is raised on, so Snakemake sees the job fail."""
    log = tmp_path / "job.log"
    job = f"""
import logging, warnings
from types import SimpleNamespace
from budmap.joblog import run_logged

def main(smk):
    logging.info("read %d rows", 12)
    warnings.warn("rows outside the training ranges")
    raise ValueError("bad value 42")

run_logged(main, SimpleNamespace(log=[{str(log)!r}]))
"""
    done = subprocess.run([sys.executable, "-c", job], env=run_env() | {"PYTHONPATH": str(ROOT / "workflow" / "scripts")},
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 1 and "ValueError: bad value 42" in done.stderr
    text = log.read_text()
    assert "read 12 rows" in text and "rows outside the training ranges" in text
    assert "job failed: ValueError: bad value 42" in text and "Traceback" in text
    scripts = sorted((ROOT / "workflow" / "scripts").glob("*.py"))
    assert scripts and [p.name for p in scripts if "run_logged(main, snakemake)" not in p.read_text()] == []


def test_a_scene_past_the_laplace_bound_fails_in_training_with_the_reason_in_its_log(tmp_path: Path):
    """Every grid point of this scene lies far past the Laplace bound (pressure 0.01 pN/nm^2
    against 2 tension / radius <= 3e-5): each solves to no_equilibrium, the Laplace rule decides
    every one, and no classifier is left to train. The job fails, Snakemake points at its log, and that log
    names the reason; the solved dataset is kept."""
    repo = copy_repo(tmp_path / "repo")
    scene = {
        "vary": {"tension_pN_per_nm": {"min": 0.003, "max": 0.006, "steps": 2},
                 "radius_nm": {"min": 400.0, "max": 500.0, "steps": 2}},
        "fixed": {"pressure_pN_per_nm2": 0.01},
        "c0_per_nm": {"min": 0.0, "max": 0.07, "steps": 4},
        "sampling": {"n_combos": 4, "seed": 1},
    }
    (repo / "far.yaml").write_text(yaml.safe_dump({"scenes": {"far": scene}}))
    done = snakemake(repo, "-j1", "--configfile", "far.yaml", "--replace-workflow-config",
                     "results/far/models/xgb.ubj", timeout=300)
    assert done.returncode != 0
    assert "results/far/logs/train_xgb.log" in done.stdout + done.stderr
    log = (repo / "results" / "far" / "logs" / "train_xgb.log").read_text()
    assert "job failed: ValueError: every grid point of the train split lies past the Laplace bound" in log
    assert "(pressure above 2 tension / radius" in log and "nothing to classify" in log
    frame = read_dataset(repo / "results" / "far" / "dataset.parquet")
    assert len(frame) == 16 and set(frame["outcome"]) == {"no_equilibrium"}


def _start_readme_scene(tmp_path_factory) -> InBackground:
    return in_background_once("readme", lambda: partial(_run_readme_scene, tmp_path_factory.mktemp("readme")))


_DRAFT = "test_the_draft_tier_runs_to_the_default_targets"


def _dry_run_targets(done: subprocess.CompletedProcess) -> tuple[set[str], dict[str, str]]:
    """A dry run's final targets (rule all's inputs) and its job counts per rule."""
    line = re.search(r"^rule all:\n\s+input: (.*)$", done.stdout, flags=re.M).group(1)
    return set(line.split(", ")), dict(re.findall(r"^(\w+)\s+(\d+)$", done.stdout, flags=re.M))


def _run_draft(base: Path):
    """The draft tier's runs, in a copy of the repository: dry runs of the default config and of
    config/draft.yaml, then the draft on a smoke-sized sample (the smoke combinations, 10 c0 steps).
    Returns (repo, default dry run, draft dry run, run)."""
    repo = copy_repo(base / "repo")
    default = snakemake(repo, "-n", "-j1", timeout=300, background=True)
    draft = snakemake(repo, "-n", "-j1", "--configfile", "config/draft.yaml", timeout=300, background=True)
    tiny = {
        "scenes": {s: {"c0_per_nm": {"steps": N_STEPS}, "sampling": {"combos_file": f"config/smoke_combos_{s}.csv"}}
                   for s in SCENES},
        "sharding": {"combos_per_shard": 2},
        "figures": {"truth_slice": {"tension_steps": 3}, "map_points": 20},
    }
    (repo / "tiny.yaml").write_text(yaml.safe_dump(tiny))
    run = snakemake(repo, "-j2", "--configfile", "config/draft.yaml", "tiny.yaml", timeout=900, background=True)
    return repo, default, draft, run


def _start_draft(tmp_path_factory) -> InBackground:
    return in_background_once("draft", lambda: partial(_run_draft, tmp_path_factory.mktemp("draft")))


def start_long_runs(tmp_path_factory, items) -> list:
    """tests/conftest.py's hook: the README scene's and the draft tier's runs start with the
    session when their tests are selected (nothing to stop: each run has its timeout)."""
    if any(item.originalname == _README_SCENE for item in items):
        _start_readme_scene(tmp_path_factory)
    if any(item.originalname == _DRAFT for item in items):
        _start_draft(tmp_path_factory)
    if any(item.originalname == _KILLED for item in items):
        _start_killed(tmp_path_factory)
    return []


@pytest.mark.reads_background_run
def test_the_draft_tier_runs_to_the_default_targets(tmp_path_factory):
    """config/draft.yaml plans exactly the default run's final targets with fewer solve jobs and
    its own training preset, and on a smoke-sized sample it runs the whole DAG: every target is
    written and its networks trained with the draft preset."""
    repo, default, draft, run = _start_draft(tmp_path_factory).result()
    assert default.returncode == 0 and draft.returncode == 0, default.stderr[-3000:] + draft.stderr[-3000:]
    (default_targets, default_counts), (draft_targets, draft_counts) = map(_dry_run_targets, (default, draft))
    assert draft_targets == default_targets and len(draft_targets) > 40
    assert int(draft_counts["solve"]) < int(default_counts["solve"]) / 4
    assert run.returncode == 0, run.stderr[-5000:]
    missing = [t for t in draft_targets if not (repo / t).is_file() or (repo / t).stat().st_size == 0]
    assert missing == []
    for scene in SCENES:
        metrics = json.loads((repo / "results" / scene / "metrics" / "nn_classifier.json").read_text())
        assert metrics["preset"] == "draft" and metrics["fit"]["epochs"] == 600
        assert read_dataset(repo / "results" / scene / "dataset.parquet")["combo_id"].nunique() == N_COMBOS


@pytest.mark.reads_background_run
def test_readme_new_scene_runs_alone(tmp_path_factory):
    """The README's Gaussian-modulus scene, run with the README's command: a dry run plans that
    scene's jobs only (the file replaces the paper's scenes, every other key comes from
    config/config.yaml), and the same file on a tiny sample (5 combinations, 8 c0 steps, a
    3-tension truth slice) runs the whole DAG to the figures."""
    config, repo, planned, done = _start_readme_scene(tmp_path_factory).result()
    assert list(config["scenes"]) == ["gaussian"]
    assert planned.returncode == 0, planned.stdout + planned.stderr
    assert "scene=gaussian" in planned.stdout and "scene=pressure" not in planned.stdout + planned.stderr
    assert done.returncode == 0, done.stderr[-5000:]
    # the scene's folder only (results/figures and results/logs hold the scene-independent speed/accuracy figure)
    assert sorted(p.name for p in (repo / "results").iterdir() if p.is_dir()) == ["figures", "gaussian", "logs"]
    frame = read_dataset(repo / "results" / "gaussian" / "dataset.parquet")
    assert frame["combo_id"].nunique() == 5 and frame["step"].nunique() == 8
    assert (repo / "results" / "gaussian" / "figures" / "truth_slice.png").stat().st_size > 0


@pytest.mark.workflow
def test_the_paper_regressor_is_a_comparison_on_request(tmp_path: Path):
    """The default targets train regressor_scaled only; training.compare_with_paper: true adds
    regressor_paper and its error figure per scene (dry runs of the default config)."""
    repo = copy_repo(tmp_path / "repo")
    plain = snakemake(repo, "-n", "-j1", timeout=300)
    assert plain.returncode == 0, plain.stderr[-3000:]
    counts = dict(re.findall(r"^(\w+)\s+(\d+)$", plain.stdout, flags=re.M))
    assert counts["train_regressor"] == "2" and counts["plot_scene"] == "2"
    assert "results/pressure/figures/regression_errors_paper.png" not in plain.stdout
    assert "regressor_paper" not in plain.stdout and "regressor_scaled" in plain.stdout
    config = yaml.safe_load((repo / "config" / "config.yaml").read_text())
    config["training"]["compare_with_paper"] = True
    (repo / "config" / "paper.yaml").write_text(yaml.safe_dump(config))
    compared = snakemake(repo, "-n", "-j1", "--configfile", "config/paper.yaml", timeout=300)
    assert compared.returncode == 0, compared.stderr[-3000:]
    counts = dict(re.findall(r"^(\w+)\s+(\d+)$", compared.stdout, flags=re.M))
    assert counts["train_regressor"] == "4" and counts["plot_scene"] == "2"
    assert "results/pressure/figures/regression_errors_paper.png" in compared.stdout
