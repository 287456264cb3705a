"""A finished run's network and config, read back from its run directory (cogmodel/rundir.py)."""

from __future__ import annotations

from pathlib import Path

import torch
from omegaconf import DictConfig

from cogmodel import rundir
from cogmodel.agent.model import Agent
from cogmodel.config import RunConfig, parse_run
from cogmodel.schema import ConfigError


def load_agent(run_dir: Path) -> tuple[Agent, DictConfig]:
    """The final network of a finished run in ``run_dir``, with the run's composed config."""
    cfg, run = run_config(run_dir)
    agent = Agent(run.env, run.cog, run.agent, run.prior)
    path = run_dir / rundir.MODEL
    try:
        agent.load_state_dict(torch.load(path, weights_only=True)["agent"])
    except Exception as error:  # truncated, foreign or of another network: name the file, whatever torch says
        raise ConfigError(
            f"{path} cannot be loaded as this run's network ({rundir.one_line(error)}): it is "
            f"truncated or not this run's; train the run again"
        ) from None
    return agent, cfg


def run_config(run_dir: Path) -> tuple[DictConfig, RunConfig]:
    """A run directory's saved config, composed and checked; a file that is not a run's config
    is refused, naming it."""
    path = run_dir / rundir.CONFIG
    try:
        cfg = rundir.read_config(path)
    except Exception as error:
        raise ConfigError(f"{path} is not a YAML config ({rundir.one_line(error)})") from None
    if not isinstance(cfg, DictConfig):
        raise ConfigError(f"{path} holds {type(cfg).__name__}, not a training run's config (a mapping)")
    try:
        return cfg, parse_run(cfg)
    except (ConfigError, KeyError, TypeError) as error:
        raise ConfigError(f"{path} is not a training run's config: {' '.join(str(error).split())}") from None
