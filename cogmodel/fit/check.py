"""The fit app's check (conf/fit.yaml), run by the Hydra callback before Hydra writes anything
(cogmodel/callback.py)."""

from __future__ import annotations

from collections.abc import Callable
from importlib import resources
from pathlib import Path
from typing import Any

import hydra
from omegaconf import DictConfig

from cogmodel.agent.load import run_config
from cogmodel.config import parse_run
from cogmodel.fit.space import at_point
from cogmodel.fit.spec import AmortizedRecovery, FitSpec, TrainedFit
from cogmodel.fit.storage import check_study
from cogmodel.memory import check_evaluation_memory, check_memory, memory_needed
from cogmodel.schema import ConfigError, require_top


def check_fit(cfg: Any, compose: Callable[[list[str]], DictConfig] | None = None, run_dir: Path | None = None):
    """conf/fit.yaml: ``fit`` chosen, and every key of it (cogmodel/fit/spec.py's FitSpec, which
    composes and checks the trials' configs with ``compose``, by default Hydra's); given the fit
    directory ``run_dir``, a study already in its journal must have the fit's direction
    (fit.storage.check_study)."""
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
    if run_dir is not None and not isinstance(spec, AmortizedRecovery):  # a recovery's studies are its own
        check_study(spec, run_dir)
    if spec.amortized:  # an amortized fit plays its agent's game: the evaluation's memory
        run = run_config(spec.agent)[1]
        check_evaluation_memory(
            run,
            max(spec.eval_episodes, spec.target_episodes),
            run.train.num_envs,
            "fit.eval_episodes, fit.target_episodes",
        )
        return spec
    points = [spec.overrides] + (
        [at_point(spec.overrides, spec.truth)] if isinstance(spec, TrainedFit) and spec.truth else []
    )
    for overrides in points:  # the trials' common config and the truth's
        check_memory(memory_needed(parse_run(compose(overrides))))
    return spec
