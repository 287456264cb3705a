"""Agent A's scripted policies (the model, section 1), batched.

Each policy maps a :class:`Board`, the few tensors of the games that A reads, to one move per
game; the engine builds the board (``StagHunt.board``), so this module never imports it. The mix
in ``env.partner_mix`` names policies from :data:`POLICIES`; adding a policy means adding a
function here and its name to :data:`cogmodel.config.PARTNER_POLICIES`, which the config checks
against.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import torch

from cogmodel.config import PARTNER_POLICIES
from cogmodel.env.paths import move_along, nearest


class Board(NamedTuple):
    """What A's policies read of n games, each a tensor with the games along its first axis."""

    a_pos: torch.Tensor  # (n, 2) long: A's (row, col)
    stag: torch.Tensor  # (n, 2) long
    plants: torch.Tensor  # (n, P, 2) long
    fields: torch.Tensor  # (n, 1 + P, H + 2, W + 2): steps to the stag (0) and to each plant (1..P), round obstacles
    target: torch.Tensor  # (n,) long: the plant a forager A heads for (:func:`choose_plant`)


def hunt_stag(board: Board) -> torch.Tensor:
    """Shortest path to the stag around the plants, then STAND on it."""
    return move_along(board.a_pos, board.fields[:, 0], board.stag)


def forage(board: Board) -> torch.Tensor:
    """Shortest path around the stag and the other plants to the plant A chose: the one nearest
    to A (Manhattan) at reset and again after each harvest (``board.target``)."""
    rows, j = torch.arange(len(board.target)), board.target
    return move_along(board.a_pos, board.fields[rows, 1 + j], board.plants[rows, j])


def choose_plant(a_pos: torch.Tensor, plants: torch.Tensor, width: int) -> torch.Tensor:
    """(n,) the forager's target: of each game's plants (n, P, 2), the one nearest to A's
    ``a_pos`` (n, 2) by Manhattan distance, on a board ``width`` cells wide."""
    return nearest(a_pos, plants, width)


POLICIES: dict[str, Callable[[Board], torch.Tensor]] = {
    "stag": hunt_stag,
    "plant": forage,
}
assert tuple(POLICIES) == PARTNER_POLICIES, "cogmodel.config.PARTNER_POLICIES names these policies"


def mix_probs(names: tuple[str, ...], p_stag: torch.Tensor) -> torch.Tensor:
    """(n, K) float64: each game's probability of each of ``names`` in a stag/plant mix with its
    own stag probability ``p_stag`` (n,), the mix a prior's game draws A's policy from."""
    stag = torch.tensor([name == "stag" for name in names])
    return torch.where(stag, p_stag.double()[:, None], 1.0 - p_stag.double()[:, None])


def draw_policy(names: tuple[str, ...], p_stag: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
    """(n,) index into ``names`` of the policy each game's A draws from a stag/plant mix with its
    own stag probability ``p_stag`` (n,), by the uniform draws ``u`` (n,): the same inverse-CDF
    rule as a shared mix, over each game's cumulative probabilities (names in config order)."""
    probs = mix_probs(names, p_stag)  # (n, K)
    policy = torch.searchsorted(probs.cumsum(1), u.double()[:, None], right=True).squeeze(1)
    return policy.clamp_(max=len(names) - 1)


def partner_moves(board: Board, names: tuple[str, ...], policy: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(A's move (n,) in every game, by the policy ``policy`` (n,) (an index into ``names``, the
    mix's policy names) that A drew at reset; every policy's move (n, K), the moves an observer
    who knows the board but not A's draw weighs the observed one against)."""
    moves = torch.stack([POLICIES[name](board) for name in names], dim=1)
    return moves.gather(1, policy[:, None]).squeeze(1), moves
