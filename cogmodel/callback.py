"""Each Hydra app's whole check, run once by a Hydra callback before Hydra writes anything.

``APP_CHECKS[app](cfg, run_dir=None)`` checks every key of an app's composed config
(conf/<app>.yaml): the keys at its top level (unknown ones refused), every section through
cogmodel/config.py, and what the machine must hold (cogmodel/memory.py); each app's check sits
beside its app (cogmodel/train/check.py, cogmodel/evaluate/check.py, cogmodel/fit/check.py,
cogmodel/infer/check.py, cogmodel/play/check.py, cogmodel/baselines_check.py,
cogmodel/ingest.py). :class:`CheckConfig` (registered in conf/hydra/default.yaml) calls it in
``on_run_start``, before Hydra makes the run directory or writes ``.hydra/``, and in
``on_multirun_start`` for every job of the sweep before the first starts, each with the
directory it will write in: an existing run directory is checked there too (results never
overwritten, a resume only at its saved config, a checkpoint or model that loads). A refusal
exits with the error's one line, and nothing is written.

Each check runs once. Hydra's ``run`` calls ``on_run_start`` and then, in the same process,
``run_job``, which makes the run directory, writes ``.hydra/`` and calls the app with a copy of
the config less its ``hydra`` node (hydra/_internal/hydra.py, hydra/core/utils.py). So the
callback keeps each result (cogmodel/checked.py) and the app takes it (``checked.once``) instead
of checking again: the evaluate app its runs' settings without loading each run again, the fit
app its spec without composing the trials' grid again, the infer app its spec, the ingest app
its CSV's table, the baselines and play apps their settings. The train app takes nothing: it
reads its config with ``config.parse_run`` (a cheap parse) and its run directory is guarded
where the run starts (``rundir.prepare``). Under a multirun, ``on_multirun_start`` runs in the
submitting process only: the basic launcher runs each job in that process (a kept result is
found), while the joblib and submitit launchers run jobs in other processes, where no result is
kept and each job's app runs its whole check itself, on the machine it runs on. A multirun job
that takes a kept result still checks at its start what it reads in its run directory (the
baselines app its results, the ingest app its sessions; the train app's ``rundir.prepare`` and
the evaluate app's ``evaluate.runs.to_evaluate`` do so as they start), since the jobs before it,
or another process, may have written there since the sweep was checked.

Hydra's private API is used in two places, both here: the basic sweeper's split of the sweep's
overrides into jobs (:func:`sweep_jobs`), and the composition of each job as the basic launcher
composes it (``on_multirun_start``).
"""

from __future__ import annotations

import copy
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import hydra
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf, open_dict, read_write

from cogmodel import checked
from cogmodel.schema import ConfigError


# Each check is imported when its app runs, so an app loads only its own check's modules.
def _train(cfg: Any, run_dir: Path | None = None) -> Any:
    from cogmodel.train.check import check_train

    return check_train(cfg, run_dir)


def _baselines(cfg: Any, run_dir: Path | None = None) -> Any:
    from cogmodel.baselines_check import check_baselines

    return check_baselines(cfg, run_dir)


def _evaluate(cfg: Any, run_dir: Path | None = None) -> Any:
    from cogmodel.evaluate.check import check_evaluate

    return check_evaluate(cfg, run_dir)


def _fit(cfg: Any, run_dir: Path | None = None) -> Any:
    from cogmodel.fit.check import check_fit

    return check_fit(cfg, run_dir=run_dir)


def _play(cfg: Any, run_dir: Path | None = None) -> Any:
    from cogmodel.play.check import check_play_app

    return check_play_app(cfg, bind=True)  # run_dir is play.root, checked there


def _ingest(cfg: Any, run_dir: Path | None = None) -> Any:
    from cogmodel.ingest import check_ingest

    return check_ingest(cfg)  # run_dir is out, checked there


def _infer(cfg: Any, run_dir: Path | None = None) -> Any:
    from cogmodel.infer.check import check_infer

    return check_infer(cfg, run_dir)  # each step checks what it finds in the inference's directory


# app (its primary config's name) -> check(cfg, run_dir=None): run_dir, the directory the job writes in
APP_CHECKS: dict[str, Callable[..., Any]] = {
    "train": _train,
    "baselines": _baselines,
    "evaluate": _evaluate,
    "fit": _fit,
    "play": _play,
    "ingest": _ingest,
    "infer": _infer,
}


def check_overrides(overrides: list[str]) -> None:
    """Refuse a command-line override that sets a mapping to ``{}``: Hydra merges it into the
    default mapping, which it leaves unchanged (``'env.partner_mix={}'`` would train the default mix)."""
    for override in OverridesParser.create().parse_overrides(list(overrides)):
        if override.is_sweep_override():
            continue
        value = override.value()
        if isinstance(value, dict) and not value:
            key = override.get_key_element().lstrip("+~")
            raise ConfigError(
                f"config key '{key}' = {{}} is invalid: an empty mapping on the command line is "
                f"merged into the defaults and changes nothing; allowed a non-empty mapping"
            )


