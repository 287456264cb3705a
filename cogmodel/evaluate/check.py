"""The evaluate app's check (conf/evaluate.yaml), run by the Hydra callback before Hydra writes
anything (cogmodel/callback.py)."""

from __future__ import annotations

from dataclasses import fields
from pathlib import Path
from typing import Any

from cogmodel.config import parse_run
from cogmodel.evaluate.runs import check_point, settings_of, to_evaluate, trained_runs
from cogmodel.memory import check_evaluation_memory, threads_of
from cogmodel.prior import parse_point
from cogmodel.schema import path, require_top
from cogmodel.settings import PlayConfig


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
    path(root, "run", "a directory holding training runs (run=runs/train/<date_time>, or a directory above runs)")
    for run in to_evaluate(trained_runs(Path(root)), settings, cfg["replace"], point, root):
        check_evaluation_memory(
            parse_run(check_point(run, point)), settings["episodes"], settings["num_envs"], "episodes"
        )
    return settings
