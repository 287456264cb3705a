"""A person's play session as the play app writes it (cogmodel/evaluate/people.py), made here by a
scripted player instead of a person: the engine played through ``StepRecorder(game)`` with no
policy (so no intent columns), and the columns only a person's records have added."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import torch
from omegaconf import DictConfig, OmegaConf

from cogmodel import rundir
from cogmodel.config import parse
from cogmodel.env.engine import StagHunt
from cogmodel.episodes import play
from cogmodel.evaluate.people import INTERRUPTED, POINTER, SESSION
from cogmodel.evaluate.records import StepRecorder, looks_per_episode
from cogmodel.evaluate.runs import identity
from cogmodel.references import reference_player

START_S = 1_767_225_600.0  # the first step's wall time (Unix s): 2026-01-01 00:00 UTC


def scripted_person(seed: int, name: str = "observer"):
    """A player that moves as the reference ``name`` and looks at random cells (seeded)."""
    moves = reference_player(name)
    generator = torch.Generator().manual_seed(seed)

    def act(game: StagHunt, obs: dict):
        move, _ = moves(game, obs)
        return move, torch.randint(0, game.env.n_cells, (game.num_envs,), generator=generator)

    if hasattr(moves, "select"):
        act.select = moves.select
    return act


def write_session(
    root: Path,
    participant: str,
    session: str,
    game_cfg: DictConfig,
    episodes: int = 6,
    seed: int = 1_000_000_000,
    interrupt: tuple[int, int] | None = None,
) -> Path:
    """``root/<participant>/<session>/``, a session of ``episodes`` episodes at ``game_cfg``'s
    ``env`` and ``cog`` sections, episode j on the board seeded ``seed + j`` (``game = j``,
    ``episode = 0``). ``interrupt = (j, k)`` breaks episode j off after its first k steps (a
    server crash): its rows are kept, marked ``interrupted``, its outcome ``"interrupted"``."""
    out = root / participant / session
    out.mkdir(parents=True)
    cfg = OmegaConf.create(
        {
            "env": OmegaConf.to_container(game_cfg.env, resolve=True),
            "cog": OmegaConf.to_container(game_cfg.cog, resolve=True),
            "play": {"host": "127.0.0.1", "port": 8000, "episodes": episodes, "practice": 0, "seed": seed},
            "seed": seed,
        }
    )
    OmegaConf.save(cfg, out / rundir.CONFIG)
    env, cog = parse(cfg)
    game = StagHunt(env, cog, episodes, final_obs=False)
    recorder = StepRecorder(game)
    played = pd.DataFrame(play(game, scripted_person(seed), episodes, seed, on_step=recorder))
    steps = recorder.frame().sort_values(["game", "episode", "step"], ignore_index=True)
    steps[INTERRUPTED] = False
    if interrupt is not None:
        j, k = interrupt
        steps = steps[(steps.game != j) | (steps.step < k)].reset_index(drop=True)
        broken = steps.game == j
        steps.loc[broken, INTERRUPTED] = True
        steps.loc[broken, "outcome"] = "running"  # it never ended
        row = played.game == j
        played.loc[row, ["outcome", "length"]] = [INTERRUPTED, int(broken.sum())]
        played.loc[row, "return"] = float(steps.loc[broken, "reward"].sum())
    rng = np.random.default_rng(seed)
    steps["participant"], steps["session"] = participant, session
    steps["rt_ms"] = rng.uniform(200.0, 900.0, len(steps))
    steps["wall_time_s"] = START_S + np.cumsum(steps.rt_ms.to_numpy()) / 1000.0
    ident = pd.DataFrame([identity(cfg, out)])
    rundir.write_table(ident.merge(steps, how="cross"), out / rundir.STEPS)
    episodes_table = played.merge(looks_per_episode(steps, cog.fixation_ms), on=["game", "episode"])
    episodes_table["participant"], episodes_table["session"] = participant, session
    episodes_table[INTERRUPTED] = episodes_table.outcome == INTERRUPTED
    rundir.write_table(ident.merge(episodes_table, how="cross"), out / rundir.EPISODES)
    pointer = pd.DataFrame(
        {
            "t_ms": np.arange(len(steps)) * 50.0,
            "x_deg": steps.gaze_x_deg.to_numpy() + rng.normal(0.0, 0.2, len(steps)),
            "y_deg": steps.gaze_y_deg.to_numpy() + rng.normal(0.0, 0.2, len(steps)),
            "game": steps.game.to_numpy(),
        }
    )
    rundir.write_table(pointer, out / POINTER)
    state = "interrupted" if interrupt is not None else "finished"
    rundir.write_json({"participant": participant, "session": session, "state": state}, out / SESSION)
    return out
