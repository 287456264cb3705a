"""Each Hydra app's whole check, and the Hydra callback that runs it before Hydra writes anything.

``CHECKS[app](cfg)`` checks every key of an app's composed config (conf/<app>.yaml): the keys
at its top level (unknown ones refused), every section through cogmodel/config.py, and what the
machine must hold: the memory a run's largest buffers need (:func:`memory_needed`), at most the
machine's. :class:`CheckConfig` (registered in conf/hydra/default.yaml) calls it in
``on_run_start``, before Hydra makes the run directory or writes ``.hydra/``, and in
``on_multirun_start`` for every job of the sweep before the first starts, each with the
directory it will write in: an existing run directory is checked there too (results never
overwritten, a resume only at its saved config, a checkpoint or model that loads). A refusal
exits with the error's one line, and nothing is written.
"""

from __future__ import annotations

import copy
import os
import sys
from collections.abc import Callable
from dataclasses import fields
from pathlib import Path
from typing import Any

import hydra
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf, open_dict, read_write

from cogmodel import rundir
from cogmodel.agent.load import run_config
from cogmodel.agent.model import tile_shape
from cogmodel.config import (
    ConfigError,
    PlayConfig,
    RunConfig,
    SessionConfig,
    _bad,
    _int,
    check_play,
    parse,
    parse_point,
    parse_run,
    require_top,
)
from cogmodel.env.sprites import N_TYPES, SUPERSAMPLE
from cogmodel.evaluate.runs import check_point, settings_of, to_evaluate, trained_runs

GIB = 2**30
FLOAT = 4  # bytes of a float32 or int32, the tensors' type
LONG = 8  # bytes of an int64 or float64
PLAY_COLUMNS = 6  # play()'s per-episode arrays (cogmodel/episodes.py), 8 bytes each
STEP_COLUMNS = 40  # the least columns of an evaluation's per-step row (cogmodel/evaluate/records.py), 8 bytes each


def machine_bytes() -> int:
    """This machine's physical memory, bytes."""
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")


def threads_of(cfg: Any, key: str) -> int:
    """A ``threads`` key: at least 1, at most this machine's CPUs (more only oversubscribe them)."""
    section, _, name = key.rpartition(".")
    return _int(cfg[section] if section else cfg, section, name, 1, os.cpu_count() or 1)


def game_bytes(run_env, cog, num_envs: int) -> dict[str, tuple[int, str]]:
    """The engine's largest allocations, bytes, each with the keys that size it: the sprites
    (drawn in float64 at SUPERSAMPLE**2 sub-px per px: two coordinate grids and an RGB image),
    the glimpse pyramid's tables (every type at every level, RGB float32) and one step's
    pyramid of every game (patches and their gather index)."""
    sub = (run_env.cell_px * SUPERSAMPLE) ** 2
    return {
        "the cell sprites": (5 * LONG * sub, "env.cell_px"),
        "the glimpse tables": (cog.n_scales * N_TYPES * run_env.cell_px**2 * 3 * FLOAT, "env.cell_px, cog.n_scales"),
        "one step's glimpses": (
            num_envs * cog.n_scales * cog.patch_px**2 * (3 * FLOAT + 2 * FLOAT),
            "cog.n_scales, cog.patch_px, num_envs",
        ),
    }


