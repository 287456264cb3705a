"""Statistics with runs (trained agents, one per seed) as the unit of replication.

Steps and episodes of one run are not independent replications of a configuration; trained
agents are. So every figure first averages within a run, then across runs: the mean of the
per-run means with a 95% Student-t interval (n - 1 degrees of freedom). One run gives its
mean with no interval (NaN).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy import stats

from cogmodel.evaluate.records import OBJECTS

UNIT = "run"  # the column naming a trained agent: its run directory


def across_runs(df: pd.DataFrame, by: list[str], value: str, level: float = 0.95) -> pd.DataFrame:
    """Mean of ``value`` per ``by`` group with its ``level`` confidence interval across runs.

    Returns one row per group: ``by`` columns, ``mean``, ``sd`` (across runs), ``n`` (runs),
    ``ci_low``, ``ci_high``.
    """
    missing = [c for c in [*by, value, UNIT] if c not in df.columns]
    if missing:
        raise KeyError(f"columns {missing} are not in the data; it has {sorted(df.columns)}")
    per_unit = df.groupby([*by, UNIT], observed=True, dropna=False)[value].mean().dropna().reset_index()
    grouped = per_unit.groupby(by, observed=True, dropna=False)[value]
    out = grouped.agg(mean="mean", sd="std", n="count").reset_index()
    t = stats.t.ppf(0.5 + level / 2, np.maximum(out.n - 1, 1))
    half = np.where(out.n > 1, t * out.sd / np.sqrt(out.n), np.nan)
    out["ci_low"], out["ci_high"] = out["mean"] - half, out["mean"] + half
    return out


ROUNDING = 1e-9  # a column narrower than this holds one value


def bin_column(df: pd.DataFrame, column: str, bins: int | np.ndarray = 8, name: str | None = None) -> pd.DataFrame:
    """``df`` with ``name`` (default ``<column>_bin``) holding the centre of ``column``'s bin:
    ``bins`` equal-width bins over the observed range, or the given edges."""
    name = name or f"{column}_bin"
    x = df[column]
    edges = np.linspace(x.min(), x.max(), bins + 1) if np.isscalar(bins) else np.asarray(bins, dtype=float)
    if np.isscalar(bins) and edges[-1] - edges[0] < ROUNDING:
        # One value, up to float rounding (an entropy of 0 computed as +-1e-16 under a single
        # policy of A): one bin at it, or the noise is drawn as a spread of bins.
        centre = round(float(x.mean()), 9)
        edges = np.array([centre - 0.5, centre + 0.5])
    index = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, len(edges) - 2)
    centres = (edges[:-1] + edges[1:]) / 2
    return df.assign(**{name: centres[index]})


def mix_entropy(df: pd.DataFrame, prefix: str = "env.partner_mix.") -> pd.Series:
    """Entropy (nats) of A's policy mix of each row's configuration: the across-configuration
    reading of uncertainty about A (the model, section 5)."""
    p = df[[c for c in df.columns if c.startswith(prefix)]].to_numpy(dtype=float)
    p = p / np.nansum(p, 1, keepdims=True)  # a policy out of play (null) is NaN
    with np.errstate(divide="ignore", invalid="ignore"):
        return pd.Series(-np.nansum(np.where(p > 0, p * np.log(p), 0.0), axis=1), index=df.index)


def long_distances(steps: pd.DataFrame, objects=OBJECTS) -> pd.DataFrame:
    """The per-step gaze distances in long form: one row per step and object, columns
    ``object`` (stag, plant nearest B, A, B) and ``distance_deg``."""
    names = {"stag": "stag", "plant": "plant nearest B", "a": "agent A", "b": "agent B"}
    value_cols = [f"dist_{o}_deg" for o in objects]
    keep = [c for c in steps.columns if c not in value_cols]
    out = steps.melt(id_vars=keep, value_vars=value_cols, var_name="object", value_name="distance_deg")
    out["object"] = out["object"].str.removeprefix("dist_").str.removesuffix("_deg").map(names)
    return out
