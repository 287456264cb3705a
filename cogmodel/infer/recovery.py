"""A fit's recovery, inferred again: the truths and specialists of a ``+fit=amortized_recovery``
fit directory (each ``truths/<i>/`` or ``specialists/<i>/`` holding its ``target_steps.parquet``,
and ``recovery.csv`` the true values and the fit's intervals), each target's posterior, and one
table of both methods side by side.

Writes into the estimator's ``recovery/<fit directory's name>/``: ``recovery.csv`` (one row per
truth, parameter and method) and ``recovery.json`` (per method, source and parameter: the
coverage of its intervals, the median interval width as a share of the prior's range, the median
absolute error as a share of it; the wall time per target; and, per source, the median squared
Mahalanobis distance of the targets' mean features from the simulator's at their truths, which is
about the number of features for the agent's own play and grows with the amortization gap).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from cogmodel import rundir
from cogmodel.agent.load import run_config
from cogmodel.infer.estimator import columns, estimator_dir, features_matrix, load_estimator, partners_of
from cogmodel.infer.features import episode_features
from cogmodel.infer.posterior import grid_posterior, interval
from cogmodel.infer.spec import InferSpec
from cogmodel.infer.target import TARGET_STEPS
from cogmodel.schema import ConfigError

# The columns of a recovery fit's recovery.csv that the comparison reads (cogmodel/fit/recovery.py).
RECOVERY_COLUMNS = ("truth", "parameter", "true", "recovered", "interval_low", "interval_high")


def read_recovery(fit_dir: Path, spec: InferSpec) -> pd.DataFrame:
    """The fit's ``recovery.csv``, checked to be a recovery over the inference's parameters, and
    every truth's target there."""
    from cogmodel.infer.check import readable_table

    path = fit_dir / "recovery.csv"
    if not path.is_file():
        raise ConfigError(
            f"config key 'recovery' = '{fit_dir}' is invalid: it holds no recovery.csv; allowed the "
            f"directory of a finished +fit=amortized_recovery fit"
        )
    try:
        table = pd.read_csv(path)
    except Exception as error:  # empty, truncated or not CSV: pandas' errors differ
        raise ConfigError(
            f"config key 'recovery' = '{fit_dir}' is invalid: {path} cannot be read as CSV "
            f"({type(error).__name__}: {str(error)[:200]}); allowed the directory of a finished "
            f"+fit=amortized_recovery fit"
        ) from None
    lacking = [c for c in RECOVERY_COLUMNS if c not in table.columns]
    if lacking:
        raise ConfigError(
            f"config key 'recovery' = '{fit_dir}' is invalid: {path} lacks columns {lacking}; allowed the "
            f"directory of a finished +fit=amortized_recovery fit"
        )
    missing = sorted(set(spec.space) - set(table["parameter"]))
    if missing:
        raise ConfigError(
            f"config key 'recovery' = '{fit_dir}' is invalid: its recovery fits no {missing}; allowed a "
            f"recovery over the inference's parameters {list(spec.space)}"
        )
    table = table[table["parameter"].isin(list(spec.space))]
    for truth_dir in sorted(set(table["truth"])):
        target = fit_dir / str(truth_dir) / TARGET_STEPS
        if not target.is_file():
            raise ConfigError(f"config key 'recovery' = '{fit_dir}' is invalid: {target} is missing")
        readable_table(target, "recovery", str(fit_dir), [], "allowed the files of a finished fit")
    return table


def recover(spec: InferSpec, root: Path, fit_dir: Path, estimator=None, fit: pd.DataFrame | None = None) -> dict:
    """Infer each truth of the fit in ``fit_dir`` (its ``recovery.csv`` read already as ``fit``, or
    read here) by the trained estimator (``estimator``, loaded already, or loaded here) and compare
    with the fit's own intervals."""
    fit = fit if fit is not None else read_recovery(fit_dir, spec)
    estimator = estimator if estimator is not None else load_estimator(spec, root)
    env = run_config(spec.agent)[1].env
    partners = partners_of(spec)
    names = columns(spec)
    rows = []
    walls = []
    for truth_dir, g in fit.groupby("truth", sort=True):
        target = fit_dir / truth_dir / TARGET_STEPS
        if not target.is_file():
            raise ConfigError(f"config key 'recovery' = '{fit_dir}' is invalid: {target} is missing")
        start = time.perf_counter()
        features = episode_features(rundir.read_table(target), env, partners, "recovery")
        x = features_matrix(features, names)
        samples = grid_posterior(estimator, spec, x, seed=0)
        walls.append(time.perf_counter() - start)
        true = torch.tensor([[float(g[g.parameter == k]["true"].iloc[0]) for k in spec.space]])
        # How far the target's behaviour lies from the simulator's at the truth, in its own noise.
        gap = float(estimator.distance(true, x)[0]) if hasattr(estimator, "distance") else float("nan")
        lo, hi = interval(samples, spec.posterior.level)
        median = np.median(samples, 0)
        source = "agent" if str(truth_dir).startswith("truths") else "specialist"
        for k, key in enumerate(spec.space):
            r = g[g.parameter == key].iloc[0]
            common = dict(truth=truth_dir, source=source, parameter=key, true=float(r["true"]), distance=gap)
            rows.append(
                dict(
                    **common,
                    method="fit",
                    estimate=float(r["recovered"]),
                    low=float(r["interval_low"]),
                    high=float(r["interval_high"]),
                )
            )
            rows.append(dict(**common, method="infer", estimate=float(median[k]), low=float(lo[k]), high=float(hi[k])))
    table = pd.DataFrame(rows)
    span = table["parameter"].map({k: d.high - d.low for k, d in spec.space.items()})
    table["covered"] = (table["low"] <= table["true"]) & (table["true"] <= table["high"])
    table["width"] = (table["high"] - table["low"]) / span
    table["range_error"] = (table["estimate"] - table["true"]).abs() / span
    out = estimator_dir(spec, root) / "recovery" / fit_dir.resolve().name
    out.mkdir(parents=True, exist_ok=True)
    rundir.write_csv(table, out / "recovery.csv")
    summary = {
        "fit": str(fit_dir),
        "level": spec.posterior.level,
        "features": len(names),
        "infer_wall_s_per_target": float(np.median(walls)),
        "distance": {s: float(g["distance"].median()) for s, g in table.drop_duplicates("truth").groupby("source")},
        "methods": {},
    }
    for (method, source, key), g in table.groupby(["method", "source", "parameter"], sort=True):
        summary["methods"].setdefault(method, {}).setdefault(source, {})[key] = {
            "truths": len(g),
            "coverage": float(g["covered"].mean()),
            "median_width": float(g["width"].median()),
            "median_range_error": float(g["range_error"].median()),
        }
    rundir.write_json(summary, out / "recovery.json")
    return summary
