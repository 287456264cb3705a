"""Reference policies for agent B that see the whole board (SPEC section 6), batched.

They act through the same engine as the learner and hold fixation all episode (gaze at the
cell nearest the image centre: on an odd grid that is the first fixation, so they pay fixation
time only; on an even grid the first step pays one short saccade).

- ``oracle`` knows A's drawn policy: with a stag hunter it walks to the stag and steps on it in
  the step A does (never earlier); with a forager it takes the plant nearest to B.
- ``blind_stag`` always hunts, stepping on the stag when A would had A hunted (it knows A's
  hunting path, not A's policy).
- ``blind_plant`` always takes the plant nearest to B.

"Nearest to B" is by walking distance around the stag and the other plants, so B never walks
onto the stag while another plant can be reached (the plain Manhattan fallback is for boards
where B is walled off from every plant)."""

from __future__ import annotations

from typing import Callable

import torch

from cogmodel.env.engine import StagHunt
from cogmodel.env.paths import STAND, cell_index, move_along, nearest


def _hunt(game: StagHunt) -> torch.Tensor:
    """B's way to the stag around the plants, waiting beside it until A's hunting path arrives."""
    move = move_along(game.b_pos, game.fields[:, 0], game.stag)
    early = (game.steps_to_stag(game.b_pos) <= 1) & (game.t + 1 < game.hunt_eta)  # now would hunt alone
    return torch.where(early, STAND, move)


def _take_plant(game: StagHunt) -> torch.Tensor:
    """B's way to its nearest plant by walking distance around the stag and the other plants
    (ties: first in row-major order); Manhattan-nearest when none can be reached."""
    b = game.b_pos
    env = game.env
    plant_fields = 1 + torch.arange(env.n_plants)
    walk = game.fields[game.rows[:, None], plant_fields, b[:, None, 0] + 1, b[:, None, 1] + 1].double()  # (B, P)
    by_walk = (walk * env.n_cells + cell_index(game.plants, env.width)).argmin(1)  # distance, then cell order
    j = torch.where(torch.isinf(walk).all(1), nearest(b, game.plants, env.width), by_walk)
    return move_along(b, game.fields[game.rows, 1 + j], game.plants[game.rows, j])


def oracle(game: StagHunt) -> torch.Tensor:
    hunter = torch.tensor([name == "stag" for name in game.partner_names])[game.partner_policy]
    return torch.where(hunter, _hunt(game), _take_plant(game))


def blind_stag(game: StagHunt) -> torch.Tensor:
    return _hunt(game)


def blind_plant(game: StagHunt) -> torch.Tensor:
    return _take_plant(game)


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
        return moves(game), torch.full((game.num_envs,), game.gaze.centre_action)

    return act
