"""Reference players for agent B that see the whole board (the model, section 6), batched.

They act through the same engine as the learner and hold fixation all episode (gaze at the
cell nearest the image centre: on an odd grid that is the first fixation, so they pay fixation
time only; on an even grid the first step pays one short saccade).

- ``oracle`` is told A's drawn policy and, each step, the mode A is in (its current target: the
  switcher's before and after its switch, the hesitant one's commitment), not A's random moves.
  It hunts where A heads for the stag, and against the follower (B beside the stag leads A
  there); it takes the plant nearest to B otherwise. Hunting, it walks to the stag and steps on
  it in the step A more probably than not stands on it after (never earlier: the noisy hunter
  makes its planned move with probability 1 - epsilon + epsilon / 5).
- ``blind_stag`` always hunts, stepping on the stag when A would had A hunted (it knows A's
  hunting path, not A's policy).
- ``blind_plant`` always takes the plant nearest to B.
- ``observer`` is not told A's policy: it reads it from A's moves, with the likelihoods of every
  policy of ``env.partner_mix`` that the ideal observer uses (cogmodel/env/partner.py), and
  moves as ``oracle`` would for the likelier answer, STANDing on a tie (see :class:`Observer`).

"Nearest to B" is by walking distance around the stag and the other plants, so B never walks
onto the stag while another plant can be reached (the plain Manhattan fallback is for boards
where B is walled off from every plant)."""

from __future__ import annotations

from collections.abc import Callable

import torch

from cogmodel.config import CogConfig, EnvConfig
from cogmodel.env.engine import StagHunt
from cogmodel.env.paths import STAND, cell_index, move_along, nearest, step_pos
from cogmodel.episodes import Player, play, summarise

Moves = Callable[[StagHunt], torch.Tensor]  # the board of every game -> B's move (B,)


def _hunt(game: StagHunt, lands: torch.Tensor) -> torch.Tensor:
    """B's way to the stag around the plants, waiting beside it unless ``lands`` (B,) says that A
    is on the stag after this step (stepping on now would otherwise hunt alone)."""
    move = move_along(game.b_pos, game.fields[:, 0], game.stag)
    early = (game.steps_to_stag(game.b_pos) <= 1) & ~lands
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


def _hunts(game: StagHunt) -> torch.Tensor:
    """(M,) bool over the modes of A's mix (``game.partners``): those the oracle answers by
    hunting. A mode heading for the stag, and the follower's: a follower heads for the target B
    stands nearest to, and B beside the stag is nearest to it (a tie with a plant goes to the
    stag), so B hunting leads A to the stag."""
    return torch.tensor([target in ("stag", "b") for target in game.partners.targets])


def _on_stag_after(game: StagHunt, probs: torch.Tensor) -> torch.Tensor:
    """(B, M) each mode's probability that A stands on the stag after this step, from its move
    probabilities (B, M, 5) on the board before it."""
    env = game.env
    moves = torch.arange(STAND + 1)
    ends = step_pos(game.a_pos.repeat_interleave(len(moves), 0), moves.repeat(game.num_envs), env.height, env.width)
    lands = (ends.view(game.num_envs, len(moves), 2) == game.stag[:, None]).all(2)  # (B, 5)
    return (probs * lands[:, None].double()).sum(2)


def _decide(game: StagHunt, belief: torch.Tensor, probs: torch.Tensor) -> torch.Tensor:
    """B's move from a belief (B, M) over the modes of A's mix at this step, A's moves' probabilities
    under each (B, M, 5): hunt where the oracle's answer is more probably hunting, take the plant
    where it is more probably not, STAND on a tie; step onto the stag only where A more probably
    than not stands on it after the step. A belief that is not a distribution (A's moves fit no
    mode) takes a plant, since of the oracle's two answers only hunting with a partner who does
    not hunt loses (-5)."""
    total = belief.sum(1)
    hunt = (belief * _hunts(game)).sum(1)
    lands = (belief * _on_stag_after(game, probs)).sum(1) > total / 2
    move = torch.where(hunt > total / 2, _hunt(game, lands), _take_plant(game))
    return torch.where((hunt == total / 2) & (total > 0), STAND, move)


def _board_probs(game: StagHunt) -> torch.Tensor:
    """(B, M, 5) each mode's probability of each of A's moves on the board now."""
    return torch.cat([p.probs(game.board()) for p in game.partners.policies], dim=1)


