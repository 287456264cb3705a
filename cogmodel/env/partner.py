"""Agent A's scripted policies (the model, section 1), batched: how A plays each, and how an
observer who knows the policy, but not A's own random draws, predicts A's moves.

Each policy reads a :class:`Board`, the few tensors of the games that A reads, and gives one
move per game; the engine builds the board (``StagHunt.board``), so this module never imports
it. A policy with hidden state (the switcher's target, the hesitant one's commitment) splits
into *modes*, each deterministic or with known move probabilities given the board: an observer's
exact belief about A is a distribution over (policy, mode), filtered by :class:`PartnerMix`
with each mode's probability of A's move (:meth:`Policy.probs`) and the policy's mode
transitions (:attr:`Policy.transition`). The mix in ``env.partner_mix`` names policies from
:data:`POLICIES`; adding a policy means adding a class here and its name to
:data:`cogmodel.config.PARTNER_POLICIES`, which the config checks against.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import NamedTuple

import torch

from cogmodel.config import PARTNER_POLICIES, EnvConfig
from cogmodel.env import streams
from cogmodel.env.paths import STAND, move_along, nearest

N_MOVES = STAND + 1  # UP, DOWN, LEFT, RIGHT, STAND
PLAN_DRAWS = 2  # uniforms each game draws at reset for A's plan: its target, its switch step


class Board(NamedTuple):
    """What A's policies read of n games, each a tensor with the games along its first axis."""

    a_pos: torch.Tensor  # (n, 2) long: A's (row, col)
    b_pos: torch.Tensor  # (n, 2) long: B's, before the step (the follower reads it)
    stag: torch.Tensor  # (n, 2) long
    plants: torch.Tensor  # (n, P, 2) long
    fields: torch.Tensor  # (n, 1 + P, H + 2, W + 2): steps to the stag (0) and to each plant (1..P), round obstacles
    target: torch.Tensor  # (n,) long: the plant a forager A heads for (:func:`choose_plant`)
    t: torch.Tensor  # (n,) long: steps taken in the episode before this one
    key: torch.Tensor  # (n,) long: each game's episode stream (cogmodel/env/streams.py), for A's noise
    plan: torch.Tensor  # (n, PLAN_DRAWS) float64: the uniforms each game drew at reset for A's plan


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


class Policy(ABC):
    """One of A's policies. ``modes`` names its modes (one, "", for a policy without hidden state)
    and ``targets`` what A heads for in each: ``stag``, ``plant`` (the forager's plant) or ``b``
    (the target B is nearest to). ``start`` (M,) is the distribution over modes at reset and
    ``transition`` (M, M), or None for none, the probability of going from mode i to mode j
    between two of A's moves. A subclass gives each mode's move (:meth:`mode_moves`), and
    overrides :meth:`mode` where it has several and :meth:`move` and :meth:`probs` where A's
    move is random given its mode."""

    modes: tuple[str, ...] = ("",)
    targets: tuple[str, ...] = ("stag",)

    def __init__(self, env: EnvConfig):
        self.env = env
        self.start = torch.ones(1, dtype=torch.float64)
        self.transition: torch.Tensor | None = None

    @abstractmethod
    def mode_moves(self, board: Board) -> torch.Tensor:
        """(n, M) long: A's move in each mode (before any noise)."""

    def mode(self, board: Board) -> torch.Tensor:
        """(n,) long: the mode A is in at this step, by its own plan (``board.plan``)."""
        return torch.zeros(len(board.t), dtype=torch.long)

    def planned(self, board: Board) -> torch.Tensor:
        """(n,) A's move at this step before any noise: its mode's move."""
        return self.mode_moves(board).gather(1, self.mode(board)[:, None]).squeeze(1)

    def move(self, board: Board) -> torch.Tensor:
        """(n,) A's move at this step."""
        return self.planned(board)

    def probs(self, board: Board) -> torch.Tensor:
        """(n, M, N_MOVES) float64: each mode's probability of each of A's moves on this board
        (the likelihood an observer weighs A's observed move with)."""
        return torch.nn.functional.one_hot(self.mode_moves(board), N_MOVES).double()


class Hunter(Policy):
    """``stag``: the shortest path to the stag, then STAND on it."""

    def mode_moves(self, board: Board) -> torch.Tensor:
        return hunt_stag(board)[:, None]


class Forager(Policy):
    """``plant``: the shortest path to the forager's plant (:func:`forage`)."""

    targets = ("plant",)

    def mode_moves(self, board: Board) -> torch.Tensor:
        return forage(board)[:, None]


