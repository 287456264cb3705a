"""Fits across machines: workers on one study in a real PostgreSQL server, with Optuna's
heartbeat. One worker is SIGKILLed mid-trial and the survivor finishes the study, retrying the
killed trial from its checkpoint; then three workers started at once share a study.

The server is the system's PostgreSQL (initdb, pg_ctl; .ci/run installs them where they are
missing), on a temporary directory and a free loopback port, run as the ``postgres`` user when
the tests run as root (PostgreSQL refuses root), and stopped by the fixture."""

import glob
import os
import shutil
import signal
import socket
import subprocess
import tempfile
import time
from pathlib import Path

import optuna
import pytest

from cogmodel import rundir

from test_fit import LR_ONLY, ROOT, _fit_cmd, check_killed_and_retried

# Heartbeats every second, a trial retried 10 s after its last: short for a test, yet far beyond
# the heartbeat thread's stalls on a busy 2-core machine.
HEARTBEAT = ["fit.heartbeat_s=1", "fit.grace_s=10"]


def _as_postgres() -> list[str]:
    """The prefix that runs a PostgreSQL program as an unprivileged user: none unless root."""
    if os.geteuid() != 0:
        return []
    try:
        import pwd

        pwd.getpwnam("postgres")
    except KeyError:
        pytest.skip("running as root, and no 'postgres' user to run PostgreSQL as (it refuses root)")
    return ["runuser", "-u", "postgres", "--"]


def _program(name: str) -> str | None:
    """A PostgreSQL program: on PATH, or where Debian's package puts it (off PATH)."""
    return shutil.which(name) or next(iter(sorted(glob.glob(f"/usr/lib/postgresql/*/bin/{name}"))[-1:]), None)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def postgres_url():
    """The URL of a fresh PostgreSQL server on a loopback port, stopped after the tests."""
    initdb, pg_ctl = _program("initdb"), _program("pg_ctl")
    missing = [name for name, path in (("initdb", initdb), ("pg_ctl", pg_ctl)) if path is None]
    if missing:
        pytest.skip(
            f"PostgreSQL's {missing} not on PATH: install the system's PostgreSQL "
            f"(apt-get install postgresql; .ci/run does)"
        )
    user = _as_postgres()
    # Not under pytest's tmp_path: its parents are root's alone, and the server runs as postgres.
    home = Path(tempfile.mkdtemp(prefix="cogmodel-pg-"))
    if user:
        shutil.chown(home, "postgres")
    data, port = home / "data", _free_port()
    try:
        subprocess.run(
            [*user, initdb, "-D", str(data), "-A", "trust", "-U", "fit", "--no-sync"],
            check=True,
            capture_output=True,
            timeout=120,
        )
        subprocess.run(
            [
                *user,
                pg_ctl,
                "-D",
                str(data),
                "-l",
                str(home / "server.log"),
                "-w",
                "-t",
                "60",
                "-o",
                f"-h 127.0.0.1 -p {port} -k {home} -F",
                "start",
            ],
            check=True,
            capture_output=True,
            timeout=120,
        )
        yield f"postgresql+psycopg://fit@127.0.0.1:{port}/postgres"
    finally:
        if (data / "postmaster.pid").exists():
            subprocess.run(
                [*user, pg_ctl, "-D", str(data), "-m", "immediate", "-w", "stop"], capture_output=True, timeout=120
            )
        shutil.rmtree(home, ignore_errors=True)


def _trials(url, study):
    return optuna.load_study(study_name=study, storage=url).get_trials()


@pytest.mark.slow  # two workers and a PostgreSQL server: about 35 s
def test_a_worker_sigkilled_on_postgresql_is_retried_by_the_survivor(tmp_path, postgres_url):
    """Two workers; one is SIGKILLed in its first trial. Its heartbeat stops, the survivor fails
    the trial after fit.grace_s, retries it from its checkpoint and finishes exactly n_trials."""
    fit_dir = tmp_path / "killed"
    storage = [*LR_ONLY, f"fit.storage='{postgres_url}'", "fit.study=killed", *HEARTBEAT]
    started = time.perf_counter()
    # SIGKILLed in its first trial, after that trial's first checkpoint (update 1 of 4).
    killed = subprocess.Popen(
        _fit_cmd(fit_dir, 3, "recipe", *storage, kill_at=(rundir.CHECKPOINT, 2)),
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    survivor = subprocess.run(
        _fit_cmd(fit_dir, 3, "recipe", *storage), cwd=ROOT, capture_output=True, text=True, timeout=600
    )
    wall_s = time.perf_counter() - started
    assert killed.wait(timeout=60) == -signal.SIGKILL, killed.stderr.read()
    assert survivor.returncode == 0, survivor.stderr
    trials = _trials(postgres_url, "killed")
    [(dead, retry)] = check_killed_and_retried(trials, fit_dir, 3)
    assert dead.user_attrs["worker"] != retry.user_attrs["worker"]  # the survivor took it up
    assert sorted(retry.intermediate_values) == [2048, 4096]
    print(
        f"postgresql, one of two workers killed: {len(trials)} trials, "
        f"{sum(t.state.name == 'COMPLETE' for t in trials)} complete, trial {dead.number} retried as "
        f"{retry.number}, {wall_s:.0f} s"
    )


@pytest.mark.slow  # three workers on a 2-core machine: about 60-75 s
def test_three_workers_started_at_once_on_postgresql_share_a_study(tmp_path, postgres_url):
    """Three workers started together finish exactly n_trials between them, each trial once."""
    fit_dir = tmp_path / "three"
    storage = [*LR_ONLY, f"fit.storage='{postgres_url}'", "fit.study=three", *HEARTBEAT]
    started = time.perf_counter()
    workers = [
        subprocess.Popen(
            _fit_cmd(fit_dir, 4, "recipe", *storage),
            cwd=ROOT,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        for _ in range(3)
    ]
    for w in workers:
        _, err = w.communicate(timeout=600)
        assert w.returncode == 0, err
    trials = _trials(postgres_url, "three")
    assert check_killed_and_retried(trials, fit_dir, 4) == []  # no worker died, so none retried
    assert all(t.user_attrs.get("surplus") for t in trials if t.state.name == "FAIL")
    complete = [t for t in trials if t.state.name == "COMPLETE"]
    assert len({t.number for t in complete}) == 4 and len({str(t.params) for t in complete}) == 4
    print(
        f"postgresql, three workers at once: {len(trials)} trials, {len(complete)} complete, "
        f"{len({t.user_attrs['worker'] for t in complete})} workers, {time.perf_counter() - started:.0f} s"
    )
