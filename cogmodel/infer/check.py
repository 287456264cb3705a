"""The infer app's check (conf/infer.yaml), run by the Hydra callback before Hydra writes
anything (cogmodel/callback.py)."""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any

from cogmodel.agent.load import run_config
from cogmodel.fit.spec import check_target_game
from cogmodel.infer.spec import STEPS, parse_infer
from cogmodel.schema import ConfigError, bad, require_top


def check_infer(cfg: Any, run_dir: Path | None = None):
    """conf/infer.yaml: ``infer`` chosen and every key of it (cogmodel/infer/spec.py), the step,
    and what the step reads: a target for ``posterior``, a recovery fit's directory for ``recovery``."""
    require_top(cfg, ("infer", "step", "target", "recovery", "progress"))
    if cfg["infer"] is None:
        names = sorted(
            p.name.removesuffix(".yaml")
            for p in resources.files("cogmodel.sweeps").joinpath("infer").iterdir()
            if p.name.endswith(".yaml")
        )
        raise ConfigError(
            f"config key 'infer' = None is invalid: choose an inference with +infer=<name>, one of {names}"
        )
    step = cfg["step"]
    if step not in STEPS:
        raise bad("step", step, f"one of {list(STEPS)}")
    if not isinstance(cfg["progress"], bool):
        raise bad("progress", cfg["progress"], "true or false")
    spec = parse_infer(cfg["infer"])
    for key, needed in (("target", "posterior"), ("recovery", "recovery")):
        if (cfg[key] is not None) != (step == needed):
            raise bad(key, cfg[key], f"a path with step={needed}, and null otherwise")
    if step == "posterior":  # the target's files (fit.discrepancy.target_files) and their game
        check_target_game(
            cfg["target"], run_config(spec.agent)[1].env, spec.space, f"infer.agent ({spec.agent})", "target"
        )
    if step == "recovery" and not (Path(cfg["recovery"]) / "recovery.csv").is_file():
        raise bad(
            "recovery",
            cfg["recovery"],
            "the directory of a finished +fit=amortized_recovery fit (with its recovery.csv)",
        )
    return spec
