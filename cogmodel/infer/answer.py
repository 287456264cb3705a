"""What every method answers, in one schema: ``best.json``'s point and intervals, and the
recovery table.

``best.json`` of a fit (the best trial, cogmodel/fit/report.py) and of a posterior
(cogmodel/infer/posterior.py) both hold :data:`BEST_KEYS`: ``method`` (``fit`` or ``infer``),
``level`` (of the intervals; None where there are none), ``point`` (each parameter's estimate:
the best trial's value, or the posterior median) and ``intervals`` (each parameter's
``[low, high]``, the choices a fit's set holds for a key of choices, or None where there are
none), beside each method's own keys. :func:`read_best` reads that form from any ``best.json``,
one written before these keys existed too.

``recovery.csv`` of a fit's recovery (one truth, cogmodel/fit/report.py; many,
cogmodel/fit/recovery.py) and of an inference's (cogmodel/infer/recovery.py) holds one row per
truth, parameter and method with the columns :data:`RECOVERY_COLUMNS` (a method adds its own
after them: a fit its ``discrepancy``, an inference the ``distance`` of the target from the
simulator). :func:`read_recovery_table` reads any of them, one written before these columns too.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

BEST_KEYS = ("method", "level", "point", "intervals")
RECOVERY_COLUMNS = (
    "truth",  # the truth's directory, relative to the recovery's (its target_steps.parquet there); "." for one truth
    "source",  # who played the target: "agent" (the amortized agent) or the run directory that did
    "method",  # "fit" or "infer"
    "parameter",  # the search key (cog.<name>, p_stag)
    "true",
    "recovered",  # the method's estimate: the best trial's value, or the posterior median
    "interval_low",  # NaN where the method gave no interval
    "interval_high",
    "covered",  # the truth lies in the interval; empty where there is none
    "error",  # recovered - true
    "relative_error",  # error / true (NaN at a true value of 0)
    "range_error",  # error / the range's width (the fit's space, the inference's prior)
    "interval_width",  # (interval_high - interval_low) / the range's width
)
# Older files' names of the same columns: an inference's recovery.csv before they were one.
RENAMED = {"estimate": "recovered", "low": "interval_low", "high": "interval_high", "width": "interval_width"}


def recovery_rows(
    truth: str,
    source: str,
    method: str,
    space: dict[str, Any],
    true: dict[str, float],
    recovered: dict[str, float],
    intervals: dict[str, list] | None,
    **extra: Any,
) -> list[dict[str, Any]]:
    """The recovery table's rows (:data:`RECOVERY_COLUMNS`, then ``extra``) of one truth: for each
    key of ``space`` (each with ``low`` and ``high``), its true and recovered value and the
    method's interval (``intervals[key]``: [low, high] or choices, first and last taken; none
    where ``intervals`` lacks the key)."""
    rows = []
    for key, dim in space.items():
        t, got = true[key], recovered[key]
        found = (intervals or {}).get(key)
        low, high = (float(found[0]), float(found[-1])) if found is not None else (math.nan, math.nan)
        span = dim.high - dim.low
        rows.append(
            {
                "truth": truth,
                "source": source,
                "method": method,
                "parameter": key,
                "true": t,
                "recovered": got,
                "interval_low": low,
                "interval_high": high,
                "covered": bool(low <= t <= high) if found is not None else None,
                "error": got - t,
                "relative_error": (got - t) / t if t else math.nan,
                "range_error": (got - t) / span,
                "interval_width": (high - low) / span,
                **extra,
            }
        )
    return rows


def recovery_table(rows: list[dict[str, Any]]) -> pd.DataFrame:
    """The rows as a table, :data:`RECOVERY_COLUMNS` first (also when there are none)."""
    table = pd.DataFrame(rows)
    return table if len(table) else pd.DataFrame(columns=list(RECOVERY_COLUMNS))


def normalised_recovery(table: pd.DataFrame) -> pd.DataFrame:
    """A recovery table of any version in :data:`RECOVERY_COLUMNS`: an inference's older names
    renamed (its ``range_error`` was the absolute one: the sign is the error's), and a column
    an older file lacks derived where its own columns give it (a fit's one-truth table: truth
    ``.``, its range from ``range_low`` and ``range_high``) or left empty."""
    old_infer = "estimate" in table.columns
    table = table.rename(columns={k: v for k, v in RENAMED.items() if k in table.columns})
    if "recovered" in table.columns and "true" in table.columns:
        error = table["recovered"] - table["true"]
        if old_infer and "range_error" in table.columns:
            table["range_error"] = np.sign(error) * table["range_error"].abs()
        if "error" not in table.columns:
            table["error"] = error
        if "relative_error" not in table.columns:
            table["relative_error"] = (error / table["true"]).where(table["true"] != 0)
        if {"range_low", "range_high"} <= set(table.columns):
            span = table["range_high"] - table["range_low"]
            if "range_error" not in table.columns:
                table["range_error"] = error / span
            if "interval_width" not in table.columns and {"interval_low", "interval_high"} <= set(table.columns):
                table["interval_width"] = (table["interval_high"] - table["interval_low"]) / span
    defaults = {"truth": ".", "method": "fit"}
    for column in RECOVERY_COLUMNS:
        if column not in table.columns:
            table[column] = defaults.get(column, np.nan)
    return table[[*RECOVERY_COLUMNS, *(c for c in table.columns if c not in RECOVERY_COLUMNS)]]


def read_recovery_table(path: Path) -> pd.DataFrame:
    """A ``recovery.csv`` of any method and version, in :data:`RECOVERY_COLUMNS`
    (:func:`normalised_recovery`); pandas' errors for a file that is no CSV."""
    return normalised_recovery(pd.read_csv(path))


def read_best(path: Path) -> dict[str, Any]:
    """:data:`BEST_KEYS` of a ``best.json`` of either method, one written before them too: a
    fit's best trial (no point where the study finished none) or a posterior's medians."""
    best = json.loads(Path(path).read_text())
    if all(k in best for k in BEST_KEYS):
        return {k: best[k] for k in BEST_KEYS}
    if "objective" in best:  # a fit's
        trial = best.get("best") or {}
        interval = trial.get("interval")
        level = (best.get("bootstrap") or {}).get("level") if interval else None
        return {"method": "fit", "level": level, "point": trial.get("params"), "intervals": interval}
    params = best["params"]  # a posterior's
    return {
        "method": "infer",
        "level": best["level"],
        "point": {k: p["median"] for k, p in params.items()},
        "intervals": {k: p["interval"] for k, p in params.items()},
    }
