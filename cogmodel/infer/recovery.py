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
from cogmodel.infer.answer import normalised_recovery, recovery_rows, recovery_table
from cogmodel.infer.estimator import answers_dir, columns, features_matrix, load_estimator, partners_of
from cogmodel.infer.features import episode_features
from cogmodel.infer.posterior import grid_posterior, interval
from cogmodel.infer.spec import InferSpec
from cogmodel.infer.target import TARGET_STEPS
from cogmodel.schema import ConfigError

# The columns of a recovery fit's recovery.csv that the comparison reads (cogmodel/infer/answer.py's table).
NEEDED = ("truth", "parameter", "true", "recovered", "interval_low", "interval_high")


def read_recovery(fit_dir: Path, spec: InferSpec) -> pd.DataFrame:
    """The fit's ``recovery.csv`` (the recovery table of cogmodel/infer/answer.py, of any
    version), checked to be a recovery over the inference's parameters, and every truth's
    target there."""
    from cogmodel.infer.check import readable_table

    path = fit_dir / "recovery.csv"
    if not path.is_file():
        raise ConfigError(
            f"config key 'recovery' = '{fit_dir}' is invalid: it holds no recovery.csv; allowed the "
            f"directory of a finished +fit=amortized_recovery fit"
        )
    try:
        read = pd.read_csv(path)
    except Exception as error:  # empty, truncated or not CSV: pandas' errors differ
        raise ConfigError(
            f"config key 'recovery' = '{fit_dir}' is invalid: {path} cannot be read as CSV "
            f"({type(error).__name__}: {str(error)[:200]}); allowed the directory of a finished "
            f"+fit=amortized_recovery fit"
        ) from None
    lacking = [c for c in NEEDED if c not in read.columns]
    if lacking:
        raise ConfigError(
            f"config key 'recovery' = '{fit_dir}' is invalid: {path} lacks columns {lacking}; allowed the "
            f"directory of a finished +fit=amortized_recovery fit"
        )
    table = normalised_recovery(read)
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
    with the fit's own intervals, both methods' rows in one recovery table."""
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
        by_key = g.drop_duplicates("parameter").set_index("parameter")
        truth = {k: float(by_key.loc[k, "true"]) for k in spec.space}
        true = torch.tensor([[truth[k] for k in spec.space]])
        # How far the target's behaviour lies from the simulator's at the truth, in its own noise.
        gap = float(estimator.distance(true, x)[0]) if hasattr(estimator, "distance") else float("nan")
        lo, hi = interval(samples, spec.posterior.level)
        median = np.median(samples, 0)
        source = by_key["source"].iloc[0]
        source = source if isinstance(source, str) else ("agent" if str(truth_dir).startswith("truths") else "")
        found = {
            k: [float(by_key.loc[k, "interval_low"]), float(by_key.loc[k, "interval_high"])]
            for k in spec.space
            if not np.isnan(by_key.loc[k, "interval_low"])
        }
        fitted = {k: float(by_key.loc[k, "recovered"]) for k in spec.space}
        posterior = dict(zip(spec.space, map(float, median)))
        found_here = {k: [float(lo[i]), float(hi[i])] for i, k in enumerate(spec.space)}
        both = (
            recovery_rows(truth_dir, source, "fit", spec.space, truth, fitted, found, distance=gap),
            recovery_rows(truth_dir, source, "infer", spec.space, truth, posterior, found_here, distance=gap),
        )
        rows += [row for pair in zip(*both) for row in pair]  # each parameter's fit, then its inference
    table = recovery_table(rows)
    out = answers_dir(spec, root, "recovery") / fit_dir.resolve().name
    out.mkdir(parents=True, exist_ok=True)
    rundir.write_csv(table, out / "recovery.csv")
    kind = np.where(table["truth"].astype(str).str.startswith("truths"), "agent", "specialist")
    table = table.assign(kind=kind)
    summary = {
        "fit": str(fit_dir),
        "level": spec.posterior.level,
        "features": len(names),
        "infer_wall_s_per_target": float(np.median(walls)),
        "distance": {s: float(g["distance"].median()) for s, g in table.drop_duplicates("truth").groupby("kind")},
        "methods": {},
    }
    for (method, source, key), g in table.groupby(["method", "kind", "parameter"], sort=True):
        covered = g["covered"].dropna().astype(float)
        summary["methods"].setdefault(method, {}).setdefault(source, {})[key] = {
            "truths": len(g),
            "coverage": float(covered.mean()) if len(covered) else None,
            "median_width": float(g["interval_width"].median()),
            "median_range_error": float(g["range_error"].abs().median()),
        }
    rundir.write_json(summary, out / "recovery.json")
    return summary
