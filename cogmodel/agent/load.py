"""A finished run's network and config, read back from its run directory (cogmodel/rundir.py)."""

from __future__ import annotations

from pathlib import Path

import torch
from omegaconf import DictConfig

from cogmodel import rundir
from cogmodel.agent.model import Agent
from cogmodel.config import RunConfig, parse_run
from cogmodel.schema import ConfigError


def load_agent(run_dir: Path, device: torch.device | str = "cpu") -> tuple[Agent, DictConfig]:
    """The final network of a finished run in ``run_dir``, on ``device`` (whatever device it
    was trained on: model.pt holds CPU tensors), with the run's composed config."""
    cfg, run = run_config(run_dir)
    agent = Agent(run.env, run.cog, run.agent, run.prior)
    path = run_dir / rundir.MODEL
    try:
        agent.load_state_dict(torch.load(path, weights_only=True, map_location="cpu")["agent"])
    except Exception as error:  # truncated, foreign or of another network: name the file, whatever torch says
        raise ConfigError(
            f"{path} cannot be loaded as this run's network ({rundir.one_line(error)}): it is "
            f"truncated or not this run's; train the run again"
        ) from None
    return agent.to(device), cfg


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


def initial_weights(run: RunConfig) -> dict[str, torch.Tensor]:
    """The final network of ``run.train.init`` (a finished run) for ``run`` to start from, checked:
    it loads into ``run``'s network as it is (the same shapes), and a conditioned network is told
    the same parameters over the same scale (conf/prior/at_point.yaml keeps the amortized agent's).
    Refused naming the key ``train.init``."""
    value = run.train.init

    def bad(why: str) -> ConfigError:
        return ConfigError(f"config key 'train.init' = {value!r} is invalid: {why}")

    init_dir = Path(value)
    if not (init_dir / rundir.MODEL).is_file():
        raise bad(f"it holds no {rundir.MODEL}; allowed the directory of a finished training run")
    try:
        trained = run_config(init_dir)[1]
    except ConfigError as error:
        raise bad(str(error)) from None
    ours = run.prior.told_scale() if run.agent.conditioned else {}
    theirs = trained.prior.told_scale() if trained.agent.conditioned else {}
    if ours != theirs:
        raise bad(
            f"its network is told {theirs or 'nothing'}, this run's would be told {ours or 'nothing'}; allowed a "
            "run told the same parameters over the same scale (experiment=finetune from experiment=amortized)"
        )
    try:
        weights = torch.load(init_dir / rundir.MODEL, weights_only=True, map_location="cpu")["agent"]
        Agent(run.env, run.cog, run.agent, run.prior).load_state_dict(weights)
    except Exception as error:  # truncated, foreign, or a network of other shapes
        raise bad(
            f"its network does not load as this run's ({rundir.one_line(error)}); allowed a run of the same network"
        ) from None
    return weights