def oracle(game: StagHunt) -> torch.Tensor:
    board = game.board()
    mode = game.partners.mode_of(board, game.partner_policy)
    told = torch.nn.functional.one_hot(mode, game.partners.n_modes).double()
    return _decide(game, told, _board_probs(game))


def blind_stag(game: StagHunt) -> torch.Tensor:
    return _hunt(game, game.t + 1 >= game.hunt_eta)


def blind_plant(game: StagHunt) -> torch.Tensor:
    return _take_plant(game)


class Observer:
    """``observer``'s moves for one batch of games, with the memory they need between steps.

    It knows the policies of ``env.partner_mix`` (their rules and parameters, so each mode's
    probability of each move: the ideal observer's likelihoods, cogmodel/env/partner.py) but
    neither the one drawn nor their probabilities: its prior is uniform over the mix's policies,
    and each policy's own over its modes. Each call it weighs the cell A stands on now by each
    mode's probability of reaching it from A's last cell (predicted at the last call, on the
    board A moved from), updates its belief by Bayes' rule, carries it through the policies'
    mode transitions, and moves by it as :func:`_decide` says: with a mix of deterministic
    policies it STANDs while A's moves fit as many hunting policies as others, and from the
    first move that breaks the tie acts as ``oracle`` does for the likelier answer. A move that
    fits no mode (only a board changed by hand mid-episode makes one) leaves no belief: it then
    takes a plant for the rest of the episode.

    A game whose step count is not one more than at the last call starts fresh at its prior: a
    new episode (``t == 0``, after an autoreset or a reset) or the first call. Make one per run
    of games (:func:`reference_player` does).
    """

    def __init__(self) -> None:
        self.belief: torch.Tensor | None = None  # (B, M): over A's modes at the last call's step
        self.probs: torch.Tensor | None = None  # (B, M, 5): each mode's move probabilities then
        self.a_pos: torch.Tensor | None = None  # (B, 2): A's cell then
        self.t: torch.Tensor | None = None  # (B,): each game's step count at the last call

    def __call__(self, game: StagHunt) -> torch.Tensor:
        mix = game.partners
        n, k = game.num_envs, len(game.partner_names)
        belief = mix.prior(torch.full((n, k), 1.0 / k, dtype=torch.float64))
        if self.t is not None and self.t.shape == game.t.shape and self.belief.shape == belief.shape:
            going_on = game.t == self.t + 1  # the same episode, one step later
            env = game.env
            moves = torch.arange(STAND + 1)
            ends = step_pos(self.a_pos.repeat_interleave(len(moves), 0), moves.repeat(n), env.height, env.width)
            reached = (ends.view(n, len(moves), 2) == game.a_pos[:, None]).all(2)  # (B, 5): moves to A's cell
            likelihood = (self.probs * reached[:, None].double()).sum(2)
            seen, _ = mix.observe(self.belief, likelihood)
            seen = mix.predict(torch.nan_to_num(seen, nan=0.0))  # fits none: no belief, zero
            belief = torch.where(going_on[:, None], seen, belief)
        self.belief, self.t, self.a_pos = belief, game.t.clone(), game.a_pos.clone()
        # A decides on this board, before either agent moves: exactly what the engine will do.
        self.probs = _board_probs(game)
        return _decide(game, belief, self.probs)

    def select(self, idx: torch.Tensor) -> None:
        """Keep the memory of the games ``idx`` of the last call's batch only (see
        :func:`cogmodel.episodes.play`)."""
        if self.t is not None:
            self.belief, self.probs = self.belief[idx], self.probs[idx]
            self.a_pos, self.t = self.a_pos[idx], self.t[idx]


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
    env: EnvConfig, cog: CogConfig, episodes: int, seed: int, num_envs: int, device: torch.device | str = "cpu"
) -> dict[str, dict[str, float]]:
    """Each reference player's summary (see :func:`cogmodel.episodes.summarise`) over
    ``episodes`` episodes of games seeded ``seed + i``, ``num_envs`` games at a time."""
    game = StagHunt(env, cog, min(num_envs, episodes), device=device)
    return {name: summarise(play(game, reference_player(name), episodes, seed)) for name in REFERENCE_PLAYERS}
