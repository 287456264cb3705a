"""The target: the behaviour a method explains, read from records in the evaluation's format
(cogmodel/evaluate/records.py; docs/evaluation.md, "Target schema"), a file of them or a
directory of ``eval_steps.parquet`` files (a participant's play sessions, evaluated runs); the
check that a target was played at the simulator's game; and a target generated once, under a
lock, so that workers starting together share it (``target_steps.parquet``).
"""

from __future__ import annotations

import fcntl
from collections.abc import Callable
from dataclasses import asdict, fields
from pathlib import Path
from typing import Any

import pandas as pd

from cogmodel import rundir
from cogmodel.config import EnvConfig, parse
from cogmodel.evaluate.people import finished
from cogmodel.evaluate.records import OBJECTS
from cogmodel.schema import ConfigError, key_name
from cogmodel.schema import path as checked_path

TARGET_STEPS = "target_steps.parquet"  # a generated target's per-step records, in its fit directory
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


def read_records(path: Path, key: str, where: str) -> pd.DataFrame:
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
        df = read_records(file, key, str(path))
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


def episode_keys(df: pd.DataFrame) -> list[str]:
    return [c for c in ("run", "game", "episode") if c in df.columns]


def episodes_of(steps: pd.DataFrame) -> pd.DataFrame:
    """Per-episode records (length, outcome, saccades, return) derived from per-step ones."""
    g = steps.sort_values([*episode_keys(steps), "step"]).groupby(episode_keys(steps), sort=False)
    return pd.DataFrame(
        {"length": g.size(), "outcome": g.outcome.last(), "saccades": g.saccade.sum(), "return": g.reward.sum()}
    ).reset_index()


def check_target_game(target: str, env: EnvConfig, space: dict[str, Any], whose: str, key: str = "fit.target") -> None:
    """Refuse a target played at another game than the fit's ``env``: each of its files whose
    directory holds a ``config.yaml`` (a session's, a run's) must have the fit's ``env`` section,
    but for A's mix where the space searches ``p_stag``. A file with no config beside it (records
    from elsewhere, such as an eye tracker's) is taken to be of the fit's game."""
    ours = asdict(env)
    if "p_stag" in space:
        ours.pop("partner_mix")
    for file in target_files(target, key):
        config = file.parent / rundir.CONFIG
        if not config.is_file():
            continue
        try:
            theirs = asdict(parse(rundir.read_config(config))[0])
        except (ConfigError, KeyError, TypeError, ValueError) as error:
            raise ConfigError(
                f"config key '{key}' = {target!r} is invalid: allowed records whose {config} holds a "
                f"game's env and cog sections ({error})"
            ) from None
        differ = [
            f"env.{key_name(f)} = {theirs[f.name]!r} there, {ours[f.name]!r} in the fit"
            for f in fields(EnvConfig)
            if f.name in ours and theirs[f.name] != ours[f.name]
        ]
        if differ:
            raise ConfigError(
                f"config key '{key}' = '{target}' is invalid: {file} was played at another game "
                f"than {whose} ({config}: {'; '.join(differ)}); allowed records of the fit's game"
                + (" (a fit whose space holds p_stag fits A's mix)" if any("partner_mix" in d for d in differ) else "")
            )


def locked_target(fit_dir: Path, make: Callable[[], pd.DataFrame]) -> Path:
    """``<fit_dir>/target_steps.parquet``, made by ``make`` (per-step records) by the first
    worker to get the lock; the others wait and read it."""
    fit_dir.mkdir(parents=True, exist_ok=True)
    path = fit_dir / TARGET_STEPS
    with open(fit_dir / "target.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not path.is_file():
            rundir.write_table(make(), path)
    return path
