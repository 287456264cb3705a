"""Sweeps on a real Slurm cluster (tests/slurm.py: one node on loopback, with accounting): a
sweep of smoke trainings through hydra/launcher=submitit_slurm, one job cancelled mid-run with
scancel, then the sweep finished in place with one command (train.resume=true). Every job ends
as the same sweep run here with the basic launcher ends."""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
import slurm
import torch

from cogmodel import rundir

ROOT = Path(__file__).resolve().parents[1]
SEEDS = "0,1,2"
CANCELLED = 1  # the array index (and seed) of the job cancelled mid-run
SWEEP = ["experiment=smoke", f"seed={SEEDS}"]
WALL = ("wall_s", "sps")  # the only figures that differ between two runs of one config


@pytest.fixture(scope="module")
def cluster():
    why = slurm.missing()
    if why is not None:
        pytest.skip(f"no Slurm cluster to bring up: {why}")
    up = slurm.Cluster()
    try:
        up.start()
    except BaseException:
        up.stop()
        raise
    yield up
    up.stop()


def _train(*args: str, env: dict | None = None, wait: bool = True, log: Path | None = None):
    argv = [sys.executable, "-m", "cogmodel.train", "-m", *args]
    if wait:
        return subprocess.run(argv, cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    with open(log, "wb") as out:
        return subprocess.Popen(argv, cwd=ROOT, env=env, stdout=out, stderr=subprocess.STDOUT)


def _slurm_args(up: slurm.Cluster, sweep_dir: Path) -> list[str]:
    return [
        "hydra/launcher=submitit_slurm",
        f"hydra.sweep.dir={sweep_dir}",
        f"hydra.launcher.partition={up.partition}",
        f"hydra.launcher.timeout_min={slurm.MAX_TIME_MIN // 2}",  # under the partition's MaxTime, or jobs wait forever
        "hydra.launcher.cpus_per_task=1",
        "hydra.launcher.mem_gb=2",
        f"hydra.launcher.submitit_folder={up.root / 'submitit' / '%j'}",
    ]


def _digests(run: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(run.iterdir()) if p.is_file()}


def _until(what: str, ready, timeout_s: float, up: slurm.Cluster) -> None:
    deadline = time.monotonic() + timeout_s
    while not ready():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}; {up.run('squeue', check=False).stdout}")
        time.sleep(0.2)


def _queued(up: slurm.Cluster) -> list[str]:
    return up.run("squeue", "-h", "-o", "%i %T").stdout.split("\n")[:-1]


def _same_results(run: Path, local: Path) -> list[str]:
    """Assert that ``run`` holds what ``local`` holds; returns the files equal byte for byte."""
    for name in (rundir.METRICS, rundir.EVAL):
        a, b = (pd.read_parquet(d / name) for d in (run, local))
        pd.testing.assert_frame_equal(
            a.drop(columns=[*WALL], errors="ignore"), b.drop(columns=[*WALL], errors="ignore")
        )
    a, b = (
        {k: v for k, v in json.loads((d / rundir.SUMMARY).read_text()).items() if k not in WALL} for d in (run, local)
    )
    assert a == b, run.name
    a, b = (torch.load(d / rundir.MODEL, weights_only=False) for d in (run, local))
    for model in (a, b):  # a resumed run keeps train.resume=true in its config; nothing else differs
        model["config"]["train"].pop("resume")
    assert a["config"] == b["config"] and a["agent"].keys() == b["agent"].keys()
    assert all(torch.equal(a["agent"][k], b["agent"][k]) for k in a["agent"]), run.name
    return [
        n
        for n in (rundir.CONFIG, rundir.REFERENCES, rundir.EVAL, rundir.MODEL)
        if _digests(run)[n] == _digests(local)[n]
    ]


@pytest.mark.slow  # about 5 minutes on 2 busy cores: the cluster, two Slurm sweeps and a local one
@pytest.mark.timeout(900)
def test_a_slurm_sweep_with_a_cancelled_job_is_finished_in_place(cluster, tmp_path, capsys):
    up, sweep_dir, local_dir = cluster, tmp_path / "slurm", tmp_path / "local"
    names = [rundir.job_dir(["experiment=smoke", f"seed={s}"]) for s in SEEDS.split(",")]
    timings = {"bring-up": up.bring_up_s}

    # The sweep, its job CANCELLED cancelled once it has written a checkpoint: the submitter then
    # fails (accounting tells it the job was cancelled) while the other jobs run on.
    started = time.monotonic()
    submitter = _train(*SWEEP, *_slurm_args(up, sweep_dir), env=up.env, wait=False, log=tmp_path / "sweep.log")
    killed = sweep_dir / names[CANCELLED]
    try:
        _until("the job's first checkpoint", lambda: (killed / rundir.CHECKPOINT).exists(), 400, up)
        array = next(line.split()[0] for line in _queued(up) if line.split()[0].endswith(f"_{CANCELLED}"))
        up.run("scancel", array)
        timings["cancel, after the sweep's start"] = time.monotonic() - started
        assert submitter.wait(timeout=400) != 0
        _until("the other jobs", lambda: not _queued(up), 400, up)
    finally:
        if submitter.poll() is None:
            submitter.kill()
    timings["sweep (until its last job left the queue)"] = time.monotonic() - started
    log = (tmp_path / "sweep.log").read_text()
    assert "UncompletedJobError" in log and "CANCELLED" in log, log[-3000:]
    assert not (killed / rundir.SUMMARY).exists() and (killed / rundir.CHECKPOINT).exists()
    done = [sweep_dir / n for i, n in enumerate(names) if i != CANCELLED]
    assert all((d / rundir.SUMMARY).exists() for d in done), log[-3000:]
    before = {d.name: _digests(d) for d in done}
    jobs = up.run("sacct", "-n", "-X", "-P", "-o", "JobName,State").stdout.splitlines()
    assert {line.split("|")[0] for line in jobs} == {"train"}, jobs  # hydra.job.name, not __main__

    # Finished in place: the same sweep with train.resume=true. The finished jobs return their
    # summaries and write nothing; the cancelled one goes on from its checkpoint.
    started = time.monotonic()
    finish = _train(*SWEEP, "train.resume=true", *_slurm_args(up, sweep_dir), env=up.env)
    timings["finish in place"] = time.monotonic() - started
    assert finish.returncode == 0, finish.stdout[-2000:] + finish.stderr[-3000:]
    for d in done:
        after = _digests(d)
        assert {n: after[n] for n in before[d.name] if n in rundir.RESULTS + (rundir.CONFIG,)} == {
            n: before[d.name][n] for n in before[d.name] if n in rundir.RESULTS + (rundir.CONFIG,)
        }, d.name

    started = time.monotonic()
    local = _train(*SWEEP, f"hydra.sweep.dir={local_dir}")
    timings["the same sweep here, basic launcher"] = time.monotonic() - started
    assert local.returncode == 0, local.stderr[-3000:]
    assert sorted(p.name for p in rundir.find_runs([sweep_dir])) == sorted(names)
    identical = {name: _same_results(sweep_dir / name, local_dir / name) for name in names}
    with capsys.disabled():
        print("\nSlurm sweep, wall time (s):", json.dumps({k: round(v, 1) for k, v in timings.items()}))
        print("byte-identical to the local run:", json.dumps(identical))