def memory_needed(run: RunConfig) -> dict[str, tuple[int, str]]:
    """A training run's largest allocations, bytes, each with the keys that size it: a lower
    bound (each buffer counted once, no framework overhead), so a run refused for it cannot fit.
    The rollout's encoder inputs (rollout_steps x num_envs observations), the gaze head's
    logits, log-probabilities and gradient over one minibatch, the spatiotopic remapping of one
    step (per game, scale and cell: colour, coverage and the tile), and the network's weights
    with their gradient and Adam's two moments."""
    tr, env, agent = run.train, run.env, run.agent
    n_tiles, tile_values = tile_shape(env, run.cog, agent)
    steps = tr.rollout_steps * tr.num_envs
    minibatch = -(-steps // tr.minibatches)
    weights = (n_tiles * tile_values if agent.view == "board" else tile_values) * agent.channels
    weights += n_tiles * agent.channels * agent.hidden + 4 * agent.memory * (agent.hidden + agent.memory)
    weights += agent.memory * (env.n_cells + 16)
    need = game_bytes(env, run.cog, tr.num_envs)
    need.update(
        {
            "the rollout's encoder inputs": (
                steps * n_tiles * tile_values * FLOAT,
                "train.rollout_steps, train.num_envs, env.width, env.height, cog.n_scales",
            ),
            "the gaze head over a minibatch": (
                3 * minibatch * env.n_cells * FLOAT,
                "env.width, env.height, train.rollout_steps, train.num_envs",
            ),
            "the network and Adam's moments": (
                4 * weights * FLOAT,
                "env.width, env.height, agent.hidden, agent.memory",
            ),
            "the evaluation's episodes": (3 * tr.eval_episodes * PLAY_COLUMNS * LONG, "train.eval_episodes"),
        }
    )
    if agent.view == "glimpse":
        need["one step's spatiotopic remapping"] = (
            tr.num_envs * run.cog.n_scales * env.n_cells * 12 * FLOAT,
            "env.width, env.height, cog.n_scales, train.num_envs",
        )
    return need


def check_memory(need: dict[str, tuple[int, str]]) -> None:
    """Refuse ``need`` (what -> (bytes, keys)) when its sum exceeds this machine's memory; the
    message gives the estimate in GiB and names the keys of its largest part."""
    total, have = sum(b for b, _ in need.values()), machine_bytes()
    if total > have:
        what, (size, keys) = max(need.items(), key=lambda kv: kv[1][0])
        raise ConfigError(
            f"config key(s) {keys} ask for about {total / GIB:.3g} GiB of memory at least "
            f"({what}: {size / GIB:.3g} GiB), more than this machine's {have / GIB:.3g} GiB: "
            f"allowed values whose buffers fit"
        )


def check_train(cfg: Any, run_dir: Path | None = None) -> RunConfig:
    """conf/train.yaml: the run's config (config.parse_run), its threads and its memory; then,
    given the ``run_dir`` it will train in, whether it may go on there (rundir.check_run:
    results never overwritten, a resume at its saved config from a readable checkpoint)."""
    # The defaults list's ``prior: null`` leaves the key out of the composed config.
    require_top(cfg, tuple(f.name for f in fields(RunConfig)), optional=("prior",))
    run = parse_run(cfg)
    threads_of(cfg, "train.threads")
    check_memory(memory_needed(run))
    if run_dir is not None:
        plain = OmegaConf.to_container(cfg, resolve=True)
        plain.pop("hydra", None)
        rundir.check_run(run_dir, plain, run.train.resume)
    return run


def check_baselines(cfg: Any, run_dir: Path | None = None) -> PlayConfig:
    """conf/baselines.yaml: the game and eyes, the episodes (every player's), threads and memory;
    given the ``run_dir`` it will write in, that it holds no results (never overwritten)."""
    require_top(cfg, ("env", "cog", *(f.name for f in fields(PlayConfig))))
    play = check_play(cfg)
    env, cog = parse(cfg)
    threads_of(cfg, "threads")
    need = game_bytes(env, cog, min(play.num_envs, play.episodes))
    need["the episodes' records"] = (3 * play.episodes * PLAY_COLUMNS * LONG, "episodes")
    need["board.png"] = (2 * env.image_px[0] * env.image_px[1] * 3 * FLOAT, "env.width, env.height, env.cell_px")
    check_memory(need)
    if run_dir is not None and (run_dir / rundir.BASELINES).exists():
        raise rundir.refused(
            "hydra.run.dir",
            str(run_dir),
            f"{run_dir / rundir.BASELINES} already holds results, never overwritten: choose another hydra.run.dir",
        )
    return play


def check_evaluate(cfg: Any, run_dir: Path | None = None) -> dict:
    """conf/evaluate.yaml: the settings, and ``run``: an existing directory holding trained runs,
    each with a training run's config and a network that loads, and none evaluated before with
    other settings unless ``replace`` (evaluate.runs.to_evaluate). (The app writes into the runs
    themselves; ``run_dir``, Hydra's, is ``run``.)"""
    require_top(cfg, ("run", "policy", "replace", "cog", "p_stag", *(f.name for f in fields(PlayConfig))))
    settings = settings_of(cfg)
    threads_of(cfg, "threads")
    point = parse_point(cfg)
    root = cfg["run"]
    if not isinstance(root, str) or not root.strip():
        raise ConfigError(
            f"config key 'run' = {root!r} is invalid: allowed a directory holding training runs "
            f"(run=runs/train/<date_time>, or a directory above runs)"
        )
    for run in to_evaluate(trained_runs(Path(root)), settings, cfg["replace"], point, root):
        check_evaluation_memory(
            parse_run(check_point(run, point)), settings["episodes"], settings["num_envs"], "episodes"
        )
    return settings


def check_evaluation_memory(run: RunConfig, episodes: int, num_envs: int, keys: str) -> None:
    """An evaluation of ``episodes`` episodes of ``run``'s game, ``num_envs`` games at a time,
    with its per-step records (``keys``: the settings that size them, for the message)."""
    need = game_bytes(run.env, run.cog, min(num_envs, episodes))
    need["the per-step records"] = (episodes * STEP_COLUMNS * LONG, keys)
    check_memory(need)


def check_fit(cfg: Any, compose: Callable[[list[str]], DictConfig] | None = None, run_dir: Path | None = None):
    """conf/fit.yaml: ``fit`` chosen, and every key of it (cogmodel/fit/spec.py's FitSpec, which
    composes and checks the trials' configs with ``compose``, by default Hydra's); given the fit
    directory ``run_dir``, a study already in its journal must have the fit's direction
    (fit.storage.check_study)."""
    from importlib import resources

    from cogmodel.fit.space import at_point
    from cogmodel.fit.spec import FitSpec

    require_top(cfg, ("fit",))
    if cfg["fit"] is None:
        names = sorted(
            p.name.removesuffix(".yaml")
            for p in resources.files("cogmodel.sweeps").joinpath("fit").iterdir()
            if p.name.endswith(".yaml")
        )
        raise ConfigError(f"config key 'fit' = None is invalid: choose a fit with +fit=<name>, one of {names}")
    compose = compose or (lambda overrides: hydra.compose(config_name="train", overrides=overrides))
    spec = FitSpec.from_cfg(cfg["fit"], compose)
    if run_dir is not None and not (spec.truths or spec.specialists):  # a recovery's studies are its own
        from cogmodel.fit.storage import check_study

        check_study(spec, run_dir)
    if spec.agent is not None:  # an amortized fit plays its agent's game: the evaluation's memory
        run = run_config(spec.agent)[1]
        check_evaluation_memory(
            run,
            max(spec.eval_episodes, spec.target_episodes or 0),
            run.train.num_envs,
            "fit.eval_episodes, fit.target_episodes",
        )
        return spec
    points = [spec.overrides] + ([at_point(spec.overrides, spec.truth)] if spec.truth else [])
    for overrides in points:  # the trials' common config and the truth's
        check_memory(memory_needed(parse_run(compose(overrides))))
    return spec


def check_play_app(cfg: Any) -> SessionConfig:
    """conf/play.yaml: the game and eyes, the ``play`` section, threads, and the files it
    names: a readable consent file, and a sessions root that is a directory or can be one."""
    require_top(cfg, ("env", "cog", "play", "threads"))
    _, cog = parse(cfg)
    if cog.acuity != "pyramid":  # the page draws the glimpse itself (play/static/glimpse.js), as the pyramid
        raise _bad("cog.acuity", cog.acuity, "'pyramid' in the play app (its page draws the pyramid's blur only)")
    settings = SessionConfig.from_cfg(cfg["play"])
    threads_of(cfg, "threads")
    if settings.consent is not None:
        try:
            Path(settings.consent).read_text()
        except (OSError, UnicodeDecodeError) as error:
            raise _bad(
                "play.consent", settings.consent, f"a readable text file (HTML) ({type(error).__name__})"
            ) from None
    root = Path(settings.root)
    if root.exists() and not root.is_dir():
        raise _bad("play.root", settings.root, "a directory (this path is a file)")
    return settings


def check_infer(cfg: Any, run_dir: Path | None = None):
    """conf/infer.yaml: ``infer`` chosen and every key of it (cogmodel/infer/spec.py), the step,
    and what the step reads: a target for ``posterior``, a recovery fit's directory for ``recovery``."""
    from importlib import resources

    from cogmodel.fit.spec import check_target_game
    from cogmodel.infer.spec import STEPS, parse_infer

    require_top(cfg, ("infer", "step", "target", "recovery", "progress"))
    if cfg["infer"] is None:
        names = sorted(
            p.name.removesuffix(".yaml")
            for p in resources.files("cogmodel.sweeps").joinpath("infer").iterdir()
            if p.name.endswith(".yaml")
        )
        raise ConfigError(
            f"config key 'infer' = None is invalid: choose an inference with +infer=<name>, one of {names}"
        )
    step = cfg["step"]
    if step not in STEPS:
        raise _bad("step", step, f"one of {list(STEPS)}")
    if not isinstance(cfg["progress"], bool):
        raise _bad("progress", cfg["progress"], "true or false")
    spec = parse_infer(cfg["infer"])
    for key, needed in (("target", "posterior"), ("recovery", "recovery")):
        if (cfg[key] is not None) != (step == needed):
            raise _bad(key, cfg[key], f"a path with step={needed}, and null otherwise")
    if step == "posterior":  # the target's files (fit.discrepancy.target_files) and their game
        check_target_game(
            cfg["target"], run_config(spec.agent)[1].env, spec.space, f"infer.agent ({spec.agent})", "target"
        )
    if step == "recovery" and not (Path(cfg["recovery"]) / "recovery.csv").is_file():
        raise _bad(
            "recovery",
            cfg["recovery"],
            "the directory of a finished +fit=amortized_recovery fit (with its recovery.csv)",
        )
    return spec


def check_ingest(cfg: Any):
    """conf/ingest.yaml (cogmodel/ingest.py's own check: the CSV's every column and row)."""
    from cogmodel.ingest import check_ingest as check

    return check(cfg)


CHECKS: dict[str, Callable[..., Any]] = {  # app -> check(cfg, run_dir=None): run_dir, the directory the job writes in
    "train": check_train,
    "baselines": check_baselines,
    "evaluate": check_evaluate,
    "fit": lambda cfg, run_dir=None: check_fit(cfg, run_dir=run_dir),
    "play": lambda cfg, run_dir=None: check_play_app(cfg),  # run_dir is play.root, checked there
    "ingest": lambda cfg, run_dir=None: check_ingest(cfg),  # run_dir is out, checked there
    "infer": check_infer,  # each step checks what it finds in the inference's directory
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


class CheckConfig(Callback):
    """Checks an app's config (:data:`CHECKS`) before Hydra writes anything: a run's before its
    directory and ``.hydra/`` are made, a multirun's every job before the first starts. Each
    check is given the directory the job will write in (``hydra.run.dir``, or the job's
    ``hydra.sweep.dir``/``hydra.sweep.subdir``), so an existing one is checked too."""

    def on_run_start(self, config: DictConfig, config_name: str | None = None, **kwargs: Any) -> None:
        self._check(
            config_name,
            list(config.hydra.overrides.task),
            self._task(config),
            run_dir=_directory(config, "hydra.run.dir"),
        )

    def on_multirun_start(self, config: DictConfig, config_name: str | None = None, **kwargs: Any) -> None:
        if config.hydra.sweeper.get("_target_") != "hydra._internal.core_plugins.basic_sweeper.BasicSweeper":
            return  # another sweeper draws its own jobs; each is checked when it starts, by the app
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
            self._check(config_name, job, self._task(job_config), f"multirun job {number} ({' '.join(job)}): ", run_dir)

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
    ) -> None:
        check = CHECKS.get(config_name or "")
        if check is None:
            return
        try:
            check_overrides(overrides)
            check(compose(), run_dir)
        except ConfigError as error:
            sys.exit(f"{where}{error}\n(refused before any work: nothing was written)")
