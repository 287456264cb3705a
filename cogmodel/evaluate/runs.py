"""Evaluating trained runs into their directories: the evaluate app's work (conf/evaluate.yaml).

Each trained run plays ``episodes`` evaluation episodes, written into its run directory as
``eval_steps.parquet`` (one row per step, cogmodel/evaluate/records.py), ``eval_episodes.parquet``
(one row per episode) and ``evaluation.json`` (the settings they were made with). Each row also
holds the run's id (its directory), seed, every ``cog`` parameter and A's mix (``cog.<key>``,
``env.partner_mix.<policy>``). A run already evaluated with the same settings is skipped; one
evaluated with other settings is refused unless ``replace``.

A run trained over a prior (conf/prior/) is evaluated at its config's point, the ``cog`` values
and mix its rows name, and refused where that point lies outside the prior it was trained over.
"""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
from omegaconf import DictConfig, OmegaConf

from cogmodel import rundir
from cogmodel.agent.model import load_agent
from cogmodel.config import ConfigError, _bool, check_play, parse_run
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
        raise ConfigError(f"config key 'run' = '{root}' holds no trained run (a directory with {rundir.MODEL} "
                          f"and {rundir.CONFIG}); train one with: python -m cogmodel.train")
    return runs


def identity(cfg: DictConfig, run_dir: Path) -> dict:
    """The columns that name a run in every row: its directory, seed, cog parameters, A's mix."""
    return {"run": str(run_dir), "seed": cfg.seed,
            **{f"cog.{k}": v for k, v in cfg.cog.items()},
            **{f"env.partner_mix.{k}": v for k, v in cfg.env.partner_mix.items()}}


def check_point(run_dir: Path) -> None:
    """Refuse a run trained over a prior whose ``cog`` values or mix lie outside that prior: its
    agent never played there."""
    run = parse_run(OmegaConf.load(run_dir / rundir.CONFIG))
    outside = run.prior.outside(run.env, run.cog) if run.prior is not None else []
    if outside:
        raise ConfigError(f"{run_dir} was trained over a prior that does not hold its config's point ({'; '.join(outside)}): "
                          f"allowed runs whose cog values and env.partner_mix lie inside their prior")


def evaluate_run(run_dir: Path, settings: dict) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(steps, episodes) of the trained agent in ``run_dir`` at ``settings``."""
    agent, cfg = load_agent(run_dir)
    steps, episodes = evaluation_tables(agent, parse_run(cfg), settings["episodes"], settings["seed"],
                                        settings["num_envs"], greedy=settings["policy"] == "greedy")
    ident = pd.DataFrame([identity(cfg, run_dir)])
    return tuple(ident.merge(t, how="cross") for t in (steps, episodes))


def evaluate_runs(runs: list[Path], settings: dict, replace: bool = False) -> list[Path]:
    """Evaluate each of ``runs`` not yet evaluated at ``settings``; returns those evaluated.
    A run evaluated before with other settings is refused (before any work) unless ``replace``."""
    todo = []
    for run_dir in runs:
        check_point(run_dir)
        done = run_dir / rundir.SETTINGS
        if done.is_file():
            before = json.loads(done.read_text())
            if before == settings:
                continue
            if not replace:
                raise ConfigError(f"{run_dir} was evaluated with {before}, not {settings}: pass replace=true "
                                  f"to replace its {rundir.STEPS} and {rundir.EPISODES}")
        todo.append(run_dir)
    for run_dir in todo:
        steps, episodes = evaluate_run(run_dir, settings)
        rundir.write_table(steps, run_dir / rundir.STEPS)
        rundir.write_table(episodes, run_dir / rundir.EPISODES)
        rundir.write_json(settings, run_dir / rundir.SETTINGS)  # last: it marks the evaluation complete
        print(f"evaluated {run_dir}: mean return {episodes['return'].mean():.3f} over {len(episodes)} episodes")
    return todo
