"""The baselines app's check (conf/baselines.yaml, the app cogmodel/baselines.py), run by the
Hydra callback before Hydra writes anything (cogmodel/callback.py)."""

from __future__ import annotations

from dataclasses import fields
from pathlib import Path
from typing import Any

from cogmodel import rundir
from cogmodel.config import parse
from cogmodel.memory import FLOAT, LONG, PLAY_COLUMNS, check_memory, game_bytes, threads_of
from cogmodel.schema import require_top
from cogmodel.settings import PlayConfig, check_play


def check_baselines(cfg: Any, run_dir: Path | None = None) -> PlayConfig:
    """conf/baselines.yaml: the game and eyes, the episodes (every player's), threads and memory;
    given the ``run_dir`` it will write in, that it holds no results (never overwritten)."""
    require_top(cfg, ("env", "cog", *(f.name for f in fields(PlayConfig))))
    play = check_play(cfg)
    env, cog = parse(cfg)
    threads_of(cfg, "threads")
    need = game_bytes(env, cog, min(play.num_envs, play.episodes))
    need["the episodes' records"] = (3 * play.episodes * PLAY_COLUMNS * LONG, "episodes")
    need["board.png"] = (2 * env.image_px[0] * env.image_px[1] * 3 * FLOAT, "env.width, env.height, env.cell_px")
    check_memory(need)
    if run_dir is not None:
        check_out(run_dir)
    return play


def check_out(run_dir: Path) -> None:
    """The run directory ``run_dir`` holds no baselines' results (never overwritten)."""
    if (run_dir / rundir.BASELINES).exists():
        raise rundir.refused(
            "hydra.run.dir",
            str(run_dir),
            f"{run_dir / rundir.BASELINES} already holds results, never overwritten: choose another hydra.run.dir",
        )
