"""``python -m cogmodel.fit +fit=<name> [overrides]``: an Optuna search over a run's config.

A fit (sweeps/fit/<name>.yaml) searches ``cog.*``, ``train.*`` and ``agent.*`` keys for the
least discrepancy to target behaviour (``fit.objective=discrepancy``: fitting cognitive
parameters) or the greatest mean return (``fit.objective=return``: tuning the PPO recipe,
``+fit=recipe``). Runs trials of the fit's study until it holds ``fit.n_trials``
finished ones, then writes into the fit directory (``fits/<study>/``) ``trials.csv``,
``best.json``, ``history.png``, ``importance.png`` and, for a recovery, ``recovery.csv`` and
``recovery.png``. Start it again in more processes, or on other machines with
``fit.storage=<RDB URL>``, to add workers to the same study; start it again after a kill to go
on: finished trials are kept, a killed trial is run again from its last checkpoint.

With ``fit.agent=<amortized run>`` (``+fit=amortized``) a trial trains nothing: it evaluates
that agent at the trial's point of its prior. ``+fit=amortized_recovery`` fits many truths drawn
from the prior that way, one study each (cogmodel/fit/recovery.py). A discrepancy fit's
``best.json`` also holds a bootstrap interval of each parameter (cogmodel/fit/bootstrap.py).
"""

from __future__ import annotations

import json
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from cogmodel.checked import once
from cogmodel.fit.check import check_fit
from cogmodel.fit.recovery import run_recovery
from cogmodel.fit.report import write_report
from cogmodel.fit.spec import AmortizedRecovery
from cogmodel.fit.worker import run_worker


def compose_train(overrides: list[str]) -> DictConfig:
    """A trial's config: conf/train.yaml composed with Hydra's compose API."""
    return hydra.compose(config_name="train", overrides=overrides)


@hydra.main(config_path="pkg://cogmodel.conf", config_name="fit", version_base="1.3")
def main(cfg: DictConfig) -> float | None:
    # Every error before any training: checked before Hydra wrote anything (cogmodel/callback.py),
    # its spec taken, so the trials' grid is composed once.
    spec = once("fit", cfg, lambda: check_fit(cfg, compose_train))
    fit_dir = Path(HydraConfig.get().runtime.output_dir)
    if isinstance(spec, AmortizedRecovery):  # an amortized recovery: one fit per truth, then their summary
        summary = run_recovery(spec, fit_dir, compose_train)
        print(f"fit in {fit_dir}")
        print(json.dumps(summary))
        return None
    study = run_worker(spec, fit_dir, compose_train)
    best = write_report(study, spec, fit_dir)
    print(f"fit in {fit_dir}")
    print(json.dumps(best))
    return best["best"][spec.objective] if best["best"] else None


if __name__ == "__main__":
    main()