def switch_step(u: torch.Tensor, hazard: float, max_steps: int) -> torch.Tensor:
    """(n,) long: the step count from which a switcher follows its second target, from uniforms
    ``u`` (n,) in (0, 1): S = 1 + floor(log u / log(1 - hazard)), so P(S > s) = (1 - hazard)^s
    for s >= 0: a switch before each move after the first with probability ``hazard``. Capped at
    ``max_steps`` (no switch within the episode; hazard 0 never switches)."""
    steps = torch.log(u) / torch.log1p(torch.tensor(-hazard, dtype=torch.float64))  # +inf at hazard 0
    return (1.0 + torch.floor(steps)).clamp(max=max_steps).long()


class Switcher(Policy):
    """``switcher``: hunts the stag or forages (its first target, the stag with probability
    ``env.partners.switcher.stag_first``, drawn at reset), then switches to the other target
    once, at a step drawn at reset with hazard ``env.partners.switcher.hazard``
    (:func:`switch_step`), and keeps it. Each target is walked to as the ``stag`` and ``plant``
    policies do. Modes: hunting first, foraging after hunting, foraging first, hunting after
    foraging; before each move after the first a first mode goes to its second with the hazard."""

    modes = ("stag_first", "plant_second", "plant_first", "stag_second")
    targets = ("stag", "plant", "plant", "stag")

    def __init__(self, env: EnvConfig):
        super().__init__(env)
        p, h = env.switcher_stag_first, env.switcher_hazard
        self.start = torch.tensor([p, 0.0, 1.0 - p, 0.0], dtype=torch.float64)
        stay = [[1.0 - h, h, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0 - h, h], [0.0, 0.0, 0.0, 1.0]]
        self.transition = torch.tensor(stay, dtype=torch.float64)

    def mode_moves(self, board: Board) -> torch.Tensor:
        hunt, plant = hunt_stag(board), forage(board)
        return torch.stack([hunt, plant, plant, hunt], dim=1)

    def mode(self, board: Board) -> torch.Tensor:
        first_stag = board.plan[:, 0] < self.env.switcher_stag_first
        switched = board.t >= switch_step(board.plan[:, 1], self.env.switcher_hazard, self.env.max_steps)
        return torch.where(first_stag, 0, 2) + switched.long()


class Hesitant(Policy):
    """``hesitant``: STANDs for its first ``env.partners.hesitant.steps`` steps, then commits to
    the stag (probability ``env.partners.hesitant.stag``, drawn at reset) or to the forager's
    plant, walked to as the ``stag`` and ``plant`` policies do. Modes: committed to the stag, to
    the plant."""

    modes = ("stag", "plant")
    targets = ("stag", "plant")

    def __init__(self, env: EnvConfig):
        super().__init__(env)
        p = env.hesitant_stag
        self.start = torch.tensor([p, 1.0 - p], dtype=torch.float64)

    def mode_moves(self, board: Board) -> torch.Tensor:
        waiting = (board.t < self.env.hesitant_steps)[:, None]
        return torch.where(waiting, STAND, torch.stack([hunt_stag(board), forage(board)], dim=1))

    def mode(self, board: Board) -> torch.Tensor:
        return torch.where(board.plan[:, 0] < self.env.hesitant_stag, 0, 1)


def follow_target(board: Board, width: int) -> tuple[torch.Tensor, torch.Tensor]:
    """((n,) bool: the stag is the target B stands nearest to, (n,) long: else the plant's index):
    nearest by Manhattan distance from B's cell before the step; the stag wins a tie with a plant,
    and among equally near plants the first in row-major order does."""
    j = nearest(board.b_pos, board.plants, width)
    plant = board.plants[torch.arange(len(j)), j]
    return (board.stag - board.b_pos).abs().sum(1) <= (plant - board.b_pos).abs().sum(1), j


class Follower(Policy):
    """``follower``: heads, each step, for the target B stands nearest to (:func:`follow_target`):
    the stag by the hunter's path around the plants, a plant by the forager's path around the
    stag and the other plants; STAND on it."""

    targets = ("b",)

    def mode_moves(self, board: Board) -> torch.Tensor:
        stag, j = follow_target(board, self.env.width)
        rows = torch.arange(len(j))
        to_plant = move_along(board.a_pos, board.fields[rows, 1 + j], board.plants[rows, j])
        return torch.where(stag, hunt_stag(board), to_plant)[:, None]


