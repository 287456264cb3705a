"""Reference players for agent B that see the whole board (the model, section 6), batched.

They act through the same engine as the learner and hold fixation all episode (gaze at the
cell nearest the image centre: on an odd grid that is the first fixation, so they pay fixation
time only; on an even grid the first step pays one short saccade).

- ``oracle`` knows A's drawn policy: with a stag hunter it walks to the stag and steps on it in
  the step A does (never earlier); with a forager it takes the plant nearest to B.
- ``blind_stag`` always hunts, stepping on the stag when A would had A hunted (it knows A's
  hunting path, not A's policy).
- ``blind_plant`` always takes the plant nearest to B.
- ``observer`` is not told A's policy: it reads it from A's moves. Each step it predicts A's
  next cell under every policy of ``env.partner_mix`` (with A's own functions, so a prediction
  is exact) and STANDs while A's moves so far fit more than one; from the first move that fits
  only one it acts as ``oracle`` does for that policy (see :class:`Observer`).

"Nearest to B" is by walking distance around the stag and the other plants, so B never walks
onto the stag while another plant can be reached (the plain Manhattan fallback is for boards
where B is walled off from every plant)."""

from __future__ import annotations

from collections.abc import Callable

import torch

from cogmodel.config import CogConfig, EnvConfig
from cogmodel.env.engine import StagHunt
from cogmodel.env.partner import POLICIES
from cogmodel.env.paths import STAND, cell_index, move_along, nearest, step_pos
from cogmodel.episodes import Player, play, summarise

Moves = Callable[[StagHunt], torch.Tensor]  # the board of every game -> B's move (B,)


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


def _hunters(game: StagHunt) -> torch.Tensor:
    """(K,) bool over ``game.partner_names``: the policies the oracle answers by hunting."""
    return torch.tensor([name == "stag" for name in game.partner_names])


def oracle(game: StagHunt) -> torch.Tensor:
    hunter = _hunters(game)[game.partner_policy]
    return torch.where(hunter, _hunt(game), _take_plant(game))


def blind_stag(game: StagHunt) -> torch.Tensor:
    return _hunt(game)


def blind_plant(game: StagHunt) -> torch.Tensor:
    return _take_plant(game)


class Observer:
    """``observer``'s moves for one batch of games, with the memory they need between steps.

    It knows the names of A's possible policies (those of ``env.partner_mix``) but neither the
    one drawn nor their probabilities. Each call it keeps the policies that predicted the cell A
    stands on now (predicted at the last call with A's own policy functions, on the board A
    moved from, so a policy A follows always fits) and predicts A's next cell under each. While
    more than one fits it STANDs; once exactly one fits it moves as ``oracle`` does for that
    policy (hunts for ``stag``, takes the plant nearest to B otherwise). A move that fits none
    means A follows no policy it knows (only a board changed by hand mid-episode does that): it
    then takes a plant, since of the oracle's two answers only hunting with a partner who does
    not hunt loses (-5).

    A game whose step count is not one more than at the last call starts fresh with every
    policy possible: a new episode (``t == 0``, after an autoreset or a reset) or the first call.
    Make one per run of games (:func:`reference_player` does).
    """

    def __init__(self) -> None:
        self.fits: torch.Tensor | None = None  # (B, K) bool: policies that fit A's moves so far
        self.predicted: torch.Tensor | None = None  # (B, K, 2): A's next cell under each policy
        self.t: torch.Tensor | None = None  # (B,): each game's step count at the last call

    def __call__(self, game: StagHunt) -> torch.Tensor:
        n, k = game.num_envs, len(game.partner_names)
        fits = torch.ones(n, k, dtype=torch.bool)
        if self.t is not None and self.t.shape == game.t.shape and self.fits.shape == fits.shape:
            going_on = game.t == self.t + 1  # the same episode, one step later
            seen = self.fits & (self.predicted == game.a_pos[:, None]).all(2)
            fits = torch.where(going_on[:, None], seen, fits)
        env = game.env
        self.fits, self.t = fits, game.t.clone()
        # A decides on this board, before either agent moves: exactly what the engine will do.
        board = game.board()
        self.predicted = torch.stack(
            [step_pos(game.a_pos, POLICIES[name](board), env.height, env.width) for name in game.partner_names], dim=1
        )
        count = fits.sum(1)
        hunter = (count == 1) & (fits & _hunters(game)).any(1)
        move = torch.where(hunter, _hunt(game), _take_plant(game))
        return torch.where(count > 1, STAND, move)

    def select(self, idx: torch.Tensor) -> None:
        """Keep the memory of the games ``idx`` of the last call's batch only (see
        :func:`cogmodel.episodes.play`)."""
        if self.t is not None:
            self.fits, self.predicted, self.t = self.fits[idx], self.predicted[idx], self.t[idx]


# Each entry makes the move rule for one run of games: the stateless rules are their own.
REFERENCE_PLAYERS: dict[str, Callable[[], Moves]] = {
    "oracle": lambda: oracle,
    "blind_stag": lambda: blind_stag,
    "blind_plant": lambda: blind_plant,
    "observer": Observer,
}


def reference_player(name: str) -> Player:
    """A player for :func:`cogmodel.episodes.play`: (game, obs) -> (move, gaze), gaze held. Each
    call gives a fresh player (the observer's memory starts empty), for one batch of games."""
    if name not in REFERENCE_PLAYERS:
        raise ValueError(f"reference policy {name!r} is unknown: allowed {sorted(REFERENCE_PLAYERS)}")
    moves = REFERENCE_PLAYERS[name]()

    def act(game: StagHunt, obs: dict) -> tuple[torch.Tensor, torch.Tensor]:
        return moves(game), torch.full((game.num_envs,), game.gaze.centre_action)

    if hasattr(moves, "select"):  # a rule with memory of each game
        act.select = moves.select
    return act


def reference_summaries(
    env: EnvConfig, cog: CogConfig, episodes: int, seed: int, num_envs: int
) -> dict[str, dict[str, float]]:
    """Each reference player's summary (see :func:`cogmodel.episodes.summarise`) over
    ``episodes`` episodes of games seeded ``seed + i``, ``num_envs`` games at a time."""
    game = StagHunt(env, cog, min(num_envs, episodes))
    return {name: summarise(play(game, reference_player(name), episodes, seed)) for name in REFERENCE_PLAYERS}
