"""A discrepancy fit's intervals: a bootstrap over the target's episodes that refits on the
trials already run, and the trials it cannot rule out.

Each resample draws the target's episodes with replacement (as many as it has), recomputes
the target's statistics (:class:`cogmodel.infer.summaries.Moments`), and refits: every
completed trial's discrepancy is recomputed against the resampled target from the statistics
the trial recorded (user attribute ``stats``). With ``fit.bootstrap.model`` each resample also
redraws every trial's own evaluation episodes (from the moments it saved), since a trial is as
noisy as a target of that many episodes. No trial is evaluated again.

The interval comes from a confidence set of trials (:func:`confidence_set`): those whose
excess discrepancy over the best is within what the resamples show noise alone can make. A
parameter's interval spans the set's values and runs on to the nearest trial ruled out for
this parameter's value alone, or to the space's bound (:func:`intervals_of`). Where the behaviour cannot tell the parameter's
values apart, the set spans everything searched and the interval the whole space: wide, not
narrow and wrong. The percentile interval of the resamples' best trials, used before, measured
the search's crowding instead: along a flat direction every trial is about as likely to refit
best, so it gave the central 95% of where TPE happened to put its trials (docs/decisions.md,
"Intervals").
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from cogmodel.infer.summaries import Moments, discrepancies

CHUNK = 256  # resamples refitted together
STATS = "stats"  # a completed discrepancy trial's user attribute: {statistic: the model's mean, None for NaN}


def stats_attr(stats: pd.DataFrame) -> dict[str, float | None]:
    """A trial's statistics (:func:`cogmodel.infer.summaries.statistics`) as a user attribute:
    JSON numbers, None for a statistic the model could not produce."""
    return {str(k): (None if not math.isfinite(v) else float(v)) for k, v in stats["mean"].items()}


def model_matrix(trials: list, names: tuple[str, ...]) -> np.ndarray:
    """(trials, statistics): each trial's recorded means in the order ``names``, NaN where none."""
    rows = [t.user_attrs[STATS] for t in trials]
    return np.array([[np.nan if r.get(n) is None else r[n] for n in names] for r in rows], dtype=float)


def confidence_set(refits: np.ndarray, whole: np.ndarray, level: float) -> np.ndarray:
    """(trials,) bool: the trials that the resamples cannot rule out as the best at ``level``.
    ``refits`` is (resamples, trials) of discrepancies, ``whole`` (trials,) the full sample's.

    Trial ``i`` is ruled out when its largest studentised excess over another trial,
    max_j (d_i - d_j) / s_ij, exceeds the ``level`` quantile of the same maximum in the
    resamples, centred on the full sample's differences: max_j ((D_i - D_j) - (d_i - d_j)) / s_ij,
    with s_ij the resamples' spread of D_i - D_j. That is the max-statistic test of "i is as good
    as every other trial" of Hansen, Lunde and Nason's model confidence set, in the one-step form
    of Mogstad, Romano, Shaikh and Wilhelm's sets for an argmin. Studentised because a far
    trial's large discrepancy is noisy in absolute terms (the target's spread is resampled too),
    and unscaled it would swamp the test of every trial against it. The truth's trial, if the
    search ran one, stays in with probability about ``level``; the best stays in always."""
    keep = np.empty(whole.shape[0], dtype=bool)
    for i in range(whole.shape[0]):
        diff = whole[i] - whole
        spread = (refits[:, [i]] - refits).std(axis=0)
        scale = np.where(spread > 0, spread, np.inf)  # i against itself or its twin: no excess either way
        null = (((refits[:, [i]] - refits) - diff) / scale).max(axis=1)
        keep[i] = (diff / scale).max() <= np.quantile(null, level)
    return keep


