"""The train app's check (conf/train.yaml), run by the Hydra callback before Hydra writes
anything (cogmodel/callback.py)."""

from __future__ import annotations

from dataclasses import fields
from pathlib import Path
from typing import Any

from omegaconf import OmegaConf

from cogmodel import rundir
from cogmodel.agent.load import initial_weights
from cogmodel.config import RunConfig, parse_run
from cogmodel.memory import check_memory, memory_needed, threads_of
from cogmodel.schema import require_top


def check_train(cfg: Any, run_dir: Path | None = None) -> RunConfig:
    """conf/train.yaml: the run's config (config.parse_run), its threads and its memory; then,
    given the ``run_dir`` it will train in, whether it may go on there (rundir.check_run:
    results never overwritten, a resume at its saved config from a readable checkpoint)."""
    # The defaults list's ``prior: null`` leaves the key out of the composed config.
    require_top(cfg, tuple(f.name for f in fields(RunConfig)), optional=("prior",))
    run = parse_run(cfg)
    threads_of(cfg, "train.threads")
    check_memory(memory_needed(run))
    if run.train.init is not None:  # the network to start from loads as this run's
        initial_weights(run)
    if run_dir is not None:
        plain = OmegaConf.to_container(cfg, resolve=True)
        plain.pop("hydra", None)
        rundir.check_run(run_dir, plain, run.train.resume)
    return run
