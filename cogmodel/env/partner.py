"""Agent A's scripted policies (SPEC section 1), batched.

Each policy maps the board to one move per environment. The mix in ``env.partner_mix`` names
policies from :data:`POLICIES`; adding a policy means adding a function here and its name to
:data:`cogmodel.config.PARTNER_POLICIES`, which the config checks against.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Callable

import torch

from cogmodel.config import PARTNER_POLICIES
from cogmodel.env.paths import move_along, nearest

if TYPE_CHECKING:
    from cogmodel.env.engine import StagHunt


def hunt_stag(game: "StagHunt") -> torch.Tensor:
    """Shortest path to the stag around the plants, then STAND on it."""
    return move_along(game.a_pos, game.fields[:, 0], game.stag)


def forage(game: "StagHunt") -> torch.Tensor:
    """Shortest path around the stag and the other plants to the plant A chose: the one nearest
    to A (Manhattan) at reset and again after each harvest (``game.partner_target``)."""
    j = game.partner_target
    return move_along(game.a_pos, game.fields[game.rows, 1 + j], game.plants[game.rows, j])


def choose_plant(game: "StagHunt", idx: torch.Tensor) -> torch.Tensor:
    """The forager's target in games ``idx``: the plant nearest to A by Manhattan distance."""
    return nearest(game.a_pos[idx], game.plants[idx], game.env.width)


POLICIES: dict[str, Callable[["StagHunt"], torch.Tensor]] = {
    "stag": hunt_stag,
    "plant": forage,
}
assert tuple(POLICIES) == PARTNER_POLICIES, "cogmodel.config.PARTNER_POLICIES names these policies"


def draw_policy(names: tuple[str, ...], p_stag: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
    """(n,) index into ``names`` of the policy each game's A draws from a stag/plant mix with its
    own stag probability ``p_stag`` (n,), by the uniform draws ``u`` (n,): the same inverse-CDF
    rule as a shared mix, over each game's cumulative probabilities (names in config order)."""
    stag = torch.tensor([name == "stag" for name in names])
    probs = torch.where(stag, p_stag.double()[:, None], 1.0 - p_stag.double()[:, None])  # (n, K)
    policy = torch.searchsorted(probs.cumsum(1), u.double()[:, None], right=True).squeeze(1)
    return policy.clamp_(max=len(names) - 1)


def partner_moves(game: "StagHunt") -> torch.Tensor:
    """A's move in every environment, by the policy A drew at reset."""
    moves = torch.stack([POLICIES[name](game) for name in game.partner_names], dim=1)
    return moves.gather(1, game.partner_policy[:, None]).squeeze(1)