class Noisy(Policy):
    """``noisy``: the stag hunter's move, except that with probability
    ``env.partners.noisy.epsilon`` a move is drawn uniformly from the five moves instead (it may
    be the hunter's move). Both draws come from the game's own stream at the step, so the same
    seed moves A the same way in any batch. Probability of a move m: (1 - epsilon) 1[m is the
    hunter's] + epsilon / 5."""

    def mode_moves(self, board: Board) -> torch.Tensor:
        return hunt_stag(board)[:, None]

    def move(self, board: Board) -> torch.Tensor:
        u = streams.uniform(board.key, board.t, streams.PARTNER_NOISE, 2)
        random = (u[:, 1] * N_MOVES).long().clamp_(max=N_MOVES - 1)
        return torch.where(u[:, 0] < self.env.noisy_epsilon, random, self.planned(board))

    def probs(self, board: Board) -> torch.Tensor:
        eps = self.env.noisy_epsilon
        return (1.0 - eps) * super().probs(board) + eps / N_MOVES


POLICIES: dict[str, type[Policy]] = {
    "stag": Hunter,
    "plant": Forager,
    "switcher": Switcher,
    "hesitant": Hesitant,
    "follower": Follower,
    "noisy": Noisy,
}
assert tuple(POLICIES) == PARTNER_POLICIES, "cogmodel.config.PARTNER_POLICIES names these policies"


class PartnerMix:
    """The policies of A's mix (``names``, config order) at ``env``'s parameters: A's moves, and
    an observer's exact belief over (policy, mode), the M = sum of the policies' modes laid out
    policy by policy (``mode_policy`` (M,): each mode's policy index)."""

    def __init__(self, names: tuple[str, ...], env: EnvConfig):
        self.names = names
        self.policies = [POLICIES[name](env) for name in names]
        sizes = [len(p.modes) for p in self.policies]
        self.mode_policy = torch.repeat_interleave(torch.arange(len(names)), torch.tensor(sizes))
        self.offset = torch.tensor([0, *sizes]).cumsum(0)[:-1]  # (K,) each policy's first mode
        self.start = torch.cat([p.start for p in self.policies])
        self.targets = tuple(t for p in self.policies for t in p.targets)
        blocks = [p.transition if p.transition is not None else torch.eye(len(p.modes)) for p in self.policies]
        moving = any(p.transition is not None for p in self.policies)
        self.transition = torch.block_diag(*blocks).double() if moving else None

    @property
    def n_modes(self) -> int:
        return len(self.mode_policy)

    def moves(self, board: Board, policy: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(A's move (n,) in every game, by the policy ``policy`` (n,) (an index into ``names``)
        that A drew at reset; every policy's move (n, K) with the game's own draws; each mode's
        probability of each move (n, M, N_MOVES), what an observer who knows the board but not
        A's draws weighs the observed move against)."""
        moves = torch.stack([p.move(board) for p in self.policies], dim=1)
        probs = torch.cat([p.probs(board) for p in self.policies], dim=1)
        return moves.gather(1, policy[:, None]).squeeze(1), moves, probs

    def mode_of(self, board: Board, policy: torch.Tensor) -> torch.Tensor:
        """(n,) long: the mode (0..M-1) of each game's A at this step, policy ``policy`` (n,)."""
        own = torch.stack([p.mode(board) for p in self.policies], dim=1).gather(1, policy[:, None]).squeeze(1)
        return self.offset[policy] + own

    def prior(self, mix: torch.Tensor) -> torch.Tensor:
        """(n, M) the belief over modes at reset, from each game's probabilities (n, K) of A's policies."""
        return mix[:, self.mode_policy] * self.start

    def observe(self, belief: torch.Tensor, likelihood: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Bayes' rule for one of A's moves: (the belief over modes after it (n, M), over
        policies (n, K)) from the belief before it (n, M) and each mode's probability of the move
        (n, M). Where no mode of positive belief made the move, no posterior exists: NaN."""
        joint = belief * likelihood
        total = joint.sum(1, keepdim=True)
        posterior = torch.where(total > 0, joint / total, torch.nan)
        return posterior, self.marginal(posterior)

    def marginal(self, belief: torch.Tensor) -> torch.Tensor:
        """(n, K) a belief over modes (n, M) summed per policy (a policy of one mode: its value, exactly)."""
        out = torch.zeros(len(belief), len(self.names), dtype=belief.dtype)
        return out.index_add_(1, self.mode_policy, belief)

    def predict(self, belief: torch.Tensor) -> torch.Tensor:
        """(n, M) the belief over modes at A's next move: ``belief`` (n, M) through the transitions."""
        return belief if self.transition is None else belief @ self.transition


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
