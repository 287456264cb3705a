"""A person's play of agent B as evaluation records: the files of a play session's directory,
finding sessions, and dropping the episodes a crash broke off.

A session directory (written by cogmodel/play/) holds ``config.yaml`` (the ``env`` and ``cog``
sections of a training config, ``play`` and ``seed``), ``eval_steps.parquet`` and
``eval_episodes.parquet`` in the evaluation's columns (cogmodel/evaluate/records.py; a person
has no intent head, so no ``intent_*`` columns) plus :data:`PERSON_COLUMNS`, ``pointer.parquet``
and ``session.json``. Episode j of a session is played on the board seeded ``play.seed + j``
and recorded as ``game = j``, ``episode = 0``: an agent's evaluation at that seed plays the
same boards, game by game.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import pandas as pd

from cogmodel import rundir

SESSION = "session.json"  # a session's participant, name and state: its presence marks a session
POINTER = "pointer.parquet"  # the pointer's path: t_ms, x_deg, y_deg, game
# Columns a session's step records add to the evaluation's: who played, when the server took
# the step (Unix time, s), the response time from the board's display to the key press (ms),
# and whether a server crash broke the episode off (it never finished).
PERSON_COLUMNS = ("participant", "session", "wall_time_s", "rt_ms", "interrupted")
INTERRUPTED = "interrupted"  # the outcome of a broken-off episode in a session's episode table


def find_sessions(roots: Iterable[str | Path]) -> list[Path]:
    """Session directories at or below each of ``roots``, sorted, each once: those holding
    ``session.json`` beside ``eval_steps.parquet``, found by what they hold, never by path shape."""
    found: set[Path] = set()
    for root in map(Path, roots):
        if not root.exists():
            raise FileNotFoundError(f"{root} does not exist: give session directories or directories above them")
        found.update(p.parent for p in root.glob(f"**/{SESSION}") if (p.parent / rundir.STEPS).is_file())
    return sorted(found)


def finished(records: pd.DataFrame) -> tuple[pd.DataFrame, int]:
    """(``records`` without the rows of interrupted episodes, the number of such episodes):
    per-step or per-episode records, with or without an ``interrupted`` column (none: none dropped)."""
    if INTERRUPTED not in records.columns:
        return records, 0
    broken = records[INTERRUPTED].fillna(False).astype(bool)
    keys = [c for c in ("run", "game", "episode") if c in records.columns]
    count = len(records.loc[broken, keys].drop_duplicates()) if keys else int(broken.sum())
    return records.loc[~broken].reset_index(drop=True), count
