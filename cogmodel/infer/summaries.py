"""The discrepancy between a model's behaviour and target behaviour, as a distance between
summary statistics of a target's records (cogmodel/infer/target.py reads them).

Statistics, each a mean over the target's records:

- ``rate_<outcome>``: the rate of each episode outcome (stag together, stag alone, plant, time limit);
- ``length``: episode length (steps); ``saccades``: saccades per episode;
- with per-step records also ``amplitude``: the mean saccade amplitude (deg) over the steps
  that moved the eyes; and the gaze-distance curves ``dist_<object>|<A's policy>|<step>``: the
  mean distance (deg) from the gaze to the stag, the plant nearest B, A and B at each of the
  first ``curve_steps`` steps of an episode, per A's policy.

The discrepancy is the mean over the target's statistics of the squared z-score
``((model - target) / sd)^2``, where ``sd`` is the spread of the target's own records for that
statistic (across episodes, or across the steps in one curve point), floored at ``SD_FLOOR``
so a constant statistic still counts. A statistic the model cannot produce (no episode of
its reaches that step) counts as ``MISSING_Z`` standard deviations off.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from cogmodel.env.engine import OUTCOMES
from cogmodel.evaluate.records import OBJECTS
from cogmodel.infer.target import episode_keys

SD_FLOOR = 0.05
MISSING_Z = 3.0


def statistics(steps: pd.DataFrame | None, episodes: pd.DataFrame, curve_steps: int = 5) -> pd.DataFrame:
    """The summary statistics of some records: index ``stat``, columns ``mean`` and ``sd``."""
    rows = {}
    for outcome in OUTCOMES[1:]:
        x = (episodes.outcome == outcome).astype(float)
        rows[f"rate_{outcome}"] = (x.mean(), x.std(ddof=0))
    rows["length"] = (episodes.length.mean(), episodes.length.std(ddof=0))
    if "saccades" in episodes:
        rows["saccades"] = (episodes.saccades.mean(), episodes.saccades.std(ddof=0))
    if steps is not None:
        amp = steps.loc[steps.saccade.astype(bool), "saccade_amplitude_deg"]
        rows["amplitude"] = (amp.mean(), amp.std(ddof=0)) if len(amp) else (np.nan, np.nan)
        early = steps[steps.step < curve_steps]
        for o in OBJECTS:
            curve = early.groupby(["partner_policy", "step"])[f"dist_{o}_deg"].agg(["mean", "std"])
            for (policy, step), (m, sd) in curve.iterrows():
                rows[f"dist_{o}|{policy}|{int(step)}"] = (m, sd)
    out = pd.DataFrame.from_dict(rows, orient="index", columns=["mean", "sd"])
    out.index.name = "stat"
    return out


def discrepancy(model: pd.DataFrame, target: pd.DataFrame) -> float:
    """Mean squared z-score of the model's statistics against the target's (see the module);
    :func:`discrepancies` of one model and one target."""
    m = model["mean"].reindex(target.index).to_numpy(float)
    return float(discrepancies(m[None], target["mean"].to_numpy(float)[None], target["sd"].to_numpy(float)[None])[0, 0])


@dataclass(frozen=True)
class Moments:
    """Each target episode's share of each summary statistic, so that the statistics of any
    reweighting of the episodes (a bootstrap resample: weight = times drawn) are sums, not a new
    pass over the records: for episode ``e`` and statistic ``k``, ``count[e, k]`` values of that
    statistic, their ``total`` and their sum of squares ``squares``. ``ddof`` is the spread's
    (0 for the episode statistics and the amplitude, 1 for the curves: pandas' defaults that
    :func:`statistics` uses)."""

    names: tuple[str, ...]
    count: np.ndarray  # (episodes, statistics)
    total: np.ndarray
    squares: np.ndarray
    ddof: np.ndarray  # (statistics,)

    def reindex(self, names: tuple[str, ...]) -> Moments:
        """The same episodes' moments of the statistics ``names``, in that order (none where
        these records hold no such statistic: its mean is then NaN at every weighting)."""
        at = {n: i for i, n in enumerate(self.names)}
        take = np.array([at.get(n, -1) for n in names])

        def pick(a: np.ndarray) -> np.ndarray:
            out = np.zeros(a.shape[:-1] + (len(names),), dtype=a.dtype)
            out[..., take >= 0] = a[..., take[take >= 0]]
            return out

        ddof = np.array([self.ddof[i] if i >= 0 else 0.0 for i in take])
        return Moments(tuple(names), pick(self.count), pick(self.total), pick(self.squares), ddof)

    def save(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp.npz")
        np.savez_compressed(
            tmp,
            names=np.array(self.names),
            ddof=self.ddof,  # float32: sums of <= 30 steps
            **{k: getattr(self, k).astype(np.float32) for k in ("count", "total", "squares")},
        )
        tmp.replace(path)  # whole or absent: a killed worker leaves no half file

    @classmethod
    def load(cls, path: Path) -> Moments:
        with np.load(path) as f:
            return cls(
                tuple(str(n) for n in f["names"]),
                *(f[k].astype(float) for k in ("count", "total", "squares")),
                f["ddof"],
            )

    def statistics(self, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(mean, sd), each (resamples, statistics), of the episodes weighted by ``weights``
        (resamples, episodes); NaN where no weighted episode holds the statistic (no spread
        where too few do), as :func:`statistics` leaves a row out or its spread undefined."""
        n, s, q = weights @ self.count, weights @ self.total, weights @ self.squares
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = np.where(n > 0, s / n, np.nan)
            dof = n - self.ddof
            var = np.where(dof > 0, np.clip(q - n * mean**2, 0.0, None) / dof, np.nan)
        return mean, np.sqrt(var)


