"""A person's play as the evaluation's tables: one row per step, one per episode, the pointer.

A person plays episodes one at a time through :class:`Episode`: the engine (one game, no
autoreset) steps with the person's move and gaze, where the gaze is the pointer itself (the
engine's ``landing``) and its gaze action the cell under it. A new cell is a saccade, of the
distance between the two steps' gaze points, with the saccade law's duration and cost; the
pointer moving inside one cell is held fixation, as an agent repeating its gaze action is.

Each step's row is :class:`cogmodel.evaluate.records.StepRecorder`'s, so it has exactly the
evaluation's columns but the intent head's, plus
:data:`cogmodel.evaluate.people.PERSON_COLUMNS`. Recorded episode ``j``
is played on the board seeded ``play.seed + j`` and its rows say ``game = j``, ``episode = 0``:
those of the evaluate app's game ``j`` (seeded ``seed + j``, first episode) at the same seed.
"""

from __future__ import annotations

import copy
import functools
import re
from typing import Any

import numpy as np
import pandas as pd
import torch

from cogmodel.config import CogConfig, EnvConfig
from cogmodel.env.engine import OUTCOMES, StagHunt
from cogmodel.env.paths import N_MOVES
from cogmodel.evaluate.people import INTERRUPTED
from cogmodel.evaluate.records import StepRecorder, looks_per_episode

PARTICIPANT = re.compile(r"[A-Za-z0-9][A-Za-z0-9_-]{0,31}")  # a participant id: no path, no personal data
SESSION_NAME = re.compile(r"s[0-9]{1,6}")  # a session's name, given by the server: s1, s2, ...
POINTER_COLUMNS = ("game", "step", "t_ms", "x_deg", "y_deg")


@functools.lru_cache(maxsize=8)
def _template(env: EnvConfig, cog: CogConfig) -> StagHunt:
    return StagHunt(env, cog, 1, autoreset=False, final_obs=False)


def person_engine(env: EnvConfig, cog: CogConfig) -> StagHunt:
    """The engine a person plays on: one game, reset for each episode (no autoreset). A copy
    of one made per game and eyes: drawing the sprites takes most of an engine's 30 ms, and a
    new session should not make twenty others wait for it."""
    return copy.deepcopy(_template(env, cog))


class Episode:
    """One episode of ``engine`` (:func:`person_engine`, reset here to the board seeded
    ``seed``) played by a person, step by step, into evaluation rows of game ``game``."""

    def __init__(self, engine: StagHunt, seed: int, game: int):
        self.engine = engine
        self.engine.reset(seed)
        self.recorder = StepRecorder(self.engine)
        self.game, self.t, self.done, self.ret = game, 0, False, 0.0

    def board(self) -> list[list[int]]:
        """Each cell's type (cogmodel/env/sprites.py), rows top to bottom: what the page draws."""
        return self.engine.cell_types()[0].tolist()

    def step(self, move: int, x_deg: float, y_deg: float) -> dict[str, Any]:
        """Step with ``move`` (0..4: up, down, left, right, stand) and the gaze at (``x_deg``,
        ``y_deg``) degrees from the image centre (x right, y down; clipped to the image), and
        return the step's row."""
        if self.done:
            raise ValueError("the episode has ended")
        if not 0 <= move < N_MOVES:
            raise ValueError(f"move {move} is not one of 0..{N_MOVES - 1}")
        gaze = self.engine.gaze
        xy = (torch.tensor([[x_deg, y_deg]]) / gaze.deg_per_unit).clamp(-1.0, 1.0)
        env = self.engine.env
        col = int(((xy[0, 0] + 1) / 2 * env.width).floor().clamp(0, env.width - 1))
        row = int(((xy[0, 1] + 1) / 2 * env.height).floor().clamp(0, env.height - 1))
        action = torch.tensor([row * env.width + col])
        moves = torch.tensor([move])
        _, reward, done, info = self.engine.step(moves, action, landing=xy)
        self.recorder(moves, action, reward, done, {**info, "game": torch.tensor([0])})
        chunk = self.recorder.chunks.pop()
        out = {k: v[0].item() for k, v in chunk.items()}
        out["game"], out["episode"] = self.game, 0
        out["partner_policy"] = self.engine.partner_names[out["partner_policy"]]
        out["outcome"] = OUTCOMES[out["outcome"]]
        self.t, self.done = self.t + 1, bool(done[0])
        self.ret += float(reward.double()[0])
        return out


def session_tables(
    rows: list[dict[str, Any]], identity: dict[str, Any], fixation_ms: float
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(eval_steps, eval_episodes) of a session's recorded ``rows`` (each a step's row with the
    person's columns), each row led by ``identity`` (the evaluation's ``run``, ``seed``,
    ``cog.*``, ``env.partner_mix.*``). An episode that never ended is ``interrupted``."""
    steps = pd.DataFrame(rows)
    steps = pd.concat([pd.DataFrame([identity] * len(steps)), steps], axis=1)
    steps = steps.sort_values(["game", "step"], ignore_index=True)
    by_game = steps.groupby("game")
    episodes = pd.DataFrame(
        {
            "return": by_game["reward"].apply(lambda r: float(np.sum(r.to_numpy(np.float64)))),
            "length": by_game["step"].max() + 1,
            "outcome": by_game["outcome"].last(),
            "partner_policy": by_game["partner_policy"].first(),
            "interrupted": by_game["interrupted"].first(),
            "participant": by_game["participant"].first(),
            "session": by_game["session"].first(),
        }
    ).reset_index()
    episodes.insert(episodes.columns.get_loc("game") + 1, "episode", 0)
    episodes.loc[episodes["interrupted"], "outcome"] = INTERRUPTED
    episodes = episodes.merge(looks_per_episode(steps, fixation_ms), on=["game", "episode"])
    episodes = pd.concat([pd.DataFrame([identity] * len(episodes)), episodes], axis=1)
    return steps, episodes


def pointer_table(batches: list[dict[str, Any]]) -> pd.DataFrame:
    """``pointer.parquet``: every pointer sample (``t_ms`` since the episode's board appeared,
    the page's clock; ``x_deg``, ``y_deg`` as the gaze), by the recorded episode (``game``) and
    the step it preceded."""
    rows = [(b["game"], b["step"], *sample) for b in batches for sample in b["samples"]]
    return pd.DataFrame(rows, columns=list(POINTER_COLUMNS)).astype(
        {"game": "int64", "step": "int64", "t_ms": "float64", "x_deg": "float64", "y_deg": "float64"}
    )
