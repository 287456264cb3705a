"""A discrepancy fit's intervals: a bootstrap over the target's episodes that refits on the
trials already run.

Each resample draws the target's episodes with replacement (as many as it has), recomputes
the target's statistics (:class:`cogmodel.fit.discrepancy.Moments`), and refits: every
completed trial's discrepancy is recomputed against the resampled target from the statistics
the trial recorded (user attribute ``stats``), and the resample's estimate is the trial with
the least. The interval of a number parameter is the central ``level`` share of the resamples'
estimates (percentile bootstrap); of a parameter of choices, the values most often chosen,
most first, until they make ``level`` of the resamples. No trial is evaluated again: the
interval measures how far the target's own sampling noise moves the best point among those
searched, and with ``fit.bootstrap.model`` also the model's own evaluation noise (each
trial's episodes redrawn too, from the moments it saved), not any point the search did not
visit (docs/decisions.md, "Intervals").
"""

from __future__ import annotations

import math
from collections import Counter

import numpy as np
import pandas as pd

from cogmodel.fit.discrepancy import Moments, discrepancies

CHUNK = 256  # resamples refitted together
STATS = "stats"  # a completed discrepancy trial's user attribute: {statistic: the model's mean, None for NaN}


def stats_attr(stats: pd.DataFrame) -> dict[str, float | None]:
    """A trial's statistics (:func:`cogmodel.fit.discrepancy.statistics`) as a user attribute:
    JSON numbers, None for a statistic the model could not produce."""
    return {str(k): (None if not math.isfinite(v) else float(v)) for k, v in stats["mean"].items()}


def model_matrix(trials: list, names: tuple[str, ...]) -> np.ndarray:
    """(trials, statistics): each trial's recorded means in the order ``names``, NaN where none."""
    rows = [t.user_attrs[STATS] for t in trials]
    return np.array([[np.nan if r.get(n) is None else r[n] for n in names] for r in rows], dtype=float)


def interval(values: list, level: float, numeric: bool) -> list:
    """[low, high] of number estimates, or the choices covering ``level`` of them (most first)."""
    if numeric:
        tail = (1.0 - level) / 2.0
        return [float(np.quantile(values, tail)), float(np.quantile(values, 1.0 - tail))]
    out, covered = [], 0
    for value, n in Counter(values).most_common():
        out.append(value)
        covered += n
        if covered >= level * len(values):
            break
    return out


def bootstrap(trials: list, space: dict, target: Moments, resamples: int, level: float, seed: int,
              own: dict[int, Moments] | None = None) -> tuple[dict[str, list], pd.DataFrame]:
    """({key: interval}, one row per resample: its trial number, discrepancy and parameters) of
    the completed ``trials`` that recorded their statistics; ``space`` the fit's dimensions.
    With ``own`` (trial number -> the moments of that trial's evaluation episodes) each
    resample also redraws every trial's own episodes, the same draws for every trial (episode
    ``j`` of every trial is played on the same board, so their common boards stay common)."""
    done = [t for t in trials if STATS in t.user_attrs]
    if not done:
        return {}, pd.DataFrame()
    models = model_matrix(done, target.names)
    rng = np.random.default_rng(seed)
    episodes = target.count.shape[0]
    weights = rng.multinomial(episodes, np.full(episodes, 1.0 / episodes), size=resamples).astype(float)
    if own is not None:
        aligned = [own[t.number].reindex(target.names) for t in done]
        n_own = aligned[0].count.shape[0]
        own_weights = rng.multinomial(n_own, np.full(n_own, 1.0 / n_own), size=resamples).astype(float)
    picks, values = [], []
    for start in range(0, resamples, CHUNK):  # bounded memory: (chunk, trials, statistics) at a time
        part = slice(start, start + CHUNK)
        model = models if own is None else np.stack([m.statistics(own_weights[part])[0] for m in aligned], axis=1)
        d = discrepancies(model, *target.statistics(weights[part]))  # (resamples, trials)
        best = np.argmin(d, axis=1)
        picks.extend(best.tolist())
        values.extend(d[np.arange(len(best)), best].tolist())
    rows = pd.DataFrame({"resample": range(len(picks)), "number": [done[i].number for i in picks],
                         "discrepancy": values,
                         **{k: [done[i].params[k] for i in picks] for k in space}})
    numeric = {k: d.choices is None or all(isinstance(c, (int, float)) and not isinstance(c, bool)
                                          for c in d.choices) for k, d in space.items()}
    return {k: interval(rows[k].tolist(), level, numeric[k]) for k in space}, rows


def full_sample(trials: list, target: Moments) -> np.ndarray:
    """Each trial's discrepancy to the whole target (unit weights), from its recorded statistics:
    equal to the value it reported (a check of the bootstrap's arithmetic)."""
    done = [t for t in trials if STATS in t.user_attrs]
    return discrepancies(model_matrix(done, target.names), *target.statistics(np.ones((1, target.count.shape[0]))))[0]