def moments(steps: pd.DataFrame | None, episodes: pd.DataFrame, curve_steps: int = 5) -> Moments:
    """The :class:`Moments` of target records (as :func:`read_target` gives them), one row per
    row of ``episodes``; at unit weights their statistics are :func:`statistics`'."""
    columns: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray, int]] = {}

    def per_episode(name: str, x: np.ndarray) -> None:
        columns[name] = (np.ones(len(x)), x, x**2, 0)

    for outcome in OUTCOMES[1:]:
        per_episode(f"rate_{outcome}", (episodes.outcome == outcome).to_numpy(float))
    per_episode("length", episodes.length.to_numpy(float))
    if "saccades" in episodes:
        per_episode("saccades", episodes.saccades.to_numpy(float))
    if steps is not None:
        keys = episode_keys(steps)
        row = pd.Series(np.arange(len(episodes)), index=pd.MultiIndex.from_frame(episodes[keys]))
        at = row.reindex(pd.MultiIndex.from_frame(steps[keys])).to_numpy()  # each step's episode row

        def summed(name: str, mask: np.ndarray, x: np.ndarray, ddof: int) -> None:
            e, v = at[mask], x[mask]
            columns[name] = (
                np.bincount(e, minlength=len(episodes)).astype(float),
                np.bincount(e, v, len(episodes)),
                np.bincount(e, v**2, len(episodes)),
                ddof,
            )

        saccade = steps.saccade.to_numpy(bool)
        amp = steps.saccade_amplitude_deg.to_numpy(float)
        if saccade.any():
            summed("amplitude", saccade, amp, 0)
        early = steps.step.to_numpy() < curve_steps
        cells = steps[early].groupby(["partner_policy", "step"]).size().index  # statistics()' order
        for o in OBJECTS:
            dist = steps[f"dist_{o}_deg"].to_numpy(float)
            for policy, step in cells:
                mask = early & (steps.partner_policy.to_numpy() == policy) & (steps.step.to_numpy() == step)
                summed(f"dist_{o}|{policy}|{int(step)}", mask & ~np.isnan(dist), dist, 1)
    names = tuple(columns)
    stack = [np.stack([columns[n][i] for n in names], axis=1) for i in range(3)]
    return Moments(names, *stack, np.array([columns[n][3] for n in names], dtype=float))


def discrepancies(model: np.ndarray, mean: np.ndarray, sd: np.ndarray) -> np.ndarray:
    """:func:`discrepancy` of each of some models' statistics (models, statistics; NaN where a
    model has none; or one set per target: targets, models, statistics) against each of some
    targets' (mean, sd: targets, statistics; NaN mean: the target has no such statistic):
    (targets, models)."""
    sd = np.clip(np.nan_to_num(sd, nan=0.0), SD_FLOOR, None)
    z = ((model if model.ndim == 3 else model[None]) - mean[:, None]) / sd[:, None]
    z = np.where(np.isnan(z), MISSING_Z, z)
    held = ~np.isnan(mean)[:, None]  # (targets, 1, statistics)
    return (np.where(held, z**2, 0.0).sum(-1) / held.sum(-1)).astype(float)
