"""A fit's Optuna storage and its workers' liveness.

The study lives in a journal file in the fit directory (workers on one machine) or an RDB
(workers on any machine, with Optuna's heartbeat); the first worker creates it by name and the
others join it. A trial whose worker died (no heartbeat for an RDB; for a journal file, an owner
process that is gone) is failed and retried, in its series' first run directory, by the next
worker that looks.
"""

from __future__ import annotations

import copy
import os
import socket
import time
import warnings
from collections import Counter
from contextlib import contextmanager
from datetime import datetime
from pathlib import Path

import optuna
import sqlalchemy.exc

from cogmodel.fit.spec import OBJECTIVES, FitSpec
from cogmodel.schema import ConfigError

FINISHED = (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED)
# Times a trial whose worker died is run again; a trial that kills its worker every time (say, out of
# memory) is then left FAIL and the study goes on with new points.
MAX_RETRIES = 3
JOURNAL = "journal.log"  # the study's journal file in the fit directory (fit.storage null)
SCHEMA_TRIES = 5  # opening an RDB storage, at most, while other workers create its tables


def make_pruner(spec: FitSpec) -> optuna.pruners.BasePruner:
    p = spec.pruner
    if p["name"] == "median":
        return optuna.pruners.MedianPruner(
            n_startup_trials=int(p["startup_trials"]), n_warmup_steps=int(p["warmup_steps"])
        )
    if p["name"] == "threshold":
        return optuna.pruners.ThresholdPruner(**{k: float(p[k]) for k in ("lower", "upper") if p.get(k) is not None})
    return optuna.pruners.NopPruner()


@contextmanager
def _experimental():
    """Optuna's heartbeat, its stale-trial check and retry callback are experimental in Optuna
    5.1: their warnings are silenced where this module relies on them."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        yield


def _retry() -> optuna.storages.RetryHeartbeatStaleTrialCallback:
    """Optuna's retry of a trial whose worker died: a WAITING copy of it (same parameters, its
    reports so far) that the next worker to ask for a trial takes up."""
    with _experimental():
        return optuna.storages.RetryHeartbeatStaleTrialCallback(max_retry=MAX_RETRIES, inherit_intermediate_values=True)


def make_storage(spec: FitSpec, fit_dir: Path) -> optuna.storages.BaseStorage:
    """The fit's storage: a journal file ``<fit_dir>/journal.log`` (workers on this machine), or
    the RDB at ``fit.storage`` (workers on any machine) with Optuna's heartbeat: each running
    trial records one every ``heartbeat_s`` seconds, and a trial with none for ``grace_s``
    seconds (by the database's clock) is failed and retried by the next worker that looks."""
    if spec.storage is None:
        fit_dir.mkdir(parents=True, exist_ok=True)
        return optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(str(fit_dir / JOURNAL)))
    try:
        for attempt in range(SCHEMA_TRIES):
            try:
                with _experimental():  # heartbeat_interval among them
                    return optuna.storages.RDBStorage(
                        spec.storage,
                        heartbeat_interval=spec.heartbeat_s,
                        grace_period=spec.grace_s,
                        heartbeat_stale_trial_callback=_retry(),
                    )
            except (sqlalchemy.exc.ProgrammingError, sqlalchemy.exc.IntegrityError):
                # Workers started together on an empty database all create Optuna's tables; the
                # losers fail ("relation already exists") and find the tables made on a second try.
                if attempt == SCHEMA_TRIES - 1:
                    raise
                time.sleep(1.0 + attempt)
    except (sqlalchemy.exc.ArgumentError, sqlalchemy.exc.OperationalError, ModuleNotFoundError) as error:
        raise ConfigError(
            f"config key 'fit.storage' = {spec.storage!r} cannot be opened: {error}; allowed null (a "
            f"journal file) or the URL of a reachable database, e.g. "
            f"postgresql+psycopg://user:password@host/db"
        ) from None


def open_study(spec: FitSpec, fit_dir: Path) -> tuple[optuna.Study, optuna.storages.BaseStorage]:
    """The study by name in its storage (:func:`make_storage`), created by the first worker,
    joined by the others.

    The worker that creates the study seeds its sampler with ``sampler_seed``, so a fit run by
    one process is reproducible; a joining worker adds its process id, so workers do not
    propose the same points. A study found in storage must have the fit's direction: a
    discrepancy study cannot go on as a return study, nor the other way round."""
    storage = make_storage(spec, fit_dir)

    def study(seed: int, load: bool) -> optuna.Study:
        return optuna.create_study(
            study_name=spec.study,
            storage=storage,
            direction=spec.direction,
            load_if_exists=load,
            sampler=optuna.samplers.TPESampler(seed=seed),
            pruner=make_pruner(spec),
        )

    try:
        return study(spec.sampler_seed, load=False), storage
    except optuna.exceptions.DuplicatedStudyError:
        pass
    found = study(spec.sampler_seed + os.getpid(), load=True)
    # Optuna loads a study by name whatever direction it is asked for, so the check is here.
    _same_direction(spec, found.direction.name.lower(), spec.storage or fit_dir / JOURNAL)
    return found, storage


