"""A trained network as a batched player of agent B for :func:`cogmodel.episodes.play`."""

from __future__ import annotations

import torch

from cogmodel.agent.model import Agent, Heads, choose
from cogmodel.env.engine import StagHunt


class AgentPlayer:
    """Plays ``agent`` in a game: keeps each game's memory, zeroes it when an episode starts
    (the engine's step counter is 0) and samples from the heads with ``generator``, or takes
    their modes when ``greedy``. ``last`` holds the heads of the latest step. The game's
    engine makes the observation entries the network reads (``StagHunt(...,
    observe=agent.observes)``).

    After :meth:`select` the network still runs on the whole first batch, the dropped games'
    rows filled with zeros: a matrix product's rows change in the last bits with the batch's
    size (measured: at 1 or 2 rows of 256), and the sampler draws for every row in turn, so
    only the whole batch gives each game the actions it would have had."""

    def __init__(self, agent: Agent, greedy: bool, generator: torch.Generator | None = None):
        self.agent, self.greedy, self.generator = agent, greedy, generator
        self.state: tuple[torch.Tensor, torch.Tensor] | None = None
        self.last: Heads | None = None
        self.rows: torch.Tensor | None = None  # the network's rows of the games being played

    def select(self, idx: torch.Tensor) -> None:
        """Go on with the games ``idx`` of the last call's batch only (before any call: the
        first call's batch is the whole one)."""
        if self.rows is not None:
            self.rows = self.rows[idx]

    @torch.no_grad()
    def __call__(self, game: StagHunt, obs: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        if self.state is None:
            self.state = self.agent.initial_state(game.num_envs)
            self.rows = torch.arange(game.num_envs, device=self.state[0].device)
        rows, n = self.rows, len(self.state[0])

        def whole(x: torch.Tensor) -> torch.Tensor:  # the games' rows in the whole batch
            return x if len(rows) == n else x.new_zeros((n, *x.shape[1:])).index_copy_(0, rows, x)

        tiles = self.agent.observe(obs)
        condition = self.agent.conditions(obs)
        heads, self.state = self.agent.step(
            whole(tiles),
            whole(obs["location"]),
            self.state,
            whole(game.t == 0),
            None if condition is None else whole(condition),
        )
        actions = choose(heads, self.generator, self.greedy)
        if len(rows) == n:
            self.last = heads
            return actions.move, actions.gaze
        self.last = Heads(*(h[rows] for h in heads))
        return actions.move[rows], actions.gaze[rows]
