"""Agent A's scripted policies (SPEC section 1), batched.

Each policy maps the board to one move per environment. The mix in ``env.partner_mix`` names
policies from :data:`POLICIES`; adding a policy means adding a function here.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Callable

import torch

from cogmodel.env.paths import move_along, nearest

if TYPE_CHECKING:
    from cogmodel.env.engine import StagHunt


def hunt_stag(game: "StagHunt", pos: torch.Tensor) -> torch.Tensor:
    """Shortest path to the stag around the plants, then STAND on it."""
    return move_along(pos, game.fields[:, 0], game.stag)


def forage(game: "StagHunt", pos: torch.Tensor) -> torch.Tensor:
    """Shortest path to the plant nearest ``pos`` (Manhattan) around the stag and other plants."""
    j = nearest(pos, game.plants, game.env.width)
    rows = torch.arange(pos.shape[0])
    return move_along(pos, game.fields[rows, 1 + j], game.plants[rows, j])


POLICIES: dict[str, Callable[["StagHunt", torch.Tensor], torch.Tensor]] = {
    "stag": hunt_stag,
    "plant": forage,
}


def partner_moves(game: "StagHunt") -> torch.Tensor:
    """A's move in every environment, by the policy A drew at reset."""
    moves = torch.stack([POLICIES[name](game, game.a_pos) for name in game.partner_names], dim=1)
    return moves.gather(1, game.partner_policy[:, None]).squeeze(1)