def _same_direction(spec: FitSpec, stored: str, where) -> None:
    """Refuse a fit whose direction is not that of its study, found in storage ``where``."""
    if stored != spec.direction:
        was = next(o for o, d in OBJECTIVES.items() if d == stored)
        raise ConfigError(
            f"config key 'fit.objective' = {spec.objective!r} is invalid for study '{spec.study}' in "
            f"{where}: that study was made to {stored} (objective {was!r}); allowed {was!r}, "
            f"or another fit.study"
        )


def check_study(spec: FitSpec, fit_dir: Path) -> None:
    """:func:`open_study`'s check of a study found in the fit's journal file, reading it only
    (the fit app's check runs it before Hydra writes anything). A study in an RDB
    (``fit.storage``) is checked where it opens: opening an RDB storage may create its tables."""
    journal = fit_dir / JOURNAL
    if spec.storage is not None or not journal.is_file():
        return
    try:
        storage = optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(str(journal)))
        study_id = storage.get_study_id_from_name(spec.study)
    except KeyError:
        return  # no such study yet: the first worker makes it
    except Exception as error:
        raise ConfigError(
            f"config key 'fit.study' = {spec.study!r} cannot go on: {journal} cannot be read as an "
            f"Optuna journal ({type(error).__name__}: {' '.join(str(error).split())[:200]}); allowed "
            f"another fit.study, or a fit directory holding a readable journal"
        ) from None
    _same_direction(spec, storage.get_study_directions(study_id)[0].name.lower(), journal)


def run_number(trial: optuna.trial.FrozenTrial) -> int:
    """The number of the trial whose run directory ``trial`` trains in: its own, or for a retry
    (of a retry, ...) the first trial of its series, so every retry goes on from the latest
    checkpoint of the series."""
    with _experimental():
        first = optuna.storages.RetryHeartbeatStaleTrialCallback.retried_trial_number(trial)
    return trial.number if first is None else first


def worker_id() -> str:
    """This worker's name in the journal: its host and process id (``host:pid``)."""
    return f"{socket.gethostname()}:{os.getpid()}"


def _alive(pid: int) -> bool:
    """Whether process ``pid`` of this machine runs; a zombie (killed, its parent not yet told)
    does not."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    try:
        # /proc/<pid>/stat: "pid (command) state ...", the command may hold spaces and brackets
        return Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()[0] != "Z"
    except (FileNotFoundError, IndexError):  # gone since, or a system without /proc (then kill's answer stands)
        return not Path("/proc/self").exists()


def _reap(study: optuna.Study, storage: optuna.storages.BaseStorage, grace_s: int) -> None:
    """A journal file's recovery of trials left RUNNING by a dead worker (the journal keeps no
    heartbeat in Optuna 5.1): a trial whose ``worker`` (``host:pid``, on this host) is no longer
    a process, or that has had no ``worker`` for ``grace_s`` seconds since it started (its
    worker died between taking it and naming itself), is failed and retried as the RDB's
    heartbeat would (:func:`_retry`). Of workers reaping together, only the one whose FAIL
    lands first retries it."""
    host = socket.gethostname()
    study_id = storage.get_study_id_from_name(study.study_name)
    now = datetime.now()  # the journal's times are this machine's local times
    for t in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,)):
        h, _, pid = t.user_attrs.get("worker", "").rpartition(":")
        if "worker" in t.user_attrs:
            if h != host or not pid.isdigit() or _alive(int(pid)):
                continue
        elif t.datetime_start is None or (now - t.datetime_start).total_seconds() < grace_s:
            continue
        try:
            storage.set_trial_state_values(
                storage.get_trial_id_from_study_id_trial_number(study_id, t.number), optuna.trial.TrialState.FAIL
            )
        except optuna.exceptions.UpdateFinishedTrialError:  # another worker reaped it first
            continue
        dead = copy.deepcopy(t)
        dead.state = optuna.trial.TrialState.FAIL
        # The retry names its own worker when taken; the dead one's name on it would get it reaped.
        dead.user_attrs = {k: v for k, v in dead.user_attrs.items() if k != "worker"}
        _retry()(study, dead)


def _recover(study: optuna.Study, storage: optuna.storages.BaseStorage, spec: FitSpec) -> None:
    """Fail and retry the trials of dead workers: Optuna's heartbeat check for an RDB, the
    journal's own (:func:`_reap`) for a journal file."""
    if spec.storage is None:
        _reap(study, storage, spec.grace_s)
        return
    with _experimental():
        optuna.storages.fail_stale_trials(study)


def trial_due(study: optuna.Study, storage: optuna.storages.BaseStorage, spec: FitSpec) -> bool:
    """Wait until this worker has a trial to run (True: a retry waits, or the finished and
    running trials leave room for another) or the study holds ``n_trials`` finished ones
    (False). While other workers' running trials fill the room, look again every
    ``heartbeat_s`` seconds: one of them may die, and its trial is then retried here."""
    while True:
        _recover(study, storage, spec)
        count = Counter(t.state for t in study.get_trials(deepcopy=False))
        finished = sum(count[s] for s in FINISHED)
        if finished >= spec.n_trials:
            return False
        if count[optuna.trial.TrialState.WAITING] or finished + count[optuna.trial.TrialState.RUNNING] < spec.n_trials:
            return True
        time.sleep(spec.heartbeat_s)
