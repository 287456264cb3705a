"""A fit's target behaviour and the records compared with it.

The target is the given file of records or directory of ``eval_steps.parquet`` files (a
participant's play sessions; cogmodel/infer/target.py's ``read_target``), or for a parameter
recovery the play at ``fit.truth`` of an agent trained there (an amortized fit: of its agent, on
boards no trial plays), generated once under a lock so that workers starting together share it.
A model's records are those of its sampled policy on the fit's evaluation boards
(cogmodel/infer/simulator.py plays them).
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd
from omegaconf import DictConfig

from cogmodel import rundir
from cogmodel.agent.load import load_agent
from cogmodel.agent.model import Agent
from cogmodel.fit.space import Compose, at_point
from cogmodel.fit.spec import AmortizedFit, DiscrepancyFit, FitSpec, TrainedFit, trial_config
from cogmodel.infer.simulator import play
from cogmodel.infer.target import locked_target
from cogmodel.train.loop import train


def target_seed(spec: FitSpec) -> int:
    """The first game seed of a generated amortized target: past every game the trials play
    (seeded ``eval_seed`` + i, i < eval_episodes), so no trial shares a board or a draw with it."""
    return spec.eval_seed + spec.eval_episodes


def model_records(agent: Agent, cfg: DictConfig, spec: FitSpec, episodes: int):
    """(steps, episodes) of ``agent`` on the fit's evaluation boards, sampled policy."""
    return play(agent, cfg, episodes, spec.eval_seed)


def ensure_target(spec: TrainedFit | AmortizedFit, fit_dir: Path, compose: Compose) -> Path:
    """The target records: the given file or directory, or (recovery) the records of an agent trained at
    ``truth`` (an amortized fit: of its agent at ``truth``, on boards no trial plays,
    :func:`target_seed`), generated once under a lock so workers starting together share it."""
    if spec.target is not None:
        return spec.target

    def make() -> pd.DataFrame:
        if spec.amortized:
            agent = load_agent(spec.agent)[0]
            return target_records(agent, trial_config(spec, spec.truth), spec)
        cfg = compose(at_point(spec.overrides, spec.truth))
        truth_dir = fit_dir / "truth"
        if not (truth_dir / rundir.SUMMARY).is_file():
            cfg.train.resume = (truth_dir / rundir.CHECKPOINT).is_file()  # a killed fit goes on where it stopped
            train(cfg, truth_dir)
        agent, _ = load_agent(truth_dir)
        return model_records(agent, cfg, spec, spec.target_episodes)[0]

    return locked_target(fit_dir, make)


def target_records(agent: Agent, cfg: DictConfig, spec: DiscrepancyFit) -> pd.DataFrame:
    """A generated target of an amortized recovery (``agent`` the amortized one, or a
    specialist at its own point): per-step records of ``fit.target_episodes`` episodes at
    ``cfg``'s point, from :func:`target_seed` on."""
    return play(agent, cfg, spec.target_episodes, target_seed(spec))[0]