def sweep_jobs(config: DictConfig) -> list[list[str]]:
    """Every job's overrides of a multirun, as Hydra's basic sweeper makes them: the sweep
    config's ``hydra.sweeper.params`` then the command line's, one job per combination."""
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper

    params = [f"{k}={v}" for k, v in (config.hydra.sweeper.get("params") or {}).items()]
    parsed = OverridesParser.create().parse_overrides([*params, *config.hydra.overrides.task])
    return BasicSweeper.split_arguments(parsed, None)[0]


def _directory(config: DictConfig, *keys: str) -> Path | None:
    """The directory ``keys`` (joined) of a composed config with its ``hydra`` node, as Hydra will
    make it (relative to the working directory, as Hydra's); None where it cannot be resolved."""
    try:
        return Path(*(str(OmegaConf.select(config, key, throw_on_missing=True)) for key in keys))
    except Exception:  # an interpolation only Hydra's launcher fills: that job's own check refuses it
        return None


def slurm_request(config: DictConfig) -> dict[str, int]:
    """What a job composed with its ``hydra`` node asks Slurm for, where its launcher sends it
    there (hydra/launcher=submitit_slurm): ``cpus_per_task`` and ``mem_gb``, each where set. The
    job runs on a node that gives it that, so its threads and memory are checked against it
    (cogmodel/memory.py's job_gets), not against this machine; other launchers run jobs here."""
    launcher = OmegaConf.select(config, "hydra.launcher") or {}
    if not str(launcher.get("_target_", "")).endswith(".SlurmLauncher"):
        return {}
    return {key: launcher[key] for key in ("cpus_per_task", "mem_gb") if launcher.get(key) is not None}


class CheckConfig(Callback):
    """Checks an app's config (:data:`APP_CHECKS`) before Hydra writes anything: a run's before its
    directory and ``.hydra/`` are made, a multirun's every job before the first starts. Each
    check is given the directory the job will write in (``hydra.run.dir``, or the job's
    ``hydra.sweep.dir``/``hydra.sweep.subdir``), so an existing one is checked too."""

    def on_run_start(self, config: DictConfig, config_name: str | None = None, **kwargs: Any) -> None:
        checked.forget()
        self._check(
            config_name,
            list(config.hydra.overrides.task),
            self._task(config),
            run_dir=_directory(config, "hydra.run.dir"),
            guarded=True,  # the job starts next, in this process (Hydra's run)
        )

    def on_multirun_start(self, config: DictConfig, config_name: str | None = None, **kwargs: Any) -> None:
        if config.hydra.sweeper.get("_target_") != "hydra._internal.core_plugins.basic_sweeper.BasicSweeper":
            return  # another sweeper draws its own jobs; each is checked when it starts, by the app
        checked.forget()
        _directory(config, "hydra.sweep.dir")  # resolved once here: the jobs share its ${now:...}
        where: dict[Path, tuple[int, list[str]]] = {}  # each job's directory -> the first job there
        for number, job in enumerate(sweep_jobs(config)):
            # each job as the basic launcher composes it (load_sweep_config): the sweep's hydra
            # overrides, then the job's, the master's resolver cache, then its number
            job_config = hydra.compose(
                config_name=config_name, overrides=[*config.hydra.overrides.hydra, *job], return_hydra_config=True
            )
            OmegaConf.copy_cache(from_config=config, to_config=job_config)
            with open_dict(job_config):
                job_config.hydra.job.id = number
                job_config.hydra.job.num = number
            run_dir = _directory(job_config, "hydra.sweep.dir", "hydra.sweep.subdir")
            # one directory for two jobs: the second would find the first's results
            if run_dir is not None and run_dir in where:
                first, overrides = where[run_dir]
                sys.exit(
                    f"config key 'hydra.sweep.subdir' = {run_dir.name!r} is invalid: multirun jobs {first} "
                    f"({' '.join(overrides)}) and {number} ({' '.join(job)}) would both write in {run_dir}; "
                    f"allowed jobs that differ in a key that changes what they compute\n"
                    f"(refused before any work: nothing was written)"
                )
            where.setdefault(run_dir, (number, job))
            self._check(
                config_name,
                job,
                self._task(job_config),
                f"multirun job {number} ({' '.join(job)}): ",
                run_dir,
                guarded=False,  # jobs before it may write before it starts
                request=slurm_request(job_config),
            )

    @staticmethod
    def _task(config: DictConfig) -> Callable[[], DictConfig]:
        def task() -> DictConfig:  # the config the app will get: the composed one without hydra (as run_job makes it)
            cfg = copy.deepcopy(config)
            with read_write(cfg), open_dict(cfg):
                del cfg["hydra"]
            return cfg

        return task

    @staticmethod
    def _check(
        config_name: str | None,
        overrides: list[str],
        compose: Callable[[], DictConfig],
        where: str = "",
        run_dir: Path | None = None,
        guarded: bool = False,
        request: dict[str, int] | None = None,
    ) -> None:
        check = APP_CHECKS.get(config_name or "")
        if check is None:
            return
        try:
            check_overrides(overrides)
            cfg = compose()
            if request:  # imported only here: memory.py loads torch, which ingest's check never needs
                from cogmodel.memory import job_gets

                with job_gets(request):
                    checked.record(config_name, cfg, check(cfg, run_dir), guarded)
            else:
                checked.record(config_name, cfg, check(cfg, run_dir), guarded)
        except ConfigError as error:
            sys.exit(f"{where}{error}\n(refused before any work: nothing was written)")
