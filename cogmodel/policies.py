"""Reference policies for agent B that see the whole board (SPEC section 6), batched.

They act through the same engine as the learner and hold fixation all episode (gaze at the
cell nearest the image centre: on an odd grid that is the first fixation, so they pay fixation
time only; on an even grid the first step pays one short saccade).

- ``oracle`` knows A's drawn policy: with a stag hunter it walks to the stag and steps on it in
  the step A does (never earlier); with a forager it takes the plant nearest to B.
- ``blind_stag`` always hunts, stepping on the stag when A would had A hunted (it knows A's
  hunting path, not A's policy).
- ``blind_plant`` always takes the plant nearest to B.
"""

from __future__ import annotations

from typing import Callable

import torch

from cogmodel.env.engine import StagHunt
from cogmodel.env.partner import forage
from cogmodel.env.paths import STAND, move_along


def _hunt(game: StagHunt) -> torch.Tensor:
    """B's way to the stag around the plants, waiting beside it until A's hunting path arrives."""
    move = move_along(game.b_pos, game.fields[:, 0], game.stag)
    dist = game.fields[game.rows, 0, game.b_pos[:, 0] + 1, game.b_pos[:, 1] + 1]
    dist = torch.where(torch.isinf(dist), (game.stag - game.b_pos).abs().sum(1).double(), dist)
    early = (dist <= 1) & (game.t + 1 < game.hunt_eta)  # stepping on now would hunt alone
    return torch.where(early, STAND, move)


def oracle(game: StagHunt) -> torch.Tensor:
    hunter = torch.tensor([name == "stag" for name in game.partner_names])[game.partner_policy]
    return torch.where(hunter, _hunt(game), forage(game, game.b_pos))


def blind_stag(game: StagHunt) -> torch.Tensor:
    return _hunt(game)


def blind_plant(game: StagHunt) -> torch.Tensor:
    return forage(game, game.b_pos)


REFERENCE: dict[str, Callable[[StagHunt], torch.Tensor]] = {
    "oracle": oracle,
    "blind_stag": blind_stag,
    "blind_plant": blind_plant,
}


def reference_policy(name: str) -> Callable[[StagHunt, dict], tuple[torch.Tensor, torch.Tensor]]:
    """A policy for :func:`cogmodel.rollout.play`: (game, obs) -> (move, gaze), gaze held."""
    if name not in REFERENCE:
        raise ValueError(f"reference policy {name!r} is unknown: allowed {sorted(REFERENCE)}")
    moves = REFERENCE[name]

    def act(game: StagHunt, obs: dict) -> tuple[torch.Tensor, torch.Tensor]:
        env = game.env
        centre = (env.height // 2) * env.width + env.width // 2
        return moves(game), torch.full((game.num_envs,), centre)

    return act
