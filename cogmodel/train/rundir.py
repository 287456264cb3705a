"""A training run's directory: what it holds, refusing to overwrite it, and atomic writes.

Layout (every file written whole to a temporary name, then renamed, so a crash never leaves a
half-written file behind)::

    config.yaml        the composed config, resolved
    references.json    the reference policies' evaluation at this config (once per run)
    metrics.parquet    one row per update
    eval.parquet       one row per evaluation and policy mode (greedy, sampled)
    checkpoint.pt      everything needed to go on: network, optimiser, games, memories, RNG
    model.pt           the final network's weights with its config
    summary.json       the final figures; its presence marks a finished run
    tb/                TensorBoard event files (train.tensorboard; cogmodel/train/scalars.py)
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import pandas as pd
import torch
from omegaconf import DictConfig, OmegaConf

from cogmodel.agent.model import Agent
from cogmodel.config import ConfigError, parse_run

CONFIG, REFERENCES, METRICS, EVAL = "config.yaml", "references.json", "metrics.parquet", "eval.parquet"
CHECKPOINT, MODEL, SUMMARY = "checkpoint.pt", "model.pt", "summary.json"
RESULTS = (METRICS, EVAL, CHECKPOINT, MODEL, SUMMARY)
# Keys that do not change what a run computes, so a resumed run may set them differently.
FREE_KEYS = ("resume", "progress", "tensorboard")


def _atomic(path: Path, write) -> None:
    tmp = path.with_name(path.name + ".tmp")
    write(tmp)
    os.replace(tmp, path)


def save(obj: Any, path: Path) -> None:
    """``torch.save`` to ``path`` atomically."""
    _atomic(path, lambda tmp: torch.save(obj, tmp))


def write_json(obj: Any, path: Path) -> None:
    _atomic(path, lambda tmp: tmp.write_text(json.dumps(obj, indent=2)))


def write_table(rows: list[dict[str, Any]], path: Path) -> None:
    """Rows as a Parquet table, atomically."""
    _atomic(path, lambda tmp: pd.DataFrame(rows).to_parquet(tmp, index=False))


def write_csv(table: pd.DataFrame, path: Path) -> None:
    """A table as CSV, atomically (for people and spreadsheets)."""
    _atomic(path, lambda tmp: table.to_csv(tmp, index=False))


def _comparable(cfg: dict) -> dict:
    cfg = json.loads(json.dumps(cfg))
    for key in FREE_KEYS:
        cfg.get("train", {}).pop(key, None)
    return cfg


def _differences(a: Any, b: Any, prefix: str = "") -> list[str]:
    if isinstance(a, dict) and isinstance(b, dict):
        return [d for k in sorted(set(a) | set(b), key=str)
                for d in _differences(a.get(k), b.get(k), f"{prefix}{k}.")]
    return [] if a == b else [f"{prefix[:-1]}: saved {a!r}, now {b!r}"]


def prepare(run_dir: Path, cfg: dict, resume: bool) -> dict | None:
    """Make ``run_dir`` ready for a run of ``cfg`` (a plain, resolved config) and return the
    checkpoint to go on from, or None for a fresh start.

    A directory holding results is refused unless ``resume``; a resumed run must have the saved
    config, but for ``train.resume``, ``train.progress`` and ``train.tensorboard``. Resuming a
    directory with no checkpoint yet (a run that crashed before its first one) starts afresh.
    """
    run_dir.mkdir(parents=True, exist_ok=True)
    found = [name for name in RESULTS if (run_dir / name).exists()]
    if found and not resume:
        raise FileExistsError(f"{run_dir} already holds results ({', '.join(found)}): choose another "
                              f"hydra.run.dir, or set train.resume=true to continue its last checkpoint")
    if resume and (run_dir / SUMMARY).exists():
        raise FileExistsError(f"{run_dir} holds a finished run ({SUMMARY}): there is nothing to resume")
    if resume and (run_dir / CONFIG).exists():
        saved = OmegaConf.to_container(OmegaConf.load(run_dir / CONFIG), resolve=True)
        diff = _differences(_comparable(saved), _comparable(cfg))
        if diff:
            raise ConfigError(f"config key(s) differ from the run being resumed in {run_dir}: "
                              + "; ".join(diff))
    checkpoint = None
    if resume and (run_dir / CHECKPOINT).exists():
        checkpoint = torch.load(run_dir / CHECKPOINT, weights_only=False)
    _atomic(run_dir / CONFIG, lambda tmp: OmegaConf.save(OmegaConf.create(cfg), tmp))
    return checkpoint


def load_agent(run_dir: Path) -> tuple[Agent, DictConfig]:
    """The final network of a finished run in ``run_dir``, with the run's composed config."""
    cfg = OmegaConf.load(run_dir / CONFIG)
    run = parse_run(cfg)
    agent = Agent(run.env, run.cog, run.agent)
    agent.load_state_dict(torch.load(run_dir / MODEL, weights_only=True)["agent"])
    return agent, cfg
