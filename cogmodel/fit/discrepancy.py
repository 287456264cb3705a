"""The discrepancy between a model's behaviour and target behaviour, as a distance between
summary statistics of records in the evaluation's format (cogmodel/evaluate/records.py).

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

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from cogmodel import rundir
from cogmodel.env.engine import OUTCOMES
from cogmodel.evaluate.people import finished
from cogmodel.evaluate.records import OBJECTS
from cogmodel.schema import ConfigError
from cogmodel.schema import path as checked_path

SD_FLOOR = 0.05
MISSING_Z = 3.0
STEP_COLUMNS = (
    "episode",
    "step",
    "partner_policy",
    "saccade",
    "saccade_amplitude_deg",
    "outcome",
    "reward",
    *(f"dist_{o}_deg" for o in OBJECTS),
)
EPISODE_COLUMNS = ("episode", "length", "outcome")


TARGET_FORMS = (
    "a .parquet or .csv file of per-step or per-episode records (cogmodel.evaluate's format), or a "
    f"directory holding {rundir.STEPS} files at any depth (a participant's play sessions, "
    "evaluated runs), read together"
)


def target_files(path: str | Path, key: str = "fit.target") -> list[Path]:
    """The files of a target: the file itself, or every ``eval_steps.parquet`` at or below a
    directory, sorted; an empty or blank path is refused (Path('') is the working directory)."""
    if not isinstance(path, Path):
        checked_path(path, key, f"a non-empty path: {TARGET_FORMS}")
    path = Path(path)
    if path.is_dir():
        files = sorted(path.glob(f"**/{rundir.STEPS}"))
        if not files:
            raise ConfigError(
                f"config key '{key}' = '{path}' is invalid: the directory holds no {rundir.STEPS} at "
                f"any depth; allowed {TARGET_FORMS}"
            )
        return files
    if path.suffix not in (".parquet", ".csv"):
        raise ConfigError(f"config key '{key}' = '{path}' is invalid: allowed {TARGET_FORMS}")
    if not path.is_file():
        raise ConfigError(
            f"config key '{key}' = '{path}' is invalid: no such file or directory; allowed {TARGET_FORMS}"
        )
    return [path]


def _read_records(path: Path, key: str, where: str) -> pd.DataFrame:
    """One target file's records, checked to be per-step or per-episode ones."""
    try:
        df = pd.read_parquet(path) if path.suffix == ".parquet" else pd.read_csv(path)
    except Exception as error:  # empty, truncated or not that format: pandas' and pyarrow's errors differ
        raise ConfigError(
            f"config key '{key}' = '{where}' is invalid: {path} cannot be read as {path.suffix[1:]} "
            f"({type(error).__name__}: {str(error)[:200]})"
        ) from None
    if len(df) == 0:
        raise ConfigError(
            f"config key '{key}' = '{where}' is invalid: {path} holds no records (0 rows); allowed a "
            f"file of at least one episode"
        )
    if not all(c in df.columns for c in STEP_COLUMNS) and not all(c in df.columns for c in EPISODE_COLUMNS):
        steps_missing = [c for c in STEP_COLUMNS if c not in df.columns]
        episodes_missing = [c for c in EPISODE_COLUMNS if c not in df.columns]
        raise ConfigError(
            f"config key '{key}' = '{where}' is invalid: {path} lacks per-step columns {steps_missing} "
            f"(per-step records need columns {list(STEP_COLUMNS)}) and per-episode columns {episodes_missing} "
            f"(per-episode records need columns {list(EPISODE_COLUMNS)}; cogmodel.evaluate's format, "
            f"docs/evaluation.md#target-schema); it has {sorted(df.columns)}"
        )
    return df


def read_target(
    path: str | Path, key: str = "fit.target", report: Callable[[str], None] | None = None
) -> tuple[pd.DataFrame | None, pd.DataFrame]:
    """(steps or None, episodes) of a target (:func:`target_files`): a Parquet or CSV file of
    per-step or per-episode records, or every ``eval_steps.parquet`` below a directory,
    concatenated (a directory's rows without a ``run`` column take their file's directory, so
    the files' episodes stay apart). Episodes a crash broke off (``interrupted``, in a person's
    session) are dropped; ``report`` is told how many, and from how many files."""
    files = target_files(path, key)
    frames = []
    for file in files:
        df = _read_records(file, key, str(path))
        if Path(path).is_dir():
            missing = [c for c in STEP_COLUMNS if c not in df.columns]
            if missing:
                raise ConfigError(
                    f"config key '{key}' = '{path}' is invalid: {file} lacks per-step columns {missing}; "
                    f"a directory's {rundir.STEPS} files are per-step records"
                )
            if "run" not in df.columns:
                df = df.assign(run=str(file.parent))
        frames.append(df)
    df, dropped = finished(pd.concat(frames, ignore_index=True) if len(frames) > 1 else frames[0])
    per_step = all(c in df.columns for c in STEP_COLUMNS)
    if len(df) == 0:
        raise ConfigError(
            f"config key '{key}' = '{path}' is invalid: every episode in it was interrupted "
            f"({dropped}); allowed records of at least one finished episode"
        )
    steps, episodes = (df, episodes_of(df)) if per_step else (None, df)
    if report is not None and (dropped or len(files) > 1):
        report(
            f"{key} = '{path}': {len(episodes)} finished episode(s) from {len(files)} file(s)"
            + (f"; dropped {dropped} interrupted episode(s) (broken off, never finished)" if dropped else "")
        )
    return steps, episodes


def _episode_keys(df: pd.DataFrame) -> list[str]:
    return [c for c in ("run", "game", "episode") if c in df.columns]


def episodes_of(steps: pd.DataFrame) -> pd.DataFrame:
    """Per-episode records (length, outcome, saccades, return) derived from per-step ones."""
    g = steps.sort_values([*_episode_keys(steps), "step"]).groupby(_episode_keys(steps), sort=False)
    return pd.DataFrame(
        {"length": g.size(), "outcome": g.outcome.last(), "saccades": g.saccade.sum(), "return": g.reward.sum()}
    ).reset_index()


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
        keys = _episode_keys(steps)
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
