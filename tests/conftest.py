"""Shared fixtures and helpers for the cogmodel test suite."""

from __future__ import annotations

import pytest
import torch

from cogmodel.config import load_config, parse
from cogmodel.env.engine import StagHunt

torch.set_num_threads(1)


def make_game(num_envs: int = 1, env: dict | None = None, cog: dict | None = None,
              autoreset: bool = True) -> StagHunt:
    """An engine at the default config with ``env`` / ``cog`` overrides."""
    cfg = load_config({"env": env or {}, "cog": cog or {}})
    e, c = parse(cfg)
    return StagHunt(e, c, num_envs, autoreset=autoreset)


def long(*values) -> torch.Tensor:
    return torch.tensor(values, dtype=torch.long)


def cell(game: StagHunt, row: int, col: int) -> int:
    """Gaze action aimed at cell (row, col)."""
    return row * game.env.width + col


@pytest.fixture
def game_factory():
    return make_game


@pytest.fixture
def default_game():
    return make_game(1)