def intervals_of(params: dict[str, list], kept: np.ndarray, space: dict) -> dict[str, list]:
    """{key: [low, high]} of number keys (and keys of number choices), or the choices not ruled out.

    A key's interval holds the kept trials' values, and ends on each side at the nearest trial
    ruled out that differs from the set only in this key (its other keys' values inside the kept
    trials' ranges), or at the space's bound where there is none. A trial ruled out for another
    key's value says nothing about this one's, and between the kept trials and the nearest
    telling rejection no trial was run, so nothing there was ruled out."""
    # Choices that are not numbers have no low (Dimension): their interval lists choices.
    named = {k: dim.low is None for k, dim in space.items()}
    held = {k: [v for v, keep in zip(values, kept) if keep] for k, values in params.items()}
    inside = {
        k: np.array([v in held[k] if named[k] else min(held[k]) <= v <= max(held[k]) for v in values])
        for k, values in params.items()
    }
    out = {}
    for k, dim in space.items():
        values = params[k]
        only_k = np.all([inside[j] for j in space if j != k], axis=0) if len(space) > 1 else np.ones(len(values), bool)
        telling = [v for v, keep, other in zip(values, kept, only_k) if not keep and other]
        if named[k]:
            out[k] = [c for c in dim.choices if c in held[k] or c not in telling]
            continue
        below = [v for v in telling if v < min(held[k])]
        above = [v for v in telling if v > max(held[k])]
        out[k] = [max(below) if below else dim.low, min(above) if above else dim.high]
    return out


def bootstrap(
    trials: list,
    space: dict,
    target: Moments,
    resamples: int,
    level: float,
    seed: int,
    own: dict[int, Moments] | None = None,
) -> tuple[dict[str, list], pd.DataFrame, pd.DataFrame]:
    """({key: interval}, one row per resample: the trial it refits to, its discrepancy and
    parameters, one row per trial: its discrepancy, parameters and whether the confidence set
    holds it) of the completed ``trials`` that recorded their statistics; ``space`` the fit's
    dimensions. With ``own`` (trial number -> the moments of that trial's evaluation episodes)
    each resample also redraws every trial's own episodes, the same draws for every trial
    (episode ``j`` of every trial is played on the same board, so their common boards stay
    common)."""
    done = [t for t in trials if STATS in t.user_attrs]
    if not done:
        return {}, pd.DataFrame(), pd.DataFrame()
    models = model_matrix(done, target.names)
    rng = np.random.default_rng(seed)
    episodes = target.count.shape[0]
    weights = rng.multinomial(episodes, np.full(episodes, 1.0 / episodes), size=resamples).astype(float)
    if own is not None:
        aligned = [own[t.number].reindex(target.names) for t in done]
        n_own = aligned[0].count.shape[0]
        own_weights = rng.multinomial(n_own, np.full(n_own, 1.0 / n_own), size=resamples).astype(float)
    refits = np.empty((resamples, len(done)))
    for start in range(0, resamples, CHUNK):  # bounded memory: (chunk, trials, statistics) at a time
        part = slice(start, start + CHUNK)
        model = models if own is None else np.stack([m.statistics(own_weights[part])[0] for m in aligned], axis=1)
        refits[part] = discrepancies(model, *target.statistics(weights[part]))
    picks = np.argmin(refits, axis=1)
    params = {k: [t.params[k] for t in done] for k in space}
    rows = pd.DataFrame(
        {
            "resample": range(resamples),
            "number": [done[i].number for i in picks],
            "discrepancy": refits[np.arange(resamples), picks],
            **{k: [v[i] for i in picks] for k, v in params.items()},
        }
    )
    whole = full_sample(done, target)
    kept = confidence_set(refits, whole, level)
    held = pd.DataFrame({"number": [t.number for t in done], "discrepancy": whole, **params, "in_set": kept})
    return intervals_of(params, kept, space), rows, held


def full_sample(trials: list, target: Moments) -> np.ndarray:
    """Each trial's discrepancy to the whole target (unit weights), from its recorded statistics:
    equal to the value it reported (a check of the bootstrap's arithmetic)."""
    done = [t for t in trials if STATS in t.user_attrs]
    return discrepancies(model_matrix(done, target.names), *target.statistics(np.ones((1, target.count.shape[0]))))[0]
