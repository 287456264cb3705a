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

from cogmodel.checked import once
from cogmodel.device import resolve_device
from cogmodel.evaluate.check import check_evaluate
from cogmodel.evaluate.runs import evaluate_runs, trained_runs
from cogmodel.prior import parse_point


@hydra.main(config_path="pkg://cogmodel.conf", config_name="evaluate", version_base="1.3")
def main(cfg: DictConfig) -> None:
    # Checked before Hydra wrote anything (cogmodel/callback.py): its settings taken, not checked
    # again; evaluate_runs checks each run again as it starts (to_evaluate).
    settings = once("evaluate", cfg, lambda: check_evaluate(cfg))
    torch.set_num_threads(cfg.threads)
    device = resolve_device(cfg.device, "device")
    evaluated = evaluate_runs(trained_runs(Path(cfg.run)), settings, cfg.replace, parse_point(cfg), device)
    print(json.dumps({"evaluated": [str(p) for p in evaluated]}))


if __name__ == "__main__":
    main()
