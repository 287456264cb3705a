"""Evaluating trained runs into their directories: the evaluate app's work (conf/evaluate.yaml).

Each trained run plays ``episodes`` evaluation episodes, written into its run directory as
``eval_steps.parquet`` (one row per step, cogmodel/evaluate/records.py), ``eval_episodes.parquet``
(one row per episode) and ``evaluation.json`` (the settings they were made with). Each row also
holds the run's id (its directory), seed, every ``cog`` parameter and A's mix (``cog.<key>``,
``env.partner_mix.<policy>``). A run already evaluated with the same settings is skipped; one
evaluated with other settings is refused unless ``replace``.

A run trained over a prior (conf/prior/) is evaluated at its config's point, the ``cog`` values
and mix its rows name, and refused where that point lies outside the prior it was trained over.
The app's own ``cog.<name>`` and ``p_stag`` keys move the evaluation to another point of that
prior (an amortized agent, ``experiment=amortized``, plays there as told): its tables then go to
``<run>/points/<name=value,...>/``, beside a ``config.yaml`` of the run moved to the point, so
the analysis reads each point as a run of its own.
"""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
from omegaconf import DictConfig, OmegaConf

from cogmodel import rundir
from cogmodel.agent.load import load_agent, run_config
from cogmodel.config import PRIOR_PARAMS, ConfigError, _bad, _bool, check_play, config_at, parse_run
from cogmodel.evaluate.records import evaluation_tables

MODES = ("sampled", "greedy")  # how agent B's actions are drawn from its heads (the config key 'policy')


def settings_of(cfg: DictConfig) -> dict:
    """The app's checked settings; every error names the key, the value and what is allowed."""
    play = check_play(cfg)
    _bool(cfg, "", "replace")
    if cfg.policy not in MODES:
        raise ConfigError(f"config key 'policy' = {cfg.policy!r} is invalid: allowed one of {list(MODES)}")
    return {"episodes": play.episodes, "policy": cfg.policy, "seed": play.seed, "num_envs": play.num_envs}


def trained_runs(root: Path) -> list[Path]:
    """Every finished training run at or below ``root`` (the config key ``run``): a directory
    holding a model and its config."""
    if not root.is_dir():
        raise ConfigError(f"config key 'run' = '{root}' is invalid: allowed a directory holding training runs")
    runs = rundir.find_runs([root], holding=rundir.MODEL)
    if not runs:
        raise ConfigError(
            f"config key 'run' = '{root}' holds no trained run (a directory with {rundir.MODEL} "
            f"and {rundir.CONFIG}); train one with: python -m cogmodel.train"
        )
    return runs


def identity(cfg: DictConfig, run_dir: Path) -> dict:
    """The columns that name a run in every row: its directory, seed, cog parameters, A's mix."""
    return {
        "run": str(run_dir),
        "seed": cfg.seed,
        **{f"cog.{k}": v for k, v in cfg.cog.items()},
        **{f"env.partner_mix.{k}": v for k, v in cfg.env.partner_mix.items()},
    }


POINTS = "points"  # a run directory's subdirectory of evaluations at other points of its prior


def point_dir(run_dir: Path, point: dict[str, float] | None) -> Path:
    """Where ``run_dir``'s evaluation at ``point`` is written: the run itself at its own point
    (no point given), else ``<run>/points/<name=value,...>`` in :data:`PRIOR_PARAMS` order."""
    if not point:
        return run_dir
    return run_dir / POINTS / ",".join(f"{n}={point[n]!r}" for n in PRIOR_PARAMS if n in point)


def check_point(run_dir: Path, point: dict[str, float] | None = None) -> DictConfig:
    """The run's config at ``point`` (none: its own). Refused: a point other than its own for a
    run trained without a prior (it played one point only), and a point outside the prior a run
    was trained over (its agent never played there), a parameter that prior fixes moved included."""
    cfg, trained = run_config(run_dir)  # a foreign config.yaml is refused there, naming it
    point = point or {}
    if point and cfg.get("prior") is None:
        name = next(iter(point))
        raise _bad(
            "p_stag" if name == "p_stag" else f"cog.{name}",
            point[name],
            f"null for {run_dir}, trained at one point (no prior); evaluating it elsewhere needs a run "
            "trained over a prior (python -m cogmodel.train experiment=amortized)",
        )
    cfg = config_at(cfg, point)
    run = parse_run(cfg)
    # the prior as trained, not as re-read at the point: a fixed entry is the run's own value
    outside = trained.prior.outside(run.env, run.cog) if trained.prior is not None else []
    if outside:
        where = "the point asked for" if point else "its config's point"
        raise ConfigError(
            f"{run_dir} was trained over a prior that does not hold {where} ({'; '.join(outside)}): "
            f"allowed points inside the run's prior"
        )
    return cfg


def evaluate_run(
    run_dir: Path, settings: dict, point: dict[str, float] | None = None
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(steps, episodes) of the trained agent in ``run_dir`` at ``settings``, at ``point`` of its
    prior (none: the run's own point); the rows name the directory :func:`point_dir` gives."""
    agent = load_agent(run_dir)[0]
    cfg = check_point(run_dir, point)
    steps, episodes = evaluation_tables(
        agent,
        parse_run(cfg),
        settings["episodes"],
        settings["seed"],
        settings["num_envs"],
        greedy=settings["policy"] == "greedy",
    )
    ident = pd.DataFrame([identity(cfg, point_dir(run_dir, point))])
    return tuple(ident.merge(t, how="cross") for t in (steps, episodes))


def evaluate_runs(
    runs: list[Path], settings: dict, replace: bool = False, point: dict[str, float] | None = None
) -> list[Path]:
    """Evaluate each of ``runs`` not yet evaluated at ``settings`` (at ``point``, see
    :func:`point_dir`); returns the directories written. One evaluated before with other
    settings is refused (before any work) unless ``replace``."""
    todo = []
    for run_dir in runs:
        check_point(run_dir, point)
        done = point_dir(run_dir, point) / rundir.SETTINGS
        if done.is_file():
            before = json.loads(done.read_text())
            if before == settings:
                continue
            if not replace:
                raise ConfigError(
                    f"{done.parent} was evaluated with {before}, not {settings}: pass replace=true "
                    f"to replace its {rundir.STEPS} and {rundir.EPISODES}"
                )
        todo.append(run_dir)
    written = []
    for run_dir in todo:
        steps, episodes = evaluate_run(run_dir, settings, point)
        out = point_dir(run_dir, point)
        if out != run_dir:
            out.mkdir(parents=True, exist_ok=True)
            OmegaConf.save(check_point(run_dir, point), out / rundir.CONFIG)
        rundir.write_table(steps, out / rundir.STEPS)
        rundir.write_table(episodes, out / rundir.EPISODES)
        rundir.write_json(settings, out / rundir.SETTINGS)  # last: it marks the evaluation complete
        print(f"evaluated {out}: mean return {episodes['return'].mean():.3f} over {len(episodes)} episodes")
        written.append(out)
    return written
