"""``python -m cogmodel.evaluate run=<dir> [overrides]``: every trained run under ``run`` plays
``episodes`` evaluation episodes, written into its run directory (conf/evaluate.yaml;
cogmodel/evaluate/runs.py says what and how). ``cog.<name>=`` and ``p_stag=`` evaluate a run
trained over a prior (``experiment=amortized``) at another point of it."""

from __future__ import annotations

import json
from pathlib import Path

import hydra
import torch
from omegaconf import DictConfig

from cogmodel.apps import check_evaluate
from cogmodel.config import parse_point
from cogmodel.device import resolve_device
from cogmodel.evaluate.runs import evaluate_runs, trained_runs


@hydra.main(config_path="pkg://cogmodel.conf", config_name="evaluate", version_base="1.3")
def main(cfg: DictConfig) -> None:
    settings = check_evaluate(cfg)  # also checked before Hydra wrote anything
    torch.set_num_threads(cfg.threads)
    device = resolve_device(cfg.device, "device")
    evaluated = evaluate_runs(trained_runs(Path(cfg.run)), settings, cfg.replace, parse_point(cfg), device)
    print(json.dumps({"evaluated": [str(p) for p in evaluated]}))


if __name__ == "__main__":
    main()
