"""The simulator: a trained run played at a point. An amortized run (trained over a prior and
told its parameters) is read at any point of its prior without training; a run trained at one
point (a specialist) plays its own. Each plays in the evaluation's schema
(cogmodel/evaluate/records.py), on games seeded from a given seed on.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pandas as pd
from omegaconf import DictConfig

from cogmodel import rundir
from cogmodel.agent.load import load_agent, run_config
from cogmodel.agent.model import Agent
from cogmodel.config import parse, parse_run
from cogmodel.evaluate.records import evaluation_tables
from cogmodel.evaluate.runs import check_point
from cogmodel.infer.box import point_of, prior_keys
from cogmodel.prior import PRIOR_PARAMS, fixed_values
from cogmodel.schema import ConfigError
from cogmodel.schema import path as checked_path

AMORTIZED = (
    "an amortized run (python -m cogmodel.train experiment=amortized): a directory with model.pt and "
    "config.yaml, trained over a prior and told its parameters (agent.conditioned)"
)


def trained_run(path: Any, key: str, amortized: bool = False) -> tuple[Path, DictConfig]:
    """A finished training run's directory and saved config (``amortized``: of a run trained
    over a prior and told its parameters), refused naming ``key``."""
    checked_path(path, key, "the directory of a trained run" + (f" ({AMORTIZED})" if amortized else ""))
    run_dir = Path(path)
    if not (run_dir / rundir.MODEL).is_file():
        raise ConfigError(
            f"config key '{key}' = '{path}' is invalid: it holds no {rundir.MODEL} (no trained run "
            f"there); allowed the directory of a trained run"
        )
    try:
        cfg, run = run_config(run_dir)
        if amortized and (run.prior is None or not run.agent.conditioned):
            why = (
                "trained at one point (no prior)"
                if run.prior is None
                else "not told its parameters (agent.conditioned false)"
            )
            raise ConfigError(f"that run was {why}; allowed {AMORTIZED}")
        load_agent(run_dir)  # the network loads: its errors now, not in the first trial
    except ConfigError as error:
        raise ConfigError(f"config key '{key}' = '{path}' is invalid: {error}") from None
    return run_dir, cfg


def amortized_agent(path: Any, key: str = "fit.agent") -> tuple[Path, DictConfig]:
    """``fit.agent`` (or ``key``): the run directory and saved config of an amortized run."""
    return trained_run(path, key, amortized=True)


def amortized_point(agent_dir: Path, params: dict[str, Any], key: str) -> DictConfig:
    """The agent's config at a point given as search keys (``fit.truth``, a specialist's point)."""
    keys = prior_keys(run_config(agent_dir)[1])
    bad = [k for k, v in params.items() if k not in keys or isinstance(v, bool) or not isinstance(v, (int, float))]
    if bad:
        raise ConfigError(f"config key '{key}' = {params!r} is invalid: allowed numbers for some of {sorted(keys)}")
    try:
        return config_at(agent_dir, params)
    except ConfigError as error:
        raise ConfigError(f"config key '{key}' = {params!r} is invalid: {error}") from None


def specialist_truth(cfg: DictConfig, space: dict) -> dict[str, float]:
    """A specialist's own point, as search keys: its ``cog`` values and its mix's stag share."""
    values = dict(zip(PRIOR_PARAMS, fixed_values(*parse(cfg))))
    return {k: values[k.removeprefix("cog.")] for k in space}


def config_at(agent_dir: Path, params: dict[str, Any]) -> DictConfig:
    """An amortized run's config at one point (search keys and values): the agent's own, moved
    there (checked in its prior)."""
    return check_point(agent_dir, point_of(params))


def play(agent: Agent, cfg: DictConfig, episodes: int, seed: int) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(per-step, per-episode records) of ``episodes`` episodes of ``agent``'s sampled policy at
    ``cfg``, in games seeded ``seed + i``."""
    run = parse_run(cfg)
    return evaluation_tables(agent, run, episodes, seed, run.train.num_envs)


def play_at(agent: Agent, agent_dir: Path, point: dict[str, float], episodes: int, seed: int) -> pd.DataFrame:
    """Per-step records of ``episodes`` episodes of the amortized agent of ``agent_dir`` at
    ``point`` (search keys), games seeded ``seed + i``, in the evaluation's schema."""
    return play(agent, config_at(agent_dir, point), episodes, seed)[0]
