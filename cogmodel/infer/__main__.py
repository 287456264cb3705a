"""``python -m cogmodel.infer +infer=<name> step=<step> [overrides]``: simulation-based inference
of the eyes' parameters with an amortized agent as the simulator (conf/infer.yaml lists the
steps; docs/inference.md). Every key is checked before any work, and each step writes into
``infer/<infer.name>/``."""

from __future__ import annotations

import json
from pathlib import Path

import hydra
import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from cogmodel.agent.load import run_config
from cogmodel.checked import once
from cogmodel.infer.calibrate import calibrate
from cogmodel.infer.check import check_infer, check_step
from cogmodel.infer.discrepancy import gate_line, leave_one_point_out, measure
from cogmodel.infer.estimator import train_estimator
from cogmodel.infer.posterior import target_posterior
from cogmodel.infer.recovery import recover
from cogmodel.infer.simulate import simulate


@hydra.main(config_path="pkg://cogmodel.conf", config_name="infer", version_base="1.3")
def main(cfg: DictConfig) -> None:
    root = Path(HydraConfig.get().runtime.output_dir)
    # Checked before Hydra wrote anything (cogmodel/callback.py): the spec and what the step reads,
    # taken; a multirun job's directory is checked again at its start (check_step).
    checked = once("infer", cfg, lambda: check_infer(cfg, root), lambda c: check_step(c.spec, cfg, root))
    spec = checked.spec
    torch.set_num_threads(run_config(spec.agent)[1].train.threads)
    step, progress = cfg.step, bool(cfg.progress)
    if step == "simulate":
        print(f"simulations in {simulate(spec, root, progress)}")
    elif step == "train":
        train_estimator(spec, cfg.infer, root, progress)
    elif step == "discrepancy":
        print(f"discrepancy in {measure(spec, root, checked.estimator)}")
    elif step == "posterior":
        out, summary = target_posterior(spec, root, cfg.target, estimator=checked.estimator, features=checked.features)
        print(f"posterior in {out}")
        print(gate_line(summary["gate"]))
        print(json.dumps(summary))
    elif step == "calibrate":
        print(json.dumps(calibrate(spec, root, progress, checked.estimator)))
    elif step == "ledger":
        print(json.dumps(leave_one_point_out(spec, root, checked.estimator, progress)))
    else:
        print(json.dumps(recover(spec, root, Path(cfg.recovery), checked.estimator, checked.recovery)))


if __name__ == "__main__":
    main()
