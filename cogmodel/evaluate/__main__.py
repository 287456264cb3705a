"""``python -m cogmodel.evaluate run=<dir> [overrides]``: every trained run under ``run`` plays
``episodes`` evaluation episodes, written into its run directory (conf/evaluate.yaml):

    eval_steps.parquet     one row per step (cogmodel/evaluate/records.py)
    eval_episodes.parquet  one row per episode
    evaluation.json        the settings they were made with

Each row also holds the run's id (its directory), seed, every ``cog`` parameter and A's mix
(``cog.<key>``, ``env.partner_mix.<policy>``). A run already evaluated with the same settings
is skipped; one evaluated with other settings is refused unless ``replace=true``.
"""

from __future__ import annotations

import json
from pathlib import Path

import hydra
import pandas as pd
import torch
from omegaconf import DictConfig

from cogmodel.config import ConfigError, _bool, _int, parse_run
from cogmodel.evaluate.records import evaluation_tables
from cogmodel.train import rundir

STEPS, EPISODES, SETTINGS = "eval_steps.parquet", "eval_episodes.parquet", "evaluation.json"
POLICIES = ("sampled", "greedy")


def settings_of(cfg: DictConfig) -> dict:
    """The app's checked settings; every error names the key, the value and what is allowed."""
    for key in ("episodes", "num_envs", "threads"):
        _int(cfg, "", key, 1)
    _int(cfg, "", "seed", 0)
    _bool(cfg, "", "replace")
    if cfg.policy not in POLICIES:
        raise ConfigError(f"config key 'policy' = {cfg.policy!r} is invalid: allowed one of {list(POLICIES)}")
    return {k: cfg[k] for k in ("episodes", "policy", "seed", "num_envs")}


def find_runs(root: Path) -> list[Path]:
    """Every finished training run at or below ``root``: a directory holding a model and its config."""
    if not root.is_dir():
        raise ConfigError(f"config key 'run' = '{root}' is invalid: allowed a directory holding training runs")
    runs = sorted(p.parent for p in root.glob(f"**/{rundir.MODEL}") if (p.parent / rundir.CONFIG).is_file())
    if not runs:
        raise ConfigError(f"config key 'run' = '{root}' holds no trained run (a directory with {rundir.MODEL} "
                          f"and {rundir.CONFIG}); train one with: python -m cogmodel.train")
    return runs


def identity(cfg: DictConfig, run_dir: Path) -> dict:
    """The columns that name a run in every row: its directory, seed, cog parameters, A's mix."""
    return {"run": str(run_dir), "seed": cfg.seed,
            **{f"cog.{k}": v for k, v in cfg.cog.items()},
            **{f"env.partner_mix.{k}": v for k, v in cfg.env.partner_mix.items()}}


def evaluate_run(run_dir: Path, settings: dict) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(steps, episodes) of the trained agent in ``run_dir`` at ``settings``."""
    agent, cfg = rundir.load_agent(run_dir)
    steps, episodes = evaluation_tables(agent, parse_run(cfg), settings["episodes"], settings["seed"],
                                        settings["num_envs"], greedy=settings["policy"] == "greedy")
    ident = pd.DataFrame([identity(cfg, run_dir)])
    return tuple(ident.merge(t, how="cross") for t in (steps, episodes))


def evaluate(runs: list[Path], settings: dict, replace: bool = False) -> list[Path]:
    """Evaluate each of ``runs`` not yet evaluated at ``settings``; returns those evaluated.
    A run evaluated before with other settings is refused (before any work) unless ``replace``."""
    todo = []
    for run_dir in runs:
        done = run_dir / SETTINGS
        if done.is_file():
            before = json.loads(done.read_text())
            if before == settings:
                continue
            if not replace:
                raise ConfigError(f"{run_dir} was evaluated with {before}, not {settings}: pass replace=true "
                                  f"to replace its {STEPS} and {EPISODES}")
        todo.append(run_dir)
    for run_dir in todo:
        steps, episodes = evaluate_run(run_dir, settings)
        rundir.write_table(steps, run_dir / STEPS)
        rundir.write_table(episodes, run_dir / EPISODES)
        rundir.write_json(settings, run_dir / SETTINGS)  # last: it marks the evaluation complete
        print(f"evaluated {run_dir}: mean return {episodes['return'].mean():.3f} over {len(episodes)} episodes")
    return todo


@hydra.main(config_path="../../conf", config_name="evaluate", version_base="1.3")
def main(cfg: DictConfig) -> None:
    settings = settings_of(cfg)
    torch.set_num_threads(cfg.threads)
    evaluated = evaluate(find_runs(Path(cfg.run)), settings, cfg.replace)
    print(json.dumps({"evaluated": [str(p) for p in evaluated]}))


if __name__ == "__main__":
    main()
