"""The infer app's check (conf/infer.yaml), run by the Hydra callback before Hydra writes
anything (cogmodel/callback.py): the inference's keys, the step's, and everything the step reads
in the inference's directory and outside it, so that no step is refused once it has started."""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import pandas as pd

from cogmodel import rundir
from cogmodel.agent.load import run_config
from cogmodel.infer.spec import STEPS, InferSpec, parse_infer
from cogmodel.infer.target import check_target_game
from cogmodel.schema import ConfigError, bad, path, require_top

TARGET = (
    "per-step records in the evaluation's schema: a .parquet or .csv file, or a directory of eval_steps.parquet files"
)
RECOVERY = "the directory of a finished +fit=amortized_recovery fit (with its recovery.csv)"


@dataclass(frozen=True)
class InferChecked:
    """What the check read, for the step to take instead of reading it again."""

    spec: InferSpec
    estimator: Any = None  # posterior, calibrate, recovery: the trained estimator, loaded
    features: pd.DataFrame | None = None  # posterior: the target's episodes' features
    recovery: pd.DataFrame | None = None  # recovery: the fit's recovery.csv, its rows of the space's keys


def check_infer(cfg: Any, run_dir: Path | None = None) -> InferChecked:
    """conf/infer.yaml: ``infer`` chosen and every key of it (cogmodel/infer/spec.py), the step,
    and, given the inference's directory ``run_dir``, what the step reads (:func:`check_step`)."""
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
    if step == "posterior":
        path(cfg["target"], "target", f"a non-empty path: {TARGET}")
    if step == "recovery":
        path(cfg["recovery"], "recovery", f"a non-empty path: {RECOVERY}")
        if not (Path(cfg["recovery"]) / "recovery.csv").is_file():
            raise bad("recovery", cfg["recovery"], RECOVERY)
    return check_step(spec, cfg, run_dir)


def check_step(spec: InferSpec, cfg: Any, root: Path | None) -> InferChecked:
    """What step ``cfg.step`` reads, checked in the inference's directory ``root`` (None: only
    what lies outside it) and read where the step needs it: simulate's saved settings; train's
    simulations, every file readable, and no estimator there yet; the estimator of every later
    step; discrepancy's ledger; the measured discrepancy where posterior, calibrate and recovery
    add it, and where ledger leaves its points out; posterior's target, read into features;
    recovery's fit."""
    from cogmodel.infer.calibrate import check_heldout
    from cogmodel.infer.discrepancy import check_measurable, read_offsets, with_discrepancy
    from cogmodel.infer.estimator import check_untrained, load_estimator
    from cogmodel.infer.posterior import target_features
    from cogmodel.infer.recovery import read_recovery
    from cogmodel.infer.simulate import SIMULATIONS, check_simulated, check_simulations

    step = cfg["step"]
    if root is not None and step == "simulate":
        check_simulations(spec, root / SIMULATIONS)
    if root is not None and step == "train":
        check_untrained(spec, root)
        check_simulated(spec, root)
    estimator = None
    if root is not None and step in ("discrepancy", "posterior", "calibrate", "recovery", "ledger"):
        estimator = load_estimator(spec, root)
    if step == "discrepancy":
        check_measurable(spec)
    if root is not None and step in ("posterior", "calibrate", "recovery"):
        estimator = with_discrepancy(estimator, spec, root)  # Delta of the ledger's specialists, where asked
    if root is not None and step == "ledger":
        read_offsets(spec, root)
    if root is not None and step == "calibrate":
        check_heldout(spec, root)
    features = fit = None
    if step == "posterior":  # the target's files (cogmodel.infer.target.target_files), their game, their features
        check_target_game(
            cfg["target"], run_config(spec.agent)[1].env, spec.space, f"infer.agent ({spec.agent})", "target"
        )
        features = target_features(spec, cfg["target"])
    if step == "recovery":
        fit = read_recovery(Path(cfg["recovery"]), spec)
    return InferChecked(spec, estimator, features, fit)


def readable_table(file: Path, key: str, value: Any, columns: list[str], again: str) -> None:
    """A Parquet file an earlier step wrote, readable and holding ``columns`` (its footer read, not
    its rows); refused as ``key = value`` that cannot go on, saying what writes it ``again``."""
    import pyarrow.parquet as pq

    try:
        names = pq.read_schema(file).names
    except Exception as error:  # truncated, empty or not Parquet: pyarrow's errors differ
        raise rundir.refused(key, value, f"{file} cannot be read ({rundir.one_line(error)}); {again}") from None
    missing = [c for c in columns if c not in names]
    if missing:
        raise rundir.refused(key, value, f"{file} lacks columns {missing}; {again}")
